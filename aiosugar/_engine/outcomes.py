"""What running an event produces: the trigger, one outcome per action, the run record."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from aiosugar._engine.events import Event


@dataclass(slots=True)
class Trigger:
    """One firing of an event: the data its actions see, and the receptions it consumed."""

    event: Event
    #: topic name → the message the actions read (latest valid one when the event fired)
    data: dict[str, Any]
    #: blackboard key → reception id of each message that fired it
    receptions: dict[str, int]
    #: monotonic time of the firing
    stamp: float

    @property
    def id(self) -> str:
        return ",".join(f"{key}#{reception}" for key, reception in self.receptions.items())


@dataclass(slots=True)
class ActionOutcome:
    """Result or error of one action run (times are monotonic seconds)."""

    action: str
    started: float
    ended: float
    result: Any = None
    error: BaseException | None = None
    cancelled: bool = False

    @property
    def ok(self) -> bool:
        return self.error is None and not self.cancelled


@dataclass(slots=True)
class EventRun:
    """A trigger and the outcomes of its actions, in order (what ``wait_for`` returns)."""

    trigger: Trigger
    outcomes: list[ActionOutcome] = field(default_factory=list)
    #: the fully qualified node name of the engine that ran it ("" until it completed)
    owner: str = ""
    #: that engine's run number: 1, 2, ... in completion order, per process (0 until it completed)
    seq: int = 0

    @property
    def event(self) -> Event:
        return self.trigger.event

    @property
    def data(self) -> dict[str, Any]:
        return self.trigger.data

    @property
    def results(self) -> list[Any]:
        return [outcome.result for outcome in self.outcomes]

    @property
    def ok(self) -> bool:
        return all(outcome.ok for outcome in self.outcomes)


@dataclass
class EventStats:
    """Counters of one event in one engine: nothing is lost without being counted."""

    evaluations: int = 0
    triggers: int = 0
    runs: int = 0
    #: triggers discarded because the event was busy (``busy="drop"``); in the Monitor, also
    #: forwarded triggers its component never took (see ``aiosugar._component.relay``)
    dropped: int = 0
    #: triggers discarded because the queue of pending ones was full (``busy="queue"``, ``queue_size``)
    overflowed: int = 0
    #: pending triggers replaced by a newer one (``busy="latest"``, or ``"restart"`` before a run;
    #: in the Monitor, also while the component's process is down)
    coalesced: int = 0
    #: runs cut short by a newer trigger (``busy="restart"``)
    restarted: int = 0
    #: evaluations that raised (counted as False)
    evaluation_errors: int = 0
