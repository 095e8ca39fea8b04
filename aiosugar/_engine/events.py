"""Events: what triggers actions — a condition, any message on a topic, a deadline, or a polled callable.

An ``Event`` is a declaration (immutable, shareable between owners); the state of its evaluation
lives in the engine of each owner that watches it.
"""

from __future__ import annotations

import inspect
import uuid
from collections.abc import Callable
from typing import Any, Literal

from aiosugar._core.checks import is_positive_finite
from aiosugar._engine.conditions import (
    Condition,
    Leaf,
    SilentFor,
    dump_versioned,
    load_versioned,
    trigger_from_dict,
)
from aiosugar._engine.topics import Topic
from aiosugar.ros.types import is_ros_node

Busy = Literal["drop", "queue", "latest", "restart"]
BUSY_POLICIES: tuple[str, ...] = ("drop", "queue", "latest", "restart")
#: Pending triggers a ``busy="queue"`` event keeps by default.
DEFAULT_QUEUE_SIZE = 1000
#: Polling rate of callable events without ``check_rate`` (the original Monitor's loop rate).
DEFAULT_CHECK_RATE = 100.0


class Event:
    """Fires actions when its trigger holds.

    ``trigger`` is a ``Condition`` (``battery.msg.data < 10.0``), a ``Topic`` (on-any: every new
    message fires), a deadline (``topic.silent_for(2.0)``: fires once when the topic has received
    nothing for that long, see ``SilentFor``), or a callable (``def`` or ``async def``, no
    arguments, returns a bool) polled at ``check_rate`` Hz. A ``def`` callable is called on the
    loop, so it must be quick (make a slow one ``async def``). A bound component action is refused
    as a condition.

    - ``on_change``: fire only on a False→True transition of the condition over the latest valid
      data (the state before the first evaluation is False); for an on-any event, only when the
      message differs from the previous one. A deadline is an edge by nature (it fires once per
      silence), so ``on_change`` changes nothing for it.
    - ``handle_once``: fire at most once.
    - ``keep_event_delay``: seconds after the actions finish during which the event stays busy.
    - ``busy``: what a trigger does while the event is busy: ``drop`` it (Sugarcoat's behaviour,
      logged), ``queue`` it (triggers run in order; at most ``queue_size`` wait, a trigger that
      finds the queue full is dropped, counted in ``EventStats.overflowed`` and logged), keep only
      the ``latest`` pending one, or ``restart`` (cancel the running actions and start on the new
      trigger).
    """

    def __init__(self, trigger: Condition | Topic | SilentFor | Callable[[], Any], *, on_change: bool = False,
                 handle_once: bool = False, keep_event_delay: float = 0.0, check_rate: float | None = None,
                 name: str | None = None, busy: Busy = "drop", id: str | None = None,
                 queue_size: int = DEFAULT_QUEUE_SIZE) -> None:
        self.id = id or uuid.uuid4().hex
        self.name = name or f"event_{self.id[:8]}"
        self.condition: Condition | None = None
        self.topic: Topic | None = None
        self.deadline: SilentFor | None = None
        self.callable: Callable[[], Any] | None = None
        if isinstance(trigger, Condition):
            self.condition = trigger
        elif isinstance(trigger, SilentFor):
            self.deadline = trigger
        elif isinstance(trigger, Topic):
            self.topic = trigger
            self.condition = Leaf(trigger, (), None, None)
        elif callable(trigger):
            _check_callable(trigger, self.name)
            self.callable = trigger
        else:
            raise TypeError(f"event '{self.name}': the trigger must be a Condition, a Topic or a callable "
                            f"(or a deadline, topic.silent_for(seconds)), not {trigger!r}")
        if busy not in BUSY_POLICIES:
            raise ValueError(f"event '{self.name}': busy must be one of {BUSY_POLICIES}, not {busy!r}")
        if isinstance(queue_size, bool) or not isinstance(queue_size, int) or queue_size < 1:
            raise ValueError(f"event '{self.name}': queue_size must be a positive int, not {queue_size!r}")
        if not is_positive_finite(keep_event_delay, zero=True):
            raise ValueError(f"event '{self.name}': keep_event_delay must be >= 0 seconds, "
                             f"not {keep_event_delay!r}")
        if check_rate is not None:
            if self.callable is None:
                raise ValueError(f"event '{self.name}': check_rate applies to callable events only")
            if not is_positive_finite(check_rate):
                raise ValueError(f"event '{self.name}': check_rate must be a positive rate in Hz, "
                                 f"not {check_rate!r}")
        self.on_change = bool(on_change)
        self.handle_once = bool(handle_once)
        self.keep_event_delay = float(keep_event_delay)
        self.check_rate = float(check_rate or DEFAULT_CHECK_RATE) if self.callable else None
        self.busy: Busy = busy
        self.queue_size = queue_size

    @property
    def kind(self) -> Literal["condition", "on_any", "deadline", "callable"]:
        if self.callable is not None:
            return "callable"
        if self.deadline is not None:
            return "deadline"
        return "on_any" if self.topic is not None else "condition"

    def topics(self) -> tuple[Topic, ...]:
        """Topics whose messages evaluate this event (for a deadline: the topic that re-arms it)."""
        if self.deadline is not None:
            return self.deadline.topics()
        return self.condition.topics() if self.condition is not None else ()

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Event) and other.id == self.id

    def __hash__(self) -> int:
        return hash(self.id)

    def __repr__(self) -> str:
        return f"Event({self.name!r}, kind={self.kind})"

    def to_dict(self) -> dict[str, Any]:
        if self.callable is not None:
            raise TypeError(f"event '{self.name}' has a callable condition: it cannot be serialised, "
                            "it is evaluated where the callable lives")
        trigger = self.deadline if self.deadline is not None else self.condition
        assert trigger is not None
        return {"id": self.id, "name": self.name, "kind": self.kind,
                "condition": trigger.to_dict(), "on_change": self.on_change,
                "handle_once": self.handle_once, "keep_event_delay": self.keep_event_delay, "busy": self.busy,
                "queue_size": self.queue_size}

    def to_json(self) -> str:
        return dump_versioned("event", self.to_dict())

    @staticmethod
    def from_json(text: str) -> Event:
        return Event.from_dict(load_versioned("event", text))

    @staticmethod
    def from_dict(data: dict[str, Any]) -> Event:
        trigger: Condition | Topic | SilentFor = trigger_from_dict(data["condition"])
        if (data["kind"] == "deadline") != isinstance(trigger, SilentFor):
            raise ValueError(f"event JSON of kind {data['kind']!r} cannot carry {trigger!r}")
        if data["kind"] == "on_any":
            if not (isinstance(trigger, Leaf) and trigger.op is None and not trigger.path):
                raise ValueError(f"on-any event JSON must carry a presence leaf: {data!r}")
            trigger = trigger.topic
        return Event(trigger, on_change=data["on_change"], handle_once=data["handle_once"],
                     keep_event_delay=data["keep_event_delay"], name=data["name"], busy=data["busy"],
                     id=data["id"], queue_size=data.get("queue_size", DEFAULT_QUEUE_SIZE))


def component_owner(fn: Any) -> Any | None:
    """The component ``fn`` is a bound method of, or None."""
    owner = getattr(fn, "__self__", None)
    return owner if getattr(type(owner), "__aiosugar_component__", False) else None


def is_component_action(fn: Any) -> bool:
    """A bound method of a component (or of any ROS node): what runs in a component's process."""
    if component_owner(fn) is not None:
        return True
    owner = getattr(fn, "__self__", None)
    if owner is None:
        return False
    return is_ros_node(owner)


def _check_callable(fn: Callable[..., Any], name: str) -> None:
    if is_component_action(fn):
        raise TypeError(f"event '{name}': {fn!r} is a component action; it cannot be a condition "
                        "(write a function that returns a bool)")
    try:
        signature = inspect.signature(fn)
    except (TypeError, ValueError):
        return
    named = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD,
             inspect.Parameter.KEYWORD_ONLY)
    required = [p for p in signature.parameters.values() if p.default is p.empty and p.kind in named]
    if required:
        raise TypeError(f"event '{name}': a callable condition is called without arguments, but {fn!r} "
                        f"requires {', '.join(p.name for p in required)}")
    annotation = signature.return_annotation
    if annotation not in (signature.empty, bool, "bool"):
        raise TypeError(f"event '{name}': a callable condition must return bool, {fn!r} is annotated "
                        f"{annotation!r}")
