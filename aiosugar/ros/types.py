"""Resolve ROS interface types from classes or the names users write.

Accepted spellings: the class itself, ``"std_msgs/msg/Float32"``, ``"std_msgs/Float32"``, and a bare
``"Float32"`` looked up in the common interface packages (the short names Sugarcoat recipes use).
"""

from __future__ import annotations

import difflib
import importlib
from functools import cache
from typing import Any, Literal

from .errors import UnknownTypeError

Kind = Literal["msg", "srv", "action"]

#: Packages searched, in order, for a bare type name such as ``"Odometry"``.
SHORT_NAME_PACKAGES: tuple[str, ...] = (
    "std_msgs", "geometry_msgs", "nav_msgs", "sensor_msgs", "diagnostic_msgs", "aiosugar_interfaces",
    "std_srvs", "lifecycle_msgs", "rcl_interfaces", "action_msgs", "builtin_interfaces",
    "visualization_msgs", "trajectory_msgs", "shape_msgs", "stereo_msgs", "test_msgs",
)


def resolve_type(spec: Any, kind: Kind = "msg") -> type:
    """Return the interface class for ``spec``; raise :class:`UnknownTypeError` with suggestions."""
    if isinstance(spec, type):
        if not _is_kind(spec, kind):
            raise UnknownTypeError(f"{spec!r} is not a ROS {kind} type")
        return spec
    if not isinstance(spec, str) or not spec:
        raise UnknownTypeError(f"a ROS {kind} type must be a class or a name, not {spec!r}")
    parts = spec.strip("/").split("/")
    if len(parts) == 3 and parts[1] == kind:
        found = _load(parts[0], kind, parts[2])
    elif len(parts) == 2:
        found = _load(parts[0], kind, parts[1])
    elif len(parts) == 1:
        found = _short_names(kind).get(parts[0])
    else:
        found = None
    if found is None:
        raise UnknownTypeError(_unknown_message(spec, kind))
    return found


def type_name(cls: type) -> str:
    """The canonical ``pkg/kind/Name`` of an interface class."""
    module = cls.__module__.split(".")
    return f"{module[0]}/{module[1]}/{cls.__name__}"


def short_type_names(kind: Kind = "msg") -> list[str]:
    """The bare names ``resolve_type`` takes for ``kind`` (those of ``SHORT_NAME_PACKAGES``
    installed here), sorted."""
    return sorted(_short_names(kind))


def _is_kind(cls: type, kind: Kind) -> bool:
    if kind == "msg":
        return hasattr(cls, "get_fields_and_field_types") and hasattr(cls, "_TYPE_SUPPORT")
    if kind == "srv":
        return hasattr(cls, "Request") and hasattr(cls, "Response")
    return hasattr(cls, "Goal") and hasattr(cls, "Result") and hasattr(cls, "Feedback")


def _load(package: str, kind: Kind, name: str) -> type | None:
    try:
        module = importlib.import_module(f"{package}.{kind}")
    except ImportError:
        return None
    cls = getattr(module, name, None)
    return cls if isinstance(cls, type) and _is_kind(cls, kind) else None


@cache
def _short_names(kind: Kind) -> dict[str, type]:
    table: dict[str, type] = {}
    for package in reversed(SHORT_NAME_PACKAGES):  # earlier packages win on a clash
        try:
            module = importlib.import_module(f"{package}.{kind}")
        except ImportError:
            continue
        for name in dir(module):
            cls = getattr(module, name)
            if not name.startswith("_") and isinstance(cls, type) and _is_kind(cls, kind):
                table[name] = cls
    return table


def _unknown_message(spec: str, kind: Kind) -> str:
    names = list(_short_names(kind))
    close = difflib.get_close_matches(spec.rsplit("/", 1)[-1], names, n=3)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    return (f"unknown ROS {kind} type {spec!r}: write 'pkg/{kind}/Name' of an installed package "
            f"or a short name from {', '.join(SHORT_NAME_PACKAGES[:6])}, ...{hint}")


def is_ros_node(value: Any) -> bool:
    """True for an rclpy node (a ``Node`` or a subclass, such as a lifecycle node)."""
    from rclpy.node import Node

    return isinstance(value, Node)
