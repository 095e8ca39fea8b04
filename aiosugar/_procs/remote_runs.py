"""Runs of events in component processes, as the launcher's ``wait_for`` sees them.

Every engine publishes one ``ActionTrace`` per action of every run on ``<node>/action_trace``
(actions cut short included), for ROS tools. The launcher does not read those: any process on
the graph may publish on a topic. A component process instead reports each completed run of a
routed event over its private control pipe (``run_line``), and the launcher rebuilds it
(``RemoteRuns.feed``) into the ``EventRun`` that ``Launcher.wait_for`` returns for that owner:
the same run as in the launcher's process. Its trigger data are the messages themselves
(serialised by rclpy in the child, rebuilt as message objects of their types here), with the
trigger's receptions; its results are what the results rule of ``aiosugar._component.results``
made of them in the child (a message stays a message); an error arrives as a
``RemoteActionError`` whose ``kind`` is its type's name there (a ``ResultNotSendableError`` for
a result that could not cross, as in the launcher's process). A report longer than the control
channel's limit first leaves out the trigger's messages (``run.data`` is then empty, and the
launcher logs which topics were left out), then replaces each result or error with a
``ResultTooLarge`` error.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

from aiosugar._component import results
from aiosugar._core.exceptions import EngineStoppedError, RemoteActionError
from aiosugar._engine.events import Event
from aiosugar._engine.outcomes import ActionOutcome, EventRun, Trigger
from aiosugar._engine.owner import Owner
from aiosugar._engine.waiters import RunWaiters
from aiosugar._procs.control import LINE_LIMIT, line

log = logging.getLogger("aiosugar.launcher")


def run_line(run: EventRun, number: int) -> bytes:
    """The control line reporting ``run``, the process's ``number``-th report (1, 2, ...: the
    launcher counts a number skipped as a lost report), at most ``LINE_LIMIT`` bytes."""
    outcomes = [_outcome_fields(outcome) for outcome in run.outcomes]
    report: dict[str, Any] = {"event_id": run.event.id, "started": run.trigger.stamp, "outcomes": outcomes,
                              "receptions": run.trigger.receptions, "owner": run.owner, "seq": run.seq,
                              "n": number}
    data = {topic: results.encode(msg) for topic, msg in run.trigger.data.items()}
    size = sum(len(fields.get("cdr", "")) for fields in data.values())
    encoded = line({"run": {**report, "data": data}}) if size <= LINE_LIMIT else b""
    if encoded and len(encoded) <= LINE_LIMIT:
        return encoded
    if data:
        report["data_left_out"] = {"topics": sorted(data), "size": len(encoded) or size}
        encoded = line({"run": report})
        if len(encoded) <= LINE_LIMIT:
            return encoded
    for fields in outcomes:
        if "result" not in fields and "error" not in fields:
            continue
        size = len(line(fields.pop("result", {}))) + len(fields.pop("error", {}).get("message", ""))
        fields["error"] = {"type": "ResultTooLarge",
                           "message": f"its result or error ({size} characters of JSON) is too large "
                                      "for the control channel"}
        fields["ok"] = False
    return line({"run": report})


def _outcome_fields(outcome: ActionOutcome) -> dict[str, Any]:
    fields: dict[str, Any] = {"action": outcome.action, "started": outcome.started, "ended": outcome.ended,
                              "ok": outcome.ok}
    if outcome.ok:
        try:
            fields["result"] = results.encode(outcome.result)
        except Exception as exc:  # crossed in the child already (see BaseComponent): not expected
            fields["ok"] = False
            fields["error"] = results.encode_error(exc)
    elif outcome.cancelled or outcome.error is None:
        fields["cancelled"] = True
    else:
        fields["error"] = results.encode_error(outcome.error)
    return fields


class RemoteRuns(Owner):
    """The runs of the events watched by one component process (and the processes that replace
    it), as its process reports them, in the order it completed them."""

    def __init__(self, events: dict[str, tuple[Event, int]],
                 sink: Callable[[EventRun], None] | None = None) -> None:
        """``events``: event id (as the child knows it) → the recipe's event and its action
        count; ``sink`` gets every run rebuilt (before any waiter)."""
        self._events = events
        self._waiters = RunWaiters()
        self._sink = sink
        #: the process whose reports are being read, and the number of its last report
        self._reporter: tuple[int, int] = (0, 0)
        #: reports known lost (a report number skipped)
        self.gaps = 0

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

    def feed(self, message: dict[str, Any], pid: int = 0) -> None:
        """A ``run`` message of process ``pid`` (see ``run_line``); ``ValueError`` if malformed.
        A report number skipped is counted in ``gaps`` and logged."""
        try:
            self._count(pid, int(message.get("n", 0)))
            known = self._events.get(str(message["event_id"]))
            if known is None:
                return  # an event this launcher does not route
            owner, seq = str(message.get("owner", "")), int(message.get("seq", 0))
            outcomes = [_outcome(fields) for fields in message["outcomes"]]
            started = float(message["started"])
            data = _data(known[0], message.get("data") or {})
            receptions = {str(key): int(value) for key, value in (message.get("receptions") or {}).items()}
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise ValueError(f"malformed run report: {exc!r}") from None
        left_out = message.get("data_left_out")
        if isinstance(left_out, dict):
            log.warning("event '%s': the messages of its trigger (%s) were left out of the run's report "
                        "(%s bytes, over the control channel's limit): run.data is empty", known[0].name,
                        ", ".join(map(str, left_out.get("topics", ()))), left_out.get("size"))
        run = EventRun(Trigger(known[0], data, receptions, started), outcomes, owner, seq)
        if self._sink is not None:
            self._sink(run)
        self._waiters.resolve(run)

    def _count(self, pid: int, number: int) -> None:
        """Check that report ``number`` of ``pid`` follows the last one (a new process starts
        at 1)."""
        if number <= 0:
            return
        last_pid, last = self._reporter
        expected = last + 1 if pid == last_pid else 1
        self._reporter = (pid, number)
        if number > expected:
            self.gaps += number - expected
            log.error("run reports %d to %d of process %d were lost (%d lost in all)", expected,
                      number - 1, pid, self.gaps)


def _outcome(fields: dict[str, Any]) -> ActionOutcome:
    """Times are the child's ``time.monotonic()``: one clock for every process of the host."""
    action, started, ended = str(fields["action"]), float(fields["started"]), float(fields["ended"])
    if fields.get("ok"):
        try:
            result = results.decode(fields.get("result"))
        except ValueError as exc:  # a message type not installed here, or bytes that are not it
            error = RemoteActionError(type(exc).__name__, f"its result could not be rebuilt here: {exc}")
            return ActionOutcome(action, started, ended, error=error)
        return ActionOutcome(action, started, ended, result=result)
    if fields.get("cancelled"):
        return ActionOutcome(action, started, ended, cancelled=True)
    error = fields.get("error") or {}
    remote = results.remote_error(str(error.get("type", "Error")), str(error.get("message", "")))
    return ActionOutcome(action, started, ended, error=remote)


def _data(event: Event, encoded: dict[str, Any]) -> dict[str, Any]:
    """The trigger's messages, rebuilt; one that cannot be (its type is not installed here) is
    left out and logged."""
    data: dict[str, Any] = {}
    for topic, fields in encoded.items():
        try:
            data[str(topic)] = results.decode(fields)
        except ValueError as exc:
            log.warning("event '%s': the message of '%s' in its trigger could not be rebuilt here, left "
                        "out of run.data: %s", event.name, topic, exc)
    return data
