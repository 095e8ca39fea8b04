"""A fixed tick grid of loop time that skips missed ticks, and the two ways to run on it.

``TickGrid`` is the arithmetic: tick ``k`` is due at ``origin + k * period`` of monotonic loop
time (``k`` = 1, 2, ...). The due times come from the tick number, never from the previous wake-up,
so the grid does not drift. When a tick is handled late (the consumer overran, or the loop was
held up), the next tick is the first one not passed yet: the missed ticks are skipped and logged
at debug, never delivered as a burst.

Two drivers: ``ticks()``, an async iterator for a task that awaits each tick, and ``Ticker``, a
``loop.call_at`` chain that calls a function on each tick with no task at all (one loop timer
per tick, armed from the callback that just ran).
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator, Callable

_log = logging.getLogger("aiosugar")


class TickGrid:
    """The ticks ``origin + k * period`` (``k`` >= 1) of loop time.

    ``origin`` None: the grid starts at the first ``start(now)``; a number (0.0 for multiples
    of the period): grids of the same period and origin tick together, across owners.
    ``log`` receives the debug record of skipped ticks, prefixed with ``name``.
    """

    __slots__ = ("_log", "name", "origin", "period", "tick")

    def __init__(self, period: float, name: str, log: logging.Logger = _log,
                 origin: float | None = None) -> None:
        self.period = period
        self.name = name
        self.origin = origin
        self._log = log
        #: the number of the next tick
        self.tick = 0

    @property
    def due(self) -> float:
        """Loop time of the next tick."""
        return (self.origin or 0.0) + self.tick * self.period

    def start(self, now: float) -> float:
        """Aim at the first tick after ``now`` (the grid starts at ``now`` if it has no origin);
        returns its due time."""
        if self.origin is None:
            self.origin = now
        self.tick = int((now - self.origin) / self.period) + 1
        return self.due

    def advance(self, now: float) -> float:
        """The tick in hand was handled, up to ``now``: aim at the next tick not passed yet (the
        passed ones are skipped, logged at debug); returns its due time."""
        behind = int((now - (self.origin or 0.0)) / self.period)
        if behind > self.tick:
            self._log.debug("%s overran: %d tick(s) skipped", self.name, behind - self.tick)
        self.tick = max(self.tick, behind) + 1
        return self.due


async def ticks(period: float, name: str = "timer", log: logging.Logger = _log) -> AsyncIterator[int]:
    """Yield the tick number every ``period`` seconds of monotonic loop time, on a grid that
    starts now (the first tick is ``period`` from now). Missed ticks are skipped (logged at
    debug on ``log``). Works under any asyncio-based loop (anyio included)."""
    loop = asyncio.get_running_loop()
    grid = TickGrid(period, name, log)
    grid.start(loop.time())
    while True:
        await asyncio.sleep(max(0.0, grid.due - loop.time()))
        yield grid.tick
        grid.advance(loop.time())


class Ticker:
    """Calls ``callback()`` on the loop at each tick of a grid aligned on the multiples of
    ``period`` in loop time, from ``start()`` to ``stop()``.

    The callback runs inline in a loop timer: it must not block. An exception from it goes to
    the loop's exception handler and the ticker keeps ticking. The callback may call ``stop()``
    (no tick after it) and ``start()``. Not thread-safe: every call comes from the loop.
    """

    __slots__ = ("_callback", "_grid", "_handle")

    def __init__(self, period: float, callback: Callable[[], None], name: str,
                 log: logging.Logger = _log) -> None:
        self._grid = TickGrid(period, name, log, origin=0.0)
        self._callback = callback
        self._handle: asyncio.TimerHandle | None = None

    @property
    def period(self) -> float:
        return self._grid.period

    @property
    def running(self) -> bool:
        return self._handle is not None

    def start(self) -> None:
        """Tick from the next grid tick on (nothing changes if it is running)."""
        if self._handle is None:
            loop = asyncio.get_running_loop()
            self._handle = loop.call_at(self._grid.start(loop.time()), self._fire)

    def stop(self) -> None:
        """No further ticks (a callback in progress finishes)."""
        if self._handle is not None:
            self._handle.cancel()
            self._handle = None

    def _fire(self) -> None:
        fired = self._handle
        try:
            self._callback()
        finally:  # re-armed even when the callback raised; not when it stopped (or restarted) us
            if self._handle is fired and fired is not None:
                loop = asyncio.get_running_loop()
                self._handle = loop.call_at(self._grid.advance(loop.time()), self._fire)
