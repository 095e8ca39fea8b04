"""The leaf operators of conditions, by the names their JSON uses (Sugarcoat's registry names)."""

from __future__ import annotations

import operator
from collections.abc import Callable
from typing import Any


def _as_list(value: Any) -> list[Any]:
    return value if isinstance(value, list) else [value]


def _is_in(value: Any, ref: Any) -> bool:
    return value in ref


def _contains(value: Any, ref: Any) -> bool:
    return ref in value


def _contains_any(value: Any, ref: Any) -> bool:
    items = _as_list(value)
    return any(x in items for x in ref)


def _contains_all(value: Any, ref: Any) -> bool:
    items = _as_list(value)
    return all(x in items for x in ref)


#: name → ``fn(value, ref) -> bool``; ``value`` is the message value (arrays as lists).
OPERATORS: dict[str, Callable[[Any, Any], bool]] = {
    "equals": operator.eq,
    "not_equals": operator.ne,
    "greater_than": operator.gt,
    "greater_or_equal": operator.ge,
    "less_than": operator.lt,
    "less_or_equal": operator.le,
    "is_in": _is_in,
    "not_in": lambda value, ref: not _is_in(value, ref),
    "contains": _contains,
    "not_contains": lambda value, ref: not _contains(value, ref),
    "contains_any": _contains_any,
    "contains_all": _contains_all,
    "not_contains_any": lambda value, ref: not _contains_any(value, ref),
    "not_contains_all": lambda value, ref: not _contains_all(value, ref),
}

#: Operators that compare one value with the reference (the others test membership).
ORDERING = frozenset({"greater_than", "greater_or_equal", "less_than", "less_or_equal"})
EQUALITY = frozenset({"equals", "not_equals"})
MEMBERSHIP = frozenset({"is_in", "not_in"})
LIST_MEMBERSHIP = frozenset({"contains_any", "contains_all", "not_contains_any", "not_contains_all"})
CONTAINS = frozenset({"contains", "not_contains"})
