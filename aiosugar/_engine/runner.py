"""Running an event's actions: busy policies, ``keep_event_delay``, ``handle_once``, outcomes."""

from __future__ import annotations

import asyncio
import logging
import time
from collections import deque
from collections.abc import Callable, Mapping
from typing import Any

import anyio

from aiosugar._core.callables import call_work
from aiosugar._core.log import RateLimitedLog
from aiosugar._engine.action import Action
from aiosugar._engine.events import Event
from aiosugar._engine.outcomes import ActionOutcome, EventRun, EventStats, Trigger

log = logging.getLogger("aiosugar.engine")
_limited = RateLimitedLog(log)
#: a queue this long is reported (it grows when triggers outpace the actions)
_QUEUE_WARNING = 10_000


async def run_action(action: Action, data: Mapping[str, Any], limiter: anyio.CapacityLimiter,
                     owner: str) -> ActionOutcome:
    """Run one action by the rule for work (``call_work``: ``async def`` on the loop, ``def`` in
    a worker thread, at most ``limiter``'s tokens at a time); never raises but cancellation.

    A sync action cannot be interrupted: on cancellation its thread is abandoned (it finishes on
    its own) and the outcome says ``cancelled``.
    """
    started = time.monotonic()
    try:
        args, kwargs = action.bind(data)
        if action.timeout is None and action.is_async:  # call_work's own path, without its coroutine
            result = await action.method(*args, **kwargs)
        elif action.timeout is None:
            result = await call_work(action.method, args, kwargs, limiter=limiter)
        else:
            with anyio.fail_after(action.timeout):
                result = await call_work(action.method, args, kwargs, limiter=limiter)
    except anyio.get_cancelled_exc_class():
        log.debug("%s: action '%s' cancelled", owner, action.name)
        raise
    except Exception as exc:
        if isinstance(exc, TimeoutError) and action.timeout:
            exc = TimeoutError(f"action '{action.name}' did not finish within {action.timeout} s")
        _limited.log(logging.ERROR, f"action:{owner}:{action.name}", "%s: action '%s' failed: %r", owner,
                     action.name, exc, exc_info=exc)
        return ActionOutcome(action.name, started, time.monotonic(), error=exc)
    outcome = ActionOutcome(action.name, started, time.monotonic(), result=result)
    log.debug("%s: action '%s' done in %.3f s", owner, action.name, outcome.ended - started)
    return outcome


class EventRunner:
    """Decides what a trigger does, given the event's busy policy, and runs accepted triggers.

    The event is busy from the start of a run until its actions finished plus
    ``keep_event_delay``. Actions of one trigger run in order. With ``handle_once`` the first
    accepted trigger makes the event inert. Each event has one long-lived task in the engine's
    task group (``serve``), woken by a future when a trigger is accepted: starting a run costs a
    wake-up, not a task spawn. Only ``busy="restart"`` events pay for a cancel scope per run.
    """

    def __init__(self, event: Event, actions: list[Action], limiter: anyio.CapacityLimiter,
                 traced: Callable[[ActionOutcome, Trigger | None], None],
                 finished: Callable[[EventRun], None], stats: EventStats, owner: str,
                 discarded: Callable[[Trigger], None] | None = None) -> None:
        """``discarded`` is called with each trigger the busy policy drops or replaces (never run)."""
        self.event = event
        self.actions = actions
        self.inert = False
        self._limiter = limiter
        self._traced = traced
        self._finished = finished
        self._stats = stats
        self._owner = owner
        self._discarded = discarded
        self._busy = False
        #: the trigger that made an idle event busy, until ``serve`` starts it
        self._accepted: Trigger | None = None
        self._pending: deque[Trigger] = deque()
        self._wakeup: asyncio.Future[None] | None = None
        self._scope: anyio.CancelScope | None = None

    def submit(self, trigger: Trigger) -> None:
        if self.inert:
            return
        self._stats.triggers += 1
        if not self._busy:
            self._busy = True
            if self.event.handle_once:
                self.inert = True
            self._accepted = trigger
            if self._wakeup is not None and not self._wakeup.done():
                self._wakeup.set_result(None)
            return
        policy = self.event.busy
        if policy == "drop":
            self._stats.dropped += 1
            _limited.log(logging.INFO, f"drop:{self._owner}:{self.event.id}",
                         "%s: event '%s' is busy: trigger dropped (%d dropped so far; busy='drop')",
                         self._owner, self.event.name, self._stats.dropped)
            if self._discarded is not None:
                self._discarded(trigger)
        elif policy == "queue":
            if len(self._pending) >= self.event.queue_size:
                self._stats.overflowed += 1
                _limited.log(logging.WARNING, f"overflow:{self._owner}:{self.event.id}",
                             "%s: event '%s' has %d queued triggers (its queue_size): trigger dropped "
                             "(%d dropped so far; busy='queue')", self._owner, self.event.name,
                             len(self._pending), self._stats.overflowed)
                return
            self._pending.append(trigger)
            if len(self._pending) % _QUEUE_WARNING == 0:
                log.warning("%s: event '%s' has %d queued triggers", self._owner, self.event.name,
                            len(self._pending))
        elif policy == "latest" or self._scope is None:  # restart while waiting: newest wins
            self._replace_pending(trigger, replace_accepted=policy == "restart")
        else:  # restart while the actions run: cut them short
            if self._discarded is not None:
                for replaced in self._pending:
                    self._discarded(replaced)
            self._pending.clear()
            self._pending.append(trigger)
            self._stats.restarted += 1
            self._scope.cancel()

    def _replace_pending(self, trigger: Trigger, replace_accepted: bool) -> None:
        if replace_accepted and self._accepted is not None:  # accepted but not started yet
            replaced, self._accepted = self._accepted, trigger
        elif self._pending:
            replaced, self._pending[-1] = self._pending[-1], trigger
        else:
            self._pending.append(trigger)
            return
        if self._discarded is not None:
            self._discarded(replaced)
        self._stats.coalesced += 1
        log.debug("%s: event '%s': pending trigger replaced by a newer one", self._owner, self.event.name)

    async def serve(self) -> None:
        """Run accepted triggers one after the other, for the lifetime of the engine."""
        loop = asyncio.get_running_loop()
        while True:
            if self._accepted is None and not self._pending:
                self._busy = False
                self._wakeup = loop.create_future()
                await self._wakeup
            trigger, self._accepted = self._accepted or self._pending.popleft(), None
            await self._run(trigger)
            if self.event.keep_event_delay:
                await anyio.sleep(self.event.keep_event_delay)

    async def _run(self, trigger: Trigger) -> None:
        run = EventRun(trigger)
        self._stats.runs += 1
        try:
            if self.event.busy == "restart":
                with anyio.CancelScope() as self._scope:
                    await self._run_actions(run)
                self._scope = None
            else:
                await self._run_actions(run)
        finally:
            if len(run.outcomes) < len(self.actions):  # cut short: say which actions did not complete
                now = time.monotonic()
                for action in self.actions[len(run.outcomes):]:
                    outcome = ActionOutcome(action.name, now, now, cancelled=True)
                    self._traced(outcome, trigger)  # every action of a run is traced once
                    run.outcomes.append(outcome)
            self._finished(run)

    async def _run_actions(self, run: EventRun) -> None:
        trigger = run.trigger
        for action in self.actions:
            outcome = await run_action(action, trigger.data, self._limiter, self._owner)
            self._traced(outcome, trigger)
            run.outcomes.append(outcome)
