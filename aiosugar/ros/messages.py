"""ROS messages as bytes: what lets a message leave one process and be the same message in another.

``to_bytes`` serialises a message with rclpy (CDR, as the middleware sends it) and names its
type; ``from_bytes`` rebuilds a message of that type with the same fields. Any message type
that is installed on both sides works, nested messages and arrays included.
"""

from __future__ import annotations

from functools import cache
from typing import Any

from .types import resolve_type, type_name


def is_message(value: Any) -> bool:
    """True for an instance of a ROS message class (not of a service or action)."""
    cls = type(value)
    return hasattr(cls, "_TYPE_SUPPORT") and hasattr(cls, "get_fields_and_field_types")


def to_bytes(msg: Any) -> tuple[str, bytes]:
    """``msg``'s type (``pkg/msg/Name``) and its serialised form; ``TypeError`` if it is not a
    message."""
    cls = type(msg)
    if not is_message(msg):
        raise TypeError(f"not a ROS message: {cls.__name__}")
    name, serialize = _serializer(cls)
    return name, serialize(msg, cls)


@cache
def _serializer(cls: type) -> tuple[str, Any]:
    """The type name of ``cls`` and rclpy's serialiser, its type support loaded (once per type:
    what ``rclpy.serialization.serialize_message`` checks on every call)."""
    from rclpy.impl.implementation_singleton import rclpy_implementation
    from rclpy.type_support import check_for_type_support

    check_for_type_support(cls)
    return type_name(cls), rclpy_implementation.rclpy_serialize


def from_bytes(msg_type: str, data: bytes) -> Any:
    """The message of type ``msg_type`` (``pkg/msg/Name``) that ``data`` serialises;
    ``UnknownTypeError`` for a type not installed here, ``ValueError`` for bytes that are not
    such a message."""
    from rclpy.serialization import deserialize_message

    cls = resolve_type(msg_type, "msg")
    try:
        return deserialize_message(data, cls)
    except Exception as exc:  # rclpy raises its own error types for truncated or foreign bytes
        raise ValueError(f"bytes that are not a {msg_type}: {type(exc).__name__}: {exc}") from None
