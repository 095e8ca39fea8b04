"""Runs of events in component processes, as the launcher's ``wait_for`` sees them.

Every engine publishes one ``ActionTrace`` per action of every run on ``<node>/action_trace``
(actions cut short included), for ROS tools. The launcher does not read those: any process on
the graph may publish on a topic. A component process instead reports each completed run of a
routed event over its private control pipe (``run_line``), and the launcher rebuilds it
(``RemoteRuns.feed``) into the ``EventRun`` that ``Launcher.wait_for`` returns for that owner.
Trigger data stays in the child; results are the JSON the child sent (a value that is not JSON
arrives as its ``repr``; results that would make the line longer than the control channel's
limit arrive as a ``ResultTooLarge`` error instead).
"""

from __future__ import annotations

import json
from typing import Any

from aiosugar._core.exceptions import EngineStoppedError, RemoteActionError
from aiosugar._engine.events import Event
from aiosugar._engine.outcomes import ActionOutcome, EventRun, Trigger
from aiosugar._engine.owner import Owner
from aiosugar._engine.waiters import RunWaiters
from aiosugar._procs.control import LINE_LIMIT, line


def run_line(run: EventRun) -> bytes:
    """The control line reporting ``run`` (at most ``LINE_LIMIT`` bytes)."""
    outcomes = [_outcome_fields(outcome) for outcome in run.outcomes]
    message = {"run": {"event_id": run.event.id, "started": run.trigger.stamp, "outcomes": outcomes}}
    encoded = line(message)
    if len(encoded) <= LINE_LIMIT:
        return encoded
    for fields in outcomes:
        if "result" not in fields and "error" not in fields:
            continue
        size = len(fields.pop("result", "")) + len(fields.pop("error", {}).get("message", ""))
        fields["error"] = {"type": "ResultTooLarge",
                           "message": f"its result or error ({size} characters of JSON) is too large "
                                      "for the control channel"}
        fields["ok"] = False
    return line(message)


def _outcome_fields(outcome: ActionOutcome) -> dict[str, Any]:
    fields: dict[str, Any] = {"action": outcome.action, "started": outcome.started, "ended": outcome.ended,
                              "ok": outcome.ok}
    if outcome.ok:
        fields["result"] = _json_or_repr(outcome.result)
    elif outcome.cancelled or outcome.error is None:
        fields["cancelled"] = True
    else:
        fields["error"] = {"type": type(outcome.error).__name__, "message": str(outcome.error)}
    return fields


class RemoteRuns(Owner):
    """The runs of the events watched by one component process, as its process reports them."""

    def __init__(self, events: dict[str, tuple[Event, int]]) -> None:
        """``events``: event id (as the child knows it) → the recipe's event and its action count."""
        self._events = events
        self._waiters = RunWaiters()

    def watches(self, event: Event) -> bool:
        """True when the process runs ``event`` (by the id the child knows it by)."""
        return event.id in self._events

    async def wait_for(self, event: Event, timeout: float | None = None) -> EventRun:
        """The next run of ``event`` this process reports."""
        if not self.watches(event):
            raise ValueError(f"event '{event.name}' is not watched by this component process")
        return await self._waiters.wait(event.id, timeout,
                                        lambda: f"event '{event.name}' did not run within {timeout} s")

    def close(self) -> None:
        self._waiters.fail_all(EngineStoppedError("the component process stopped"))

    def feed(self, message: dict[str, Any]) -> None:
        """A ``run`` message of the process (see ``run_line``); ``ValueError`` if malformed."""
        try:
            known = self._events.get(str(message["event_id"]))
            if known is None:
                return  # an event this launcher does not route
            outcomes = [_outcome(fields) for fields in message["outcomes"]]
            started = float(message["started"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"malformed run report: {exc!r}") from None
        self._waiters.resolve(EventRun(Trigger(known[0], {}, {}, started), outcomes))


def _outcome(fields: dict[str, Any]) -> ActionOutcome:
    """Times are the child's ``time.monotonic()``: one clock for every process of the host."""
    action, started, ended = str(fields["action"]), float(fields["started"]), float(fields["ended"])
    if fields.get("ok"):
        return ActionOutcome(action, started, ended, result=json.loads(fields.get("result") or "null"))
    if fields.get("cancelled"):
        return ActionOutcome(action, started, ended, cancelled=True)
    error = fields.get("error") or {}
    remote = RemoteActionError(str(error.get("type", "Error")), str(error.get("message", "")))
    return ActionOutcome(action, started, ended, error=remote)


def _json_or_repr(value: Any) -> str:
    try:
        return json.dumps(value)
    except (TypeError, ValueError):
        return json.dumps(repr(value))
