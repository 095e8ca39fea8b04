"""ROS names: resolving topic names and checking node names, by ROS 2's rules.

Invalid names raise rclpy's own exceptions (``InvalidTopicNameException``,
``InvalidNodeNameException``: subclasses of ``rclpy.exceptions.NameValidationException``), as a
plain rclpy node would, so a recipe sees the same error either way.
"""

from __future__ import annotations

from rclpy.expand_topic_name import expand_topic_name
from rclpy.validate_node_name import validate_node_name


def resolve_topic_name(name: str, namespace: str = "/", node: str = "aiosugar") -> str:
    """``name`` fully resolved for node ``node`` in ``namespace`` (``~`` is the node's private
    namespace; a relative namespace such as ``robot2`` is taken from the root, as a node takes
    it)."""
    return expand_topic_name(name, node, "/" + namespace.strip("/"))


def check_node_name(name: str) -> None:
    """Raise ``InvalidNodeNameException`` (saying why) unless ``name`` is a valid node name."""
    validate_node_name(name)
