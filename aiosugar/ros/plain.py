"""ROS messages and parameter values as plain Python data (what YAML and JSON hold), both ways.

``to_plain`` turns a message into dicts, lists and scalars (byte fields as ints, fixed-size
arrays as lists) in field order; ``from_plain`` builds a message of a class from such data,
naming the field of any value it refuses. ``parameter_value``/``plain_parameter`` do the same
for ``rcl_interfaces/msg/ParameterValue``.
"""

from __future__ import annotations

import array
from collections.abc import Mapping
from typing import Any

from rcl_interfaces.msg import ParameterType, ParameterValue
from rclpy.parameter import Parameter, parameter_value_to_python

from .fields import FieldType, fields_of
from .messages import is_message
from .types import type_name

#: ``ParameterType`` code → the name ``aiosugar param`` shows (ROS's, lower case)
PARAMETER_TYPE_NAMES: dict[int, str] = {
    ParameterType.PARAMETER_NOT_SET: "not set",
    ParameterType.PARAMETER_BOOL: "bool",
    ParameterType.PARAMETER_INTEGER: "integer",
    ParameterType.PARAMETER_DOUBLE: "double",
    ParameterType.PARAMETER_STRING: "string",
    ParameterType.PARAMETER_BYTE_ARRAY: "byte_array",
    ParameterType.PARAMETER_BOOL_ARRAY: "bool_array",
    ParameterType.PARAMETER_INTEGER_ARRAY: "integer_array",
    ParameterType.PARAMETER_DOUBLE_ARRAY: "double_array",
    ParameterType.PARAMETER_STRING_ARRAY: "string_array",
}


def to_plain(value: Any) -> Any:
    """A message (or field value) as dicts, lists, str, int, float and bool."""
    if is_message(value):
        return {name: to_plain(getattr(value, name)) for name in fields_of(type(value))}
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, array.array) or hasattr(value, "tolist"):
        return to_plain(value.tolist())
    if isinstance(value, (list, tuple)):
        return [to_plain(item) for item in value]
    return value


def from_plain(cls: type, data: Any, where: str = "") -> Any:
    """A message of ``cls`` with the fields ``data`` (a mapping, or None for the defaults) sets;
    ``ValueError`` naming the field (``where`` is the path above it) and what it accepts."""
    msg = cls()
    if data is None:
        return msg
    shown = where or type_name(cls)
    if not isinstance(data, Mapping):
        raise ValueError(f"{shown}: a {type_name(cls)} is given as a mapping of its fields "
                         f"({', '.join(fields_of(cls)) or 'none'}), not {data!r}")
    fields = fields_of(cls)
    for name, value in data.items():
        path = f"{where}.{name}" if where else str(name)
        if name not in fields:
            raise ValueError(f"{path}: {type_name(cls)} has no field '{name}'; its fields are: "
                             f"{', '.join(fields) or '(none)'}")
        try:
            setattr(msg, name, _value(fields[name], value, path))
        except (AssertionError, TypeError, ValueError, OverflowError) as exc:
            if isinstance(exc, ValueError) and str(exc).startswith(f"{path}"):
                raise
            raise ValueError(f"{path}: {value!r} does not fit ({fields[name].describe()} expected)"
                             f"{f' ({exc})' if str(exc) else ''}") from None
    return msg


def _value(field: FieldType, value: Any, path: str) -> Any:
    if field.message is not None:
        return from_plain(field.message, value, path)
    if field.element is not None:
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"{path}: a {field.describe()} is given as a list, not {value!r}")
        return [_value(field.element, item, f"{path}[{i}]") for i, item in enumerate(value)]
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if field.python is float and number:
        return float(value)
    if field.python is int and isinstance(value, int) and not isinstance(value, bool):
        return value
    if field.python is bytes and isinstance(value, int) and not isinstance(value, bool) and 0 <= value < 256:
        return bytes([value])
    if field.python in (bool, str) and isinstance(value, field.python):
        return value
    raise ValueError(f"{path}: {value!r} does not fit ({field.describe()} expected)")


def parameter_value(value: Any) -> ParameterValue:
    """``value`` (bool, int, float, str, bytes or a list of one of them) as a ``ParameterValue``;
    ``ValueError`` for anything else (a mixed or empty list among them)."""
    if value is None:
        raise ValueError("a parameter value cannot be null")
    if isinstance(value, list) and not value:
        raise ValueError("an empty list cannot be a parameter value: its type is unknown")
    numbers = isinstance(value, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                              for v in value)
    if numbers and any(isinstance(v, float) for v in value):
        value = [float(v) for v in value]  # 1 and 2.5 together: a double array
    try:
        return Parameter("value", value=value).to_parameter_msg().value
    except (TypeError, ValueError, AssertionError) as exc:
        raise ValueError(f"{value!r} cannot be a parameter value (bool, int, float, str or a list "
                         f"of one of them): {exc}") from None


def plain_parameter(value: ParameterValue) -> Any:
    """The Python value of a ``ParameterValue`` (arrays as lists; None when not set)."""
    return to_plain(parameter_value_to_python(value))


def parameter_type_name(value: ParameterValue) -> str:
    """The type of a ``ParameterValue`` by its ROS name (``double``, ``string_array`` …)."""
    return PARAMETER_TYPE_NAMES.get(value.type, str(value.type))
