"""Component fallbacks: what a component does about its own failure, as an explicit state machine.

``BaseComponent(..., fallbacks=ComponentFallbacks(...))`` declares, per failure level, a
``Fallback``: actions tried in order, each ``max_retries`` times. The component runs them itself
(in a child process too: the declarations travel with it) whenever its ``health_status`` reports
a failure.

**Which fallback.** An algorithm failure runs ``on_algorithm_fail``, a component failure
``on_component_fail``, a system failure ``on_system_fail``; ``on_any_fail`` stands in for a
level whose own slot is not set, and is the one for a general failure (``set_failure()``). No
matching slot: nothing runs (and nothing gives up). The slot is chosen again before every
attempt, from the failure the component reports at that moment; the failure code is never
rewritten (Sugarcoat rewrote it to "general" for ``on_any_fail``).

**The attempt sequence** of ``Fallback([a, b], max_retries=2)``: a, a, b, b, then the component
gives up: ``on_giveup`` runs (its own sequence, by default one attempt per action, so a single
giveup action runs once), then nothing more until the component is healthy again. ``max_retries``
is the number of attempts per action (``None``: one); ``Fallback(a)`` and ``Fallback([a])`` are
the same. Sugarcoat's list fallbacks ran every action after the first once too often (a, a, b, b,
b) and ``None`` meant "forever" for a single action but "once" for a list.

**Attempts.** The first attempt starts as soon as the failure is reported, each later one
``1/rate`` s after the previous one ended, as long as the component still fails; one at a time,
never overlapping. They run on the loop as a task of the component: ``async def`` actions on the
loop, sync ones in a worker thread (``runner.run_action``), so the loop never waits for a
fallback. An attempt whose result is truthy recovers the component: it is set healthy. An
exception (logged with the error), a falsy result or a timeout (``Action(timeout=...)``) is a
failed attempt, and the sequence goes on.

**Recovery.** Whenever the component becomes healthy (a successful attempt, or anything calling
``health_status.set_healthy()``, configure and activate included), every budget is reset and the
giveup is cleared: the next failure starts each sequence from its first attempt. A health change
during an attempt is judged when the attempt ends, by the health at that time: a restart that
passes through a healthy configure and then fails to activate is a failed attempt, not a recovery.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import anyio
from aiosugar_interfaces.msg import ComponentStatus

from aiosugar._component.status import Status
from aiosugar._core.checks import is_positive_finite
from aiosugar._engine.action import Action, ActionBinder
from aiosugar._engine.runner import run_action

log = logging.getLogger("aiosugar.fallbacks")

#: the slot of each failure level; ``on_any_fail`` covers an unset one (and the general failure)
_LEVEL_SLOTS = {ComponentStatus.STATUS_FAILURE_ALGORITHM_LEVEL: "on_algorithm_fail",
          ComponentStatus.STATUS_FAILURE_COMPONENT_LEVEL: "on_component_fail",
          ComponentStatus.STATUS_FAILURE_SYSTEM_LEVEL: "on_system_fail"}
GIVEUP = "on_giveup"
SLOTS = ("on_any_fail", "on_component_fail", "on_algorithm_fail", "on_system_fail", GIVEUP)
#: how many attempts ``FallbacksState.attempts`` keeps (the most recent)
HISTORY = 100


class Fallback:
    """``action`` (an ``Action`` or a list of them), each tried ``max_retries`` times in order.

    ``max_retries`` is a number of attempts, not of repetitions: ``Fallback([a, b], max_retries=2)``
    tries a, a, b, b and is then exhausted; ``None`` (the default) means one attempt per action. A
    single action is a one-element list. Actions take static arguments only (a fallback has no
    trigger data).
    """

    def __init__(self, action: Action | Iterable[Action], max_retries: int | None = None) -> None:
        actions = [action] if isinstance(action, Action) else list(action)
        if not actions:
            raise ValueError("a Fallback needs at least one action")
        for item in actions:
            if not isinstance(item, Action):
                raise TypeError(f"a Fallback takes Action objects, not {item!r}")
            if item.topics():
                raise ValueError(f"fallback action '{item.name}' reads trigger data (message paths); "
                                 "a fallback has none: give it static arguments")
        if max_retries is not None and (isinstance(max_retries, bool) or not isinstance(max_retries, int)
                                        or max_retries < 1):
            raise ValueError(f"max_retries must be a positive number of attempts or None, "
                             f"not {max_retries!r}")
        self.actions: tuple[Action, ...] = tuple(actions)
        self.max_retries = max_retries

    @property
    def attempts_per_action(self) -> int:
        return 1 if self.max_retries is None else self.max_retries

    def sequence(self) -> list[Action]:
        """Every attempt of the fallback, in order (what runs before it is exhausted)."""
        return [action for action in self.actions for _ in range(self.attempts_per_action)]

    def __repr__(self) -> str:
        return f"Fallback({list(self.actions)!r}, max_retries={self.max_retries!r})"


class ComponentFallbacks:
    """A component's fallbacks per failure level, and ``on_giveup`` (see the module docstring).

    Each slot takes a ``Fallback``, an ``Action`` or a list of actions (``Fallback(x)``), or None.
    ``rate`` (Hz) bounds the attempts: ``1/rate`` s pass between the end of one and the start of
    the next.
    """

    def __init__(self, on_any_fail: Any = None, on_component_fail: Any = None, on_algorithm_fail: Any = None,
                 on_system_fail: Any = None, on_giveup: Any = None, *, rate: float = 1.0) -> None:
        self.on_any_fail = on_any_fail
        self.on_component_fail = on_component_fail
        self.on_algorithm_fail = on_algorithm_fail
        self.on_system_fail = on_system_fail
        self.on_giveup = on_giveup
        self.rate = rate

    def __setattr__(self, name: str, value: Any) -> None:
        """Slots (and ``rate``) are checked on every assignment, as in the constructor."""
        if name in SLOTS:
            value = _fallback(value, name)
        elif name == "rate":
            if not is_positive_finite(value):
                raise ValueError(f"ComponentFallbacks: rate must be a positive number of Hz, not {value!r}")
            value = float(value)
        super().__setattr__(name, value)

    def slot_for(self, code: int) -> str | None:
        """The slot that handles failure ``code`` (a ``ComponentStatus`` status), or None."""
        slot = _LEVEL_SLOTS.get(code)
        if slot is not None and getattr(self, slot) is not None:
            return slot
        if code != ComponentStatus.STATUS_HEALTHY and self.on_any_fail is not None:
            return "on_any_fail"
        return None

    def __repr__(self) -> str:
        slots = ", ".join(f"{name}={value!r}" for name, value in vars(self).items() if value is not None)
        return f"ComponentFallbacks({slots})"


def _fallback(value: Any, slot: str) -> Fallback | None:
    if value is None or isinstance(value, Fallback):
        return value
    if isinstance(value, Action | list | tuple):
        return Fallback(value)
    raise TypeError(f"ComponentFallbacks: {slot} takes a Fallback, an Action or a list of actions, "
                    f"not {value!r}")


@dataclass(frozen=True, slots=True)
class FallbackAttempt:
    """One attempt: the slot and action, its number (1-based) for that action since the last
    recovery, whether it recovered the component, and the error it raised (repr) if any."""

    slot: str
    action: str
    number: int
    recovered: bool
    error: str | None = None


@dataclass(frozen=True, slots=True)
class FallbacksState:
    """What ``component.fallbacks_state`` shows."""

    #: the matching fallback is exhausted; cleared on recovery
    gave_up: bool
    #: an attempt is running or the next one is due (the component still fails)
    running: bool
    #: the most recent attempts, oldest first (up to ``HISTORY``)
    attempts: tuple[FallbackAttempt, ...]


class FallbackRunner:
    """Runs a component's fallbacks on the loop while it is attached (``BaseComponent`` owns one).

    Health changes may be reported from any thread (a sync action in a worker thread); they are
    handled on the loop. ``alive()`` says whether the component may run fallbacks now.
    """

    def __init__(self, fallbacks: ComponentFallbacks, status: Status, node: Any, owner: str,
                 alive: Callable[[], bool]) -> None:
        self._fallbacks = fallbacks
        self._status = status
        self._owner = owner
        self._alive = alive
        self._loop = asyncio.get_running_loop()
        self._limiter = anyio.CapacityLimiter(1)
        #: binds the fallbacks' actions to the component's node; every one is bound now, so the
        #: ROS entities of its system actions exist before the first attempt
        self._bind = ActionBinder(node)
        for action in _actions(fallbacks):
            self._bind(action)
        #: slot → (index of the action due, attempts it already had)
        self._budgets: dict[str, tuple[int, int]] = {}
        self._gave_up = False
        self._attempting = False
        self._task: asyncio.Task[None] | None = None
        self._closed = False
        self._history: deque[FallbackAttempt] = deque(maxlen=HISTORY)
        status.add_listener(self._on_change)
        if not status.is_healthy:
            self._ensure_running()

    @property
    def state(self) -> FallbacksState:
        running = self._task is not None and not self._task.done()
        return FallbacksState(self._gave_up, running, tuple(self._history))

    async def aclose(self) -> None:
        """Stop: no further attempts; one in progress is cancelled (a sync one's thread is abandoned)."""
        self._closed = True
        self._status.remove_listener(self._on_change)
        task, self._task = self._task, None
        if task is not None and task is not asyncio.current_task():
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task

    def _on_change(self, msg: ComponentStatus) -> None:
        try:
            on_loop = asyncio.get_running_loop() is self._loop
        except RuntimeError:
            on_loop = False
        if on_loop:
            self._on_health(msg.status)
        else:
            with contextlib.suppress(RuntimeError):  # the loop is closed: nothing runs any more
                self._loop.call_soon_threadsafe(self._on_health, msg.status)

    def _on_health(self, code: int) -> None:
        if self._closed:
            return
        if code != ComponentStatus.STATUS_HEALTHY:
            self._ensure_running()
        elif not self._attempting:  # during an attempt, its end decides
            self._recover()

    def _ensure_running(self) -> None:
        if self._task is None or self._task.done():
            self._task = self._loop.create_task(self._drive(), name=f"aiosugar-fallbacks-{self._owner}")

    def _recover(self) -> None:
        if self._budgets or self._gave_up:
            log.info("%s: healthy again: fallback budgets reset%s", self._owner,
                     ", giveup cleared" if self._gave_up else "")
        self._budgets.clear()
        self._gave_up = False

    async def _drive(self) -> None:
        period = 1.0 / self._fallbacks.rate
        while self._alive() and (step := self._next()) is not None:
            slot, action, number = step
            self._attempting = True
            try:
                outcome = await run_action(self._bind(action), {}, self._limiter, self._owner)
            finally:
                self._attempting = False
            recovered = outcome.ok and bool(outcome.result)
            error = None if outcome.error is None else repr(outcome.error)
            self._history.append(FallbackAttempt(slot, action.name, number, recovered, error))
            if recovered:
                log.info("%s: fallback %s '%s' (attempt %d) recovered the component", self._owner, slot,
                         action.name, number)
                self._status.set_healthy()
            elif slot == GIVEUP and outcome.ok:  # it reports the giveup: done, whatever it returned
                log.info("%s: fallback %s '%s' (attempt %d) ran", self._owner, slot, action.name, number)
            elif not self._status.is_healthy:
                log.warning("%s: fallback %s '%s' (attempt %d) failed: %s", self._owner, slot, action.name,
                            number, error or f"returned {outcome.result!r}")
            if self._status.is_healthy:
                self._recover()
                return
            await asyncio.sleep(period)

    def _next(self) -> tuple[str, Action, int] | None:
        """The next attempt for the failure reported now, giving up when its fallback is exhausted."""
        code = self._status.code
        if code == ComponentStatus.STATUS_HEALTHY:
            return None
        if not self._gave_up:
            slot = self._fallbacks.slot_for(code)
            if slot is None:
                return None
            step = self._take(slot)
            if step is not None:
                return step
            self._gave_up = True
            log.warning("%s: fallback %s exhausted: giving up until the component is healthy again%s",
                        self._owner, slot, "" if self._fallbacks.on_giveup else " (no on_giveup)")
        return self._take(GIVEUP)

    def _take(self, slot: str) -> tuple[str, Action, int] | None:
        fallback: Fallback | None = getattr(self._fallbacks, slot)
        if fallback is None:
            return None
        index, used = self._budgets.get(slot, (0, 0))
        if index >= len(fallback.actions):
            return None
        used += 1
        self._budgets[slot] = (index + 1, 0) if used >= fallback.attempts_per_action else (index, used)
        return slot, fallback.actions[index], used


def _actions(fallbacks: ComponentFallbacks) -> list[Action]:
    declared = [getattr(fallbacks, slot) for slot in SLOTS]
    return [action for fallback in declared if fallback is not None for action in fallback.actions]
