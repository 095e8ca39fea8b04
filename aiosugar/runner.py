"""Running an event's actions: busy policies, ``keep_event_delay``, ``handle_once``, outcomes."""

from __future__ import annotations

import contextlib
import functools
import inspect
import logging
import time
from collections import deque
from collections.abc import Callable, Mapping
from typing import Any

import anyio
from anyio.abc import TaskGroup

from ._log import RateLimitedLog
from .action import Action
from .events import Event
from .outcomes import ActionOutcome, EventRun, EventStats, Trigger

log = logging.getLogger("aiosugar.engine")
_limited = RateLimitedLog(log)
#: a queue this long is reported (it grows when triggers outpace the actions)
_QUEUE_WARNING = 10_000


async def run_action(action: Action, data: Mapping[str, Any], limiter: anyio.CapacityLimiter,
                     owner: str) -> ActionOutcome:
    """Run one action: ``async def`` on the loop, sync in a worker thread; never raises but cancellation.

    A sync action cannot be interrupted: on cancellation its thread is abandoned (it finishes on
    its own) and the outcome says ``cancelled``.
    """
    started = time.monotonic()
    try:
        args, kwargs = action.bind(data)
        with anyio.fail_after(action.timeout) if action.timeout else contextlib.nullcontext():
            if action.is_async:
                result = await action.method(*args, **kwargs)
            else:
                result = await anyio.to_thread.run_sync(functools.partial(action.method, *args, **kwargs),
                                                        limiter=limiter, abandon_on_cancel=True)
                if inspect.isawaitable(result):
                    result = await result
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
    accepted trigger makes the event inert.
    """

    def __init__(self, event: Event, actions: list[Action], task_group: TaskGroup,
                 execute: Callable[[Action, Mapping[str, Any], Trigger], Any],
                 finished: Callable[[EventRun], None], stats: EventStats, owner: str) -> None:
        self.event = event
        self.actions = actions
        self.inert = False
        self._tg = task_group
        self._execute = execute
        self._finished = finished
        self._stats = stats
        self._owner = owner
        self._busy = False
        self._pending: deque[Trigger] = deque()
        self._scope: anyio.CancelScope | None = None

    def submit(self, trigger: Trigger) -> None:
        if self.inert:
            return
        self._stats.triggers += 1
        if not self._busy:
            self._start(trigger)
            return
        policy = self.event.busy
        if policy == "drop":
            self._stats.dropped += 1
            _limited.log(logging.INFO, f"drop:{self._owner}:{self.event.id}",
                         "%s: event '%s' is busy: trigger dropped (%d dropped so far; busy='drop')",
                         self._owner, self.event.name, self._stats.dropped)
        elif policy == "queue":
            self._pending.append(trigger)
            if len(self._pending) % _QUEUE_WARNING == 0:
                log.warning("%s: event '%s' has %d queued triggers", self._owner, self.event.name,
                            len(self._pending))
        elif policy == "latest":
            if self._pending:
                self._pending.clear()
                self._stats.coalesced += 1
                log.debug("%s: event '%s': pending trigger replaced by a newer one", self._owner,
                          self.event.name)
            self._pending.append(trigger)
        else:  # restart
            self._pending.clear()
            self._pending.append(trigger)
            if self._scope is not None:
                self._stats.restarted += 1
                self._scope.cancel()

    def _start(self, trigger: Trigger) -> None:
        self._busy = True
        if self.event.handle_once:
            self.inert = True
        self._tg.start_soon(self._run, trigger, name=f"aiosugar-event:{self.event.name}")

    async def _run(self, trigger: Trigger | None) -> None:
        try:
            while trigger is not None:
                self._finished(await self._run_actions(trigger))
                if self.event.keep_event_delay:
                    with anyio.CancelScope() as self._scope:
                        await anyio.sleep(self.event.keep_event_delay)
                trigger = self._pending.popleft() if self._pending and not self.inert else None
        finally:
            self._scope = None
            self._busy = False

    async def _run_actions(self, trigger: Trigger) -> EventRun:
        run = EventRun(trigger)
        self._stats.runs += 1
        with anyio.CancelScope() as self._scope:
            for action in self.actions:
                run.outcomes.append(await self._execute(action, trigger.data, trigger))
        if self._scope.cancelled_caught:  # restarted: say which actions did not complete
            now = time.monotonic()
            done = len(run.outcomes)
            run.outcomes.extend(ActionOutcome(action.name, now, now, cancelled=True)
                                for action in self.actions[done:])
        self._scope = None
        return run
