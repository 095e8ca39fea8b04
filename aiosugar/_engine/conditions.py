"""Conditions over topic data: the ``topic.msg.<path>`` builder, the condition tree, its JSON.

``battery.msg.data < 10.0`` builds a ``Leaf``; ``&``, ``|`` and ``~`` combine conditions (and
topics, as presence leaves). Paths and reference values are checked at build time against the
message definition, so a typo fails where it is written, with the available fields in the error.
Python's ``and``/``or``/``not`` and chained comparisons cannot build trees: conditions refuse
``bool()`` so those mistakes raise instead of silently keeping one operand.

``topic.silent_for(seconds)`` builds a ``SilentFor`` deadline: not a condition (it is about time,
not about the data of a message), so it stands alone as an event's trigger.
"""

from __future__ import annotations

import array
import json
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from aiosugar._core.checks import is_positive_finite
from aiosugar._engine.operators import CONTAINS, EQUALITY, LIST_MEMBERSHIP, MEMBERSHIP, OPERATORS, ORDERING
from aiosugar._engine.topics import Topic
from aiosugar.ros.fields import FieldType, message_type, step

_SCALARS = frozenset({float, int, bool, str, bytes})
#: Version of the JSON produced by ``to_json``; ``from_json`` refuses others.
JSON_VERSION = 1
_NO_TRUTH = ("has no truth value: combine conditions with &, | and ~ (Python's and/or/not and chained "
             "comparisons such as 1 < x < 5 cannot build conditions)")
_ALONE = ("cannot be combined with &, | or ~: a deadline is timer-driven, conditions are evaluated on "
          "messages; give it an Event of its own")


class Condition:
    """A boolean expression over the latest valid messages of some topics."""

    __slots__ = ()

    def __and__(self, other: Condition | Topic) -> Condition:
        return AllOf((*_flat(self, AllOf), *_flat(_operand(other, "&"), AllOf)))

    def __or__(self, other: Condition | Topic) -> Condition:
        return AnyOf((*_flat(self, AnyOf), *_flat(_operand(other, "|"), AnyOf)))

    def __invert__(self) -> Condition:
        return Not(self)

    def __bool__(self) -> bool:
        raise TypeError(f"a Condition {_NO_TRUTH}")

    def evaluate(self, view: Mapping[str, Any], now: float) -> bool:
        """Value over ``view`` (topic name → blackboard entry); raises if an operator does."""
        raise NotImplementedError

    def leaves(self) -> Iterator[Leaf]:
        raise NotImplementedError

    def topics(self) -> tuple[Topic, ...]:
        """The topics involved, without repeats, in order of appearance."""
        return tuple(dict.fromkeys(leaf.topic for leaf in self.leaves()))

    def to_dict(self) -> dict[str, Any]:
        raise NotImplementedError

    def to_json(self) -> str:
        return dump_versioned("condition", self.to_dict())

    @staticmethod
    def from_json(text: str) -> Condition:
        return condition_from_dict(load_versioned("condition", text))


@dataclass(frozen=True)
class Leaf(Condition):
    """``op(value at path, ref)``; with ``op`` None, true when the topic has valid data.

    A leaf whose topic has no valid entry (never received, older than its ``data_timeout``, or
    already processed by the event) is False, so its negation is True.
    """

    topic: Topic
    path: tuple[str | int, ...]
    op: str | None
    ref: Any

    def evaluate(self, view: Mapping[str, Any], now: float) -> bool:
        entry = view.get(self.topic.name)
        if entry is None or now - entry.stamp > self.topic.data_timeout:
            return False
        found, value = resolve_path(entry.msg, self.path)
        if not found:
            return False
        if self.op is None:
            return True
        return OPERATORS[self.op](value, self.ref)

    def leaves(self) -> Iterator[Leaf]:
        yield self

    def to_dict(self) -> dict[str, Any]:
        try:
            json.dumps(self.ref)
        except TypeError:
            raise TypeError(f"condition on {_where(self.topic, self.path)}: reference {self.ref!r} "
                            "is not JSON-serialisable") from None
        return {"kind": "leaf", "topic": self.topic.to_dict(), "path": list(self.path), "op": self.op,
                "ref": self.ref}


@dataclass(frozen=True)
class _Group(Condition):
    """Children combined by ``all`` (``AllOf``) or ``any`` (``AnyOf``), short-circuiting."""

    children: tuple[Condition, ...]
    kind: ClassVar[str]

    def leaves(self) -> Iterator[Leaf]:
        for child in self.children:
            yield from child.leaves()

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "of": [child.to_dict() for child in self.children]}


class AllOf(_Group):
    kind = "all"

    def evaluate(self, view: Mapping[str, Any], now: float) -> bool:
        return all(child.evaluate(view, now) for child in self.children)


class AnyOf(_Group):
    kind = "any"

    def evaluate(self, view: Mapping[str, Any], now: float) -> bool:
        return any(child.evaluate(view, now) for child in self.children)


@dataclass(frozen=True)
class Not(Condition):
    child: Condition

    def evaluate(self, view: Mapping[str, Any], now: float) -> bool:
        return not self.child.evaluate(view, now)

    def leaves(self) -> Iterator[Leaf]:
        yield from self.child.leaves()

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "not", "of": [self.child.to_dict()]}


def dump_versioned(what: str, payload: dict[str, Any]) -> str:
    """``{"version": JSON_VERSION, what: payload}`` as JSON text."""
    return json.dumps({"version": JSON_VERSION, what: payload})


def load_versioned(what: str, text: str) -> Any:
    """The ``what`` payload of versioned JSON; ``ValueError`` for another version or shape."""
    data = json.loads(text)
    if not isinstance(data, dict) or data.get("version") != JSON_VERSION or what not in data:
        raise ValueError(f"{what} JSON must be version {JSON_VERSION} with a '{what}' object: {text[:200]!r}")
    return data[what]


def condition_from_dict(data: Any) -> Condition:
    """Rebuild a condition from ``to_dict`` output, validating it as the builder would."""
    if not isinstance(data, dict):
        raise ValueError(f"a condition must be a JSON object, not {data!r}")
    kind = data.get("kind")
    if kind == "leaf":
        topic = Topic.from_dict(data["topic"])
        path = tuple(data["path"])
        op = data["op"]
        if op is not None and op not in OPERATORS:
            raise ValueError(f"unknown operator {op!r} in condition JSON; known: {', '.join(OPERATORS)}")
        field_type = path_type(topic, path)
        return Leaf(topic, path, op, data["ref"] if op is None else check_ref(topic, path, field_type, op,
                                                                          data["ref"]))
    if kind == SilentFor.kind:
        raise ValueError(f"a silent_for deadline is not a condition and {_ALONE}: {data!r}")
    children = tuple(condition_from_dict(child) for child in data.get("of", ()))
    if kind == "all" and children:
        return AllOf(children)
    if kind == "any" and children:
        return AnyOf(children)
    if kind == "not" and len(children) == 1:
        return Not(children[0])
    raise ValueError(f"invalid condition JSON node {data!r}")


def trigger_from_dict(data: Any) -> Condition | SilentFor:
    """A condition or a ``silent_for`` deadline from its ``to_dict`` output."""
    if isinstance(data, dict) and data.get("kind") == SilentFor.kind:
        return SilentFor.from_dict(data)
    return condition_from_dict(data)


@dataclass(frozen=True)
class SilentFor:
    """A deadline: the ``topic`` has received no message for ``seconds``. Built by ``topic.silent_for``.

    Used as ``Event(topic.silent_for(2.0))``, the owner's engine fires the event once when
    ``seconds`` have passed since the last message of the topic it received or, if none came,
    since it started watching the event (engine start; for a component, its activation). It
    re-arms on the next message: a topic that goes silent, comes back and goes silent again fires
    twice. The deadline is a timer on the owner's loop, not a polled condition. Actions whose
    dynamic arguments read the topic get its last message if it is still within the topic's
    ``data_timeout`` when the deadline fires, else ``MissingTriggerData``.

    It stands alone: combining it with ``&``, ``|`` or ``~`` raises ``TypeError`` when written.
    ``seconds`` must be a positive, finite number (``ValueError`` otherwise). JSON:
    ``{"kind": "silent_for", "topic": ..., "seconds": ...}``, a node kind of condition JSON
    version 1 that is only valid at the top (``trigger_from_dict``).
    """

    topic: Topic
    seconds: float
    kind: ClassVar[str] = "silent_for"

    def __post_init__(self) -> None:
        if not isinstance(self.topic, Topic):
            raise TypeError(f"silent_for watches a Topic, not {self.topic!r}")
        if not is_positive_finite(self.seconds):
            raise ValueError(f"topic '{self.topic.name}': silent_for needs a positive, finite number of "
                             f"seconds, not {self.seconds!r}")
        object.__setattr__(self, "seconds", float(self.seconds))

    def topics(self) -> tuple[Topic, ...]:
        return (self.topic,)

    def __repr__(self) -> str:
        return f"{self.topic.name}.silent_for({self.seconds})"

    def _refuse(self, *_: Any) -> Any:
        raise TypeError(f"{self!r} {_ALONE}")

    __and__ = __rand__ = __or__ = __ror__ = __invert__ = _refuse

    def __bool__(self) -> bool:
        raise TypeError(f"{self!r} has no truth value: use it as an Event's trigger")

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "topic": self.topic.to_dict(), "seconds": self.seconds}

    @staticmethod
    def from_dict(data: Any) -> SilentFor:
        if not isinstance(data, dict) or data.get("kind") != SilentFor.kind or "topic" not in data \
                or "seconds" not in data:
            raise ValueError(f"invalid silent_for JSON {data!r}: expected kind, topic and seconds")
        return SilentFor(Topic.from_dict(data["topic"]), data["seconds"])

    def to_json(self) -> str:
        return dump_versioned("condition", self.to_dict())

    @staticmethod
    def from_json(text: str) -> SilentFor:
        return SilentFor.from_dict(load_versioned("condition", text))


class MsgPath:
    """A path into a topic's message: ``topic.msg.pose.pose.position.x``, ``topic.msg.ranges[0]``.

    Every message field is addressable, ``name`` and ``type`` included. Comparisons and the
    operator methods build condition leaves; used as an action argument, a path is filled from
    the trigger's data.
    """

    __slots__ = ("_path", "_topic", "_type")
    __hash__ = None  # type: ignore[assignment]  # == builds a condition

    def __init__(self, topic: Topic, path: tuple[str | int, ...],
                 field_type: FieldType | None = None) -> None:
        self._topic = topic
        self._path = path
        self._type = field_type or message_type(topic.ros_msg_type)

    @property
    def topic_(self) -> Topic:
        return self._topic

    @property
    def path_(self) -> tuple[str | int, ...]:
        return self._path

    def __getattr__(self, name: str) -> MsgPath:
        if name.startswith("_"):
            raise AttributeError(name)
        return MsgPath(self._topic, (*self._path, name), step(self._type, name, repr(self)))

    def __getitem__(self, index: int) -> MsgPath:
        if isinstance(index, bool) or not isinstance(index, int):
            raise TypeError(f"{self!r}: an index must be an int, not {index!r}")
        return MsgPath(self._topic, (*self._path, index), step(self._type, index, repr(self)))

    def __repr__(self) -> str:
        return _where(self._topic, self._path)

    def __bool__(self) -> bool:
        raise TypeError(f"{self!r} {_NO_TRUTH}")

    def _leaf(self, op: str, ref: Any) -> Leaf:
        return Leaf(self._topic, self._path, op, check_ref(self._topic, self._path, self._type, op, ref))

    def __eq__(self, ref: object) -> Leaf:  # type: ignore[override]
        return self._leaf("equals", ref)

    def __ne__(self, ref: object) -> Leaf:  # type: ignore[override]
        return self._leaf("not_equals", ref)

    def __gt__(self, ref: Any) -> Leaf:
        return self._leaf("greater_than", ref)

    def __ge__(self, ref: Any) -> Leaf:
        return self._leaf("greater_or_equal", ref)

    def __lt__(self, ref: Any) -> Leaf:
        return self._leaf("less_than", ref)

    def __le__(self, ref: Any) -> Leaf:
        return self._leaf("less_or_equal", ref)

    def __invert__(self) -> Leaf:
        return self.is_false()

    def is_true(self) -> Leaf:
        return self._leaf("equals", True)

    def is_false(self) -> Leaf:
        return self._leaf("equals", False)

    def is_in(self, ref: Any) -> Leaf:
        return self._leaf("is_in", ref)

    def not_in(self, ref: Any) -> Leaf:
        return self._leaf("not_in", ref)

    def contains(self, ref: Any) -> Leaf:
        """Substring for a string field; element (or, with a list, every element) for a sequence."""
        return self._leaf("contains_all" if isinstance(ref, list | tuple) else "contains", ref)

    def not_contains(self, ref: Any) -> Leaf:
        return self._leaf("not_contains_all" if isinstance(ref, list | tuple) else "not_contains", ref)

    def contains_any(self, ref: Any) -> Leaf:
        return self._leaf("contains_any", ref)

    def contains_all(self, ref: Any) -> Leaf:
        return self._leaf("contains_all", ref)

    def not_contains_any(self, ref: Any) -> Leaf:
        return self._leaf("not_contains_any", ref)

    def not_contains_all(self, ref: Any) -> Leaf:
        return self._leaf("not_contains_all", ref)

    def to_dict(self) -> dict[str, Any]:
        return {"topic": self._topic.to_dict(), "path": list(self._path)}

    def __reduce__(self) -> tuple[Any, ...]:
        return (MsgPath.from_dict, (self.to_dict(),))

    @staticmethod
    def from_dict(data: dict[str, Any]) -> MsgPath:
        topic = Topic.from_dict(data["topic"])
        path = tuple(data["path"])
        return MsgPath(topic, path, path_type(topic, path))


def path_type(topic: Topic, path: tuple[str | int, ...]) -> FieldType:
    field_type = message_type(topic.ros_msg_type)
    for depth, element in enumerate(path):
        field_type = step(field_type, element, _where(topic, path[:depth]))
    return field_type


def resolve_path(msg: Any, path: tuple[str | int, ...]) -> tuple[bool, Any]:
    """``(True, value)`` at ``path`` in ``msg`` (arrays as lists), or ``(False, None)`` if absent."""
    value = msg
    try:
        for element in path:
            value = value[element] if isinstance(element, int) else getattr(value, element)
    except (AttributeError, IndexError, TypeError):
        return False, None
    if type(value) in _SCALARS:
        return True, value
    if isinstance(value, array.array):
        return True, value.tolist()
    if hasattr(value, "tolist") and hasattr(value, "dtype"):  # numpy arrays of fixed-size fields
        return True, value.tolist()
    return True, value


def check_ref(topic: Topic, path: tuple[str | int, ...], field_type: FieldType, op: str, ref: Any) -> Any:
    """The reference value normalised (tuples → lists), or ``TypeError`` if ``op`` cannot apply."""
    ref = list(ref) if isinstance(ref, tuple | set | frozenset) else ref
    if _compatible(field_type, op, ref):
        return ref
    raise TypeError(f"condition on {_where(topic, path)} (a {field_type.describe()}): cannot apply "
                    f"'{op}' with {ref!r}")


def _compatible(field_type: FieldType, op: str, ref: Any) -> bool:
    element = field_type.element
    if op in EQUALITY:
        if element is not None:
            return isinstance(ref, list) and all(_scalar_fits(element, x) for x in ref)
        if field_type.message is not None:
            return isinstance(ref, field_type.message)
        return _scalar_fits(field_type, ref)
    if op in ORDERING:
        return element is None and field_type.message is None and _scalar_fits(field_type, ref) \
            and (field_type.python is not bool)
    if op in MEMBERSHIP:
        if field_type.python is str and isinstance(ref, str):
            return True
        return element is None and isinstance(ref, list) and all(_scalar_fits(field_type, x) for x in ref)
    if op in CONTAINS:
        if field_type.python is str:
            return isinstance(ref, str)
        return element is not None and _scalar_fits(element, ref)
    if op in LIST_MEMBERSHIP:
        target = element or field_type
        return isinstance(ref, list) and all(_scalar_fits(target, x) for x in ref)
    return False


def _scalar_fits(field_type: FieldType, value: Any) -> bool:
    if field_type.python in (str, bytes):
        return isinstance(value, field_type.python)
    if field_type.python is bool:
        return isinstance(value, bool)
    if field_type.is_numeric:  # int and float interchangeable
        return isinstance(value, int | float) and not isinstance(value, bool)
    return field_type.message is not None and isinstance(value, field_type.message)


def _operand(other: Any, symbol: str) -> Condition:
    if isinstance(other, Topic):
        return Leaf(other, (), None, None)
    if isinstance(other, Condition):
        return other
    if isinstance(other, SilentFor):
        raise TypeError(f"{other!r} {_ALONE}")
    raise TypeError(f"cannot combine a Condition with {other!r} using {symbol}: use conditions or topics")


def _flat(condition: Condition, kind: type[AllOf] | type[AnyOf]) -> tuple[Condition, ...]:
    return condition.children if isinstance(condition, kind) else (condition,)


def _where(topic: Topic, path: tuple[str | int, ...]) -> str:
    text = f"{topic.name}.msg"
    for element in path:
        text += f"[{element}]" if isinstance(element, int) else f".{element}"
    return text
