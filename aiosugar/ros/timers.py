"""Periodic callbacks as loop tasks (no ROS timer, no executor thread involved), on the tick grid
of ``aiosugar._core.ticks``."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator, Awaitable, Callable

from .._core import ticks as _grid
from .._core.callables import call_hook
from .._core.checks import is_positive_finite
from .abc import Timer

log = logging.getLogger("aiosugar.ros")


def ticks(period: float, name: str = "timer") -> AsyncIterator[int]:
    """Yield the tick number every ``period`` seconds of monotonic loop time, on a fixed grid
    from now (``aiosugar._core.ticks.ticks``; skipped ticks logged at debug on ``aiosugar.ros``)."""
    return _grid.ticks(period, name, log)


class LoopTimer(Timer):
    """Calls ``callback`` every ``period`` seconds of loop (monotonic) time.

    Ticks are on a fixed grid from the start, so they do not drift; a callback that overruns makes
    the timer skip the missed ticks (logged at debug) rather than fire a burst. ``async def``
    callbacks are awaited, so ticks of one timer never overlap. An exception is logged and the
    timer keeps ticking. ``retime(period)`` takes effect at once: the grid starts again from then.
    """

    def __init__(self, period: float, callback: Callable[[], Awaitable[None] | None],
                 name: str = "timer") -> None:
        if not is_positive_finite(period):
            raise ValueError(f"timer period must be a positive number of seconds, not {period!r}")
        self.period = period
        self._callback = callback
        self._name = name
        self._in_callback = False
        self._stopping = False
        self._regrid = False
        self._task = asyncio.get_running_loop().create_task(self._run(), name=f"aiosugar-{name}")

    async def _run(self) -> None:
        while True:
            self._regrid = False
            async for _ in ticks(self.period, self._name):
                self._in_callback = True
                try:
                    await call_hook(self._callback)
                except Exception:
                    log.exception("%s callback raised; the timer keeps running", self._name)
                finally:
                    self._in_callback = False
                if self._stopping:
                    return
                if self._regrid:
                    break

    def retime(self, period: float) -> None:
        """Tick every ``period`` seconds from now on: the next tick is ``period`` s from now (or
        from the end of a callback in progress, which finishes first). ``ValueError`` for a
        period that is not a positive number of seconds."""
        if not is_positive_finite(period):
            raise ValueError(f"timer period must be a positive number of seconds, not {period!r}")
        self.period = period
        if self._task.done():
            return
        if self._in_callback:
            self._regrid = True  # the loop starts a new grid once the callback returns
            return
        self._task.cancel()
        self._task = asyncio.get_running_loop().create_task(self._run(), name=f"aiosugar-{self._name}")

    @property
    def active(self) -> bool:
        return not self._task.done()

    def cancel(self) -> None:
        """Stop now, cancelling a callback in progress."""
        self._task.cancel()

    def stop(self) -> None:
        """No further ticks; a callback in progress finishes first (it may be the one stopping us)."""
        self._stopping = True
        if not self._in_callback:
            self._task.cancel()
