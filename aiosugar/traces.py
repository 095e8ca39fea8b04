"""Runs of events in component processes, rebuilt from the action traces their engines publish.

Every engine publishes one ``ActionTrace`` per action of every run on ``<node>/action_trace``
(actions cut short included). The launcher subscribes to the trace topic of each component
process that watches events and assembles the traces of one trigger (same event id and trigger
id) into an ``EventRun`` once all the actions that owner runs for the event have reported: what
``Launcher.wait_for`` returns for a remote owner. Trigger data stays in the child; results are
the JSON the child published (a value that is not JSON arrives as its ``repr``).
"""

from __future__ import annotations

import json
import time
from typing import Any

from aiosugar_interfaces.msg import ActionTrace

from ._waiters import RunWaiters
from .errors import EngineStoppedError, RemoteActionError
from .events import Event
from .outcomes import ActionOutcome, EventRun, Trigger
from .ros.abc import RosNode, Subscription

#: a trace topic keeps this many traces for a slow reader
_TRACE_DEPTH = 100


class RemoteRuns:
    """The runs of the events watched by one component process, from its trace topic."""

    def __init__(self, node: RosNode, trace_topic: str, events: dict[str, tuple[Event, int]]) -> None:
        """``events``: event id (as the child knows it) → the recipe's event and its action count."""
        self._events = events
        self._partial: dict[tuple[str, str], list[ActionOutcome]] = {}
        self._waiters = RunWaiters()
        self._subscription: Subscription = node.subscribe(trace_topic, ActionTrace, _TRACE_DEPTH,
                                                          handler=self._on_trace)

    def watches(self, event_id: str) -> bool:
        return event_id in self._events

    async def wait_for(self, event_id: str, timeout: float | None) -> EventRun:
        """The next run of the event (by the child's event id) this process completes."""
        event = self._events[event_id][0]
        return await self._waiters.wait(event_id, timeout,
                                        lambda: f"event '{event.name}' did not run within {timeout} s")

    def close(self) -> None:
        self._subscription.close()
        self._waiters.fail_all(EngineStoppedError("the component process stopped"))

    def _on_trace(self, msg: ActionTrace) -> None:
        known = self._events.get(msg.event_id)
        if known is None:
            return  # executed directly, or an event this launcher does not route
        event, expected = known
        key = (msg.event_id, msg.trigger_id)
        outcomes = self._partial.setdefault(key, [])
        outcomes.append(_outcome(msg))
        if len(outcomes) < expected:
            return
        del self._partial[key]
        self._waiters.resolve(EventRun(Trigger(event, {}, {}, outcomes[0].started), outcomes))


def _outcome(msg: ActionTrace) -> ActionOutcome:
    offset = time.monotonic() - time.time()  # the stamps are wall clock; outcomes are monotonic
    started = msg.start.sec + msg.start.nanosec * 1e-9 + offset
    ended = msg.end.sec + msg.end.nanosec * 1e-9 + offset
    if msg.success:
        return ActionOutcome(msg.action, started, ended, result=json.loads(msg.result_json or "null"))
    error: dict[str, Any] = json.loads(msg.error_json or "{}")
    if error.get("type") == "Cancelled":
        return ActionOutcome(msg.action, started, ended, cancelled=True)
    remote = RemoteActionError(str(error.get("type", "Error")), str(error.get("message", "")))
    return ActionOutcome(msg.action, started, ended, error=remote)
