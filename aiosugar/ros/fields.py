"""What a ROS message path points at, read from rosidl metadata (no message is instantiated)."""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from functools import cache
from typing import Any

from rosidl_parser import definition as idl

from .types import type_name

_FLOATS = {"float", "double", "long double"}
_INTS = {"char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64"}


@dataclass(frozen=True)
class FieldType:
    """A scalar (``python``: float/int/bool/str/bytes), a sequence of ``element``, or a ``message``."""

    python: type | None = None
    element: FieldType | None = None
    message: type | None = None

    @property
    def is_sequence(self) -> bool:
        return self.element is not None

    @property
    def is_numeric(self) -> bool:
        return self.python in (int, float, bool)

    def describe(self) -> str:
        if self.message is not None:
            return f"message {type_name(self.message)}"
        if self.element is not None:
            return f"sequence of {self.element.describe()}"
        return self.python.__name__ if self.python else "?"


def message_type(cls: type) -> FieldType:
    return FieldType(message=cls)


@cache
def fields_of(cls: type) -> dict[str, FieldType]:
    """Field name → type of a message class, in declaration order."""
    names = [slot.lstrip("_") for slot in cls.__slots__ if slot != "_check_fields"]
    return {name: _from_idl(slot_type) for name, slot_type in zip(names, cls.SLOT_TYPES, strict=True)}


def step(field_type: FieldType, element: str | int, where: str) -> FieldType:
    """The type reached by one path element; ``AttributeError``/``TypeError`` say what is available."""
    if isinstance(element, str):
        if field_type.message is None:
            raise AttributeError(f"{where}: a {field_type.describe()} has no field '{element}'")
        fields = fields_of(field_type.message)
        if element not in fields:
            raise AttributeError(f"{where}: {type_name(field_type.message)} has no field '{element}'; "
                                 f"its fields are: {', '.join(fields) or '(none)'}")
        return fields[element]
    if isinstance(element, bool) or not isinstance(element, int):
        raise TypeError(f"{where}: an index must be an int, not {element!r}")
    if field_type.element is None:
        raise TypeError(f"{where}: a {field_type.describe()} cannot be indexed")
    return field_type.element


def _from_idl(slot_type: Any) -> FieldType:
    if isinstance(slot_type, idl.AbstractNestedType):
        return FieldType(element=_from_idl(slot_type.value_type))
    if isinstance(slot_type, idl.AbstractGenericString):
        return FieldType(python=str)
    if isinstance(slot_type, idl.NamespacedType):
        module = importlib.import_module(".".join(slot_type.namespaces))
        return FieldType(message=getattr(module, slot_type.name))
    if isinstance(slot_type, idl.BasicType):
        if slot_type.typename in _FLOATS:
            return FieldType(python=float)
        if slot_type.typename == "boolean":
            return FieldType(python=bool)
        if slot_type.typename == "octet":  # ``byte`` fields arrive as 1-byte ``bytes``
            return FieldType(python=bytes)
        if slot_type.typename in _INTS:
            return FieldType(python=int)
    raise TypeError(f"unsupported ROS field type {slot_type!r}")
