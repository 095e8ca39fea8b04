"""ROS names: resolving topic names, normalising namespaces and checking node names, by ROS 2's rules.

Invalid names raise rclpy's own exceptions (``InvalidTopicNameException``,
``InvalidNodeNameException``, ``InvalidNamespaceException``: subclasses of
``rclpy.exceptions.NameValidationException``), as a plain rclpy node would, so a recipe sees the
same error either way.
"""

from __future__ import annotations

from rclpy.expand_topic_name import expand_topic_name
from rclpy.validate_namespace import validate_namespace
from rclpy.validate_node_name import validate_node_name


def resolve_topic_name(name: str, namespace: str = "/", node: str = "aiosugar") -> str:
    """``name`` fully resolved for node ``node`` in ``namespace`` (``~`` is the node's private
    namespace; a relative namespace such as ``robot2`` is taken from the root, as a node takes
    it)."""
    return expand_topic_name(name, node, "/" + namespace.strip("/"))


def normalize_namespace(namespace: str | None) -> str:
    """``namespace`` as the absolute namespace a node takes it for: ``""`` and None are ``/``, a
    relative one (``robot``, ``a/b``) is taken from the root (``/robot``, ``/a/b``), as
    ``rcl_node_init`` does. ``TypeError`` for a non-string; ``InvalidNamespaceException`` (saying
    why) for what no node accepts: a trailing ``/``, ``//``, characters other than alphanumerics,
    ``_`` and ``/``, a token starting with a digit, ``~``."""
    if namespace is None:
        return "/"
    if not isinstance(namespace, str):
        raise TypeError(f"a namespace must be a string, not {namespace!r}")
    absolute = namespace if namespace.startswith("/") else f"/{namespace}"
    validate_namespace(absolute)
    return absolute


def check_node_name(name: str) -> None:
    """Raise ``InvalidNodeNameException`` (saying why) unless ``name`` is a valid node name."""
    validate_node_name(name)
