"""A forward-only deadline: due ``seconds`` after the last arrival, fires once when it passes.

One loop timer per deadline, moved forward lazily. ``push()`` (an arrival) only records the new
due time: no timer is cancelled or created per arrival, so a source that keeps arriving costs at
most one wake-up per ``seconds``. When the timer expires it compares the clock with ``due``:
still ahead (arrivals came meanwhile) → it sleeps again until then; reached → ``on_expiry()``
runs and the deadline stays disarmed until the next ``push()``. ``due`` never moves back: each
arrival sets it to its own time plus ``seconds``, and the clock is monotonic.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable


def _always() -> bool:
    return True


def _loop_time() -> float:
    return asyncio.get_running_loop().time()


class Deadline:
    """Fires ``on_expiry()`` once ``seconds`` pass with no ``push()``; re-armed by the next push.

    ``clock`` (monotonic seconds; the loop's ``time`` by default) stamps arrivals and ``due``;
    the timer sleeps the difference in loop time, so a replaced clock must advance like the
    loop's. ``active()`` is asked before arming and at each expiry: while it is False no timer is
    armed and an expiry does nothing (the deadline is disarmed). ``on_check()``, when given, runs
    at each expiry while active, before ``due`` is compared (an owner counts its evaluations).

    ``late``: when the timer runs more than ``late`` seconds after it was due, this loop was held
    up itself, and arrivals handed to it meanwhile are not read yet: it looks again ``late``
    seconds later before it fires. Without ``late`` (None) a late timer fires at once.

    Guaranteed: ``on_expiry`` runs at most once per silence, never while ``due`` is ahead, and
    never after ``cancel()`` until the next ``push()``. Not guaranteed: how soon after ``due``
    it runs (loop latency). It may be made outside a loop; ``push`` and ``cancel`` run on the
    loop that runs its timer (none of it is thread-safe).
    """

    __slots__ = ("_active", "_clock", "_late", "_on_check", "_on_expiry", "_when", "due",
                 "handle", "seconds")

    def __init__(self, seconds: float, on_expiry: Callable[[], None], *,
                 clock: Callable[[], float] | None = None, active: Callable[[], bool] = _always,
                 on_check: Callable[[], None] | None = None, late: float | None = None) -> None:
        self.seconds = seconds
        self._on_expiry = on_expiry
        self._clock = clock or _loop_time
        self._active = active
        self._on_check = on_check
        self._late = late
        #: the clock time the deadline passes (meaningful once pushed)
        self.due = 0.0
        #: the pending loop timer; None while disarmed (before the first push, after firing,
        #: after ``cancel``, or while not active)
        self.handle: asyncio.TimerHandle | None = None
        #: the clock time the pending timer is due
        self._when = 0.0

    @property
    def armed(self) -> bool:
        return self.handle is not None

    def push(self, now: float | None = None) -> None:
        """An arrival (at ``now`` on the clock, read if not given): the deadline is ``seconds``
        after it; arms the timer if it is not armed."""
        self.due = (self._clock() if now is None else now) + self.seconds
        if self.handle is None:
            self._arm(self.seconds)

    def cancel(self) -> None:
        """Disarm: nothing fires until the next ``push``."""
        if self.handle is not None:
            self.handle.cancel()
            self.handle = None

    def _arm(self, delay: float) -> None:
        if self._active():
            self._when = self._clock() + delay
            self.handle = asyncio.get_running_loop().call_later(delay, self._expired)

    def _expired(self) -> None:
        self.handle = None
        if not self._active():
            return
        if self._on_check is not None:
            self._on_check()
        now = self._clock()
        if now < self.due:  # arrivals came meanwhile: sleep until the deadline they set
            self._arm(self.due - now)
            return
        if self._late is not None and now - self._when > self._late:
            self._arm(self._late)  # this loop was held up: read what arrived meanwhile first
            return
        self._on_expiry()
