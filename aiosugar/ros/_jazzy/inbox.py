"""The thread-to-loop hand-off: one loop wake-up per batch of work, never one per message."""

from __future__ import annotations

import asyncio
import logging
import weakref
from collections import deque
from collections.abc import Callable
from typing import Any

log = logging.getLogger("aiosugar.ros")


class Inbox:
    """Work posted by the executor thread, run in order on the loop.

    ``post`` appends to a deque (thread-safe) and schedules a drain only when none is pending, so a
    burst that arrives while the loop is busy costs a single ``call_soon_threadsafe``. A drain runs
    only the items present when it starts, so a flood cannot starve other loop tasks.
    """

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop
        self._items: deque[tuple[Callable[..., Any], tuple[Any, ...]]] = deque()
        self._scheduled = False
        self._waiting: weakref.WeakSet[asyncio.Future[Any]] = weakref.WeakSet()

    def post(self, fn: Callable[..., Any], *args: Any) -> None:
        """Run ``fn(*args)`` on the loop (callable from any thread)."""
        self._items.append((fn, args))
        if not self._scheduled:
            self._scheduled = True
            try:
                self._loop.call_soon_threadsafe(self._drain)
            except RuntimeError:  # the loop is closed: nothing will ever run these
                log.warning("event loop closed: %d pending ROS callbacks dropped", len(self._items))
                self._items.clear()
                self._scheduled = False

    def track(self, future: asyncio.Future[Any]) -> None:
        """A loop future that only ROS can complete: failed by ``close`` if still pending then."""
        self._waiting.add(future)

    def close(self, error: BaseException) -> None:
        """Fail every tracked future still pending (the bridge is closing: no answer will come).
        A task awaiting one gets ``error``; one nobody awaits (a goal's result its caller never
        asked for) is marked retrieved, so closing does not log it as lost."""
        for future in list(self._waiting):
            if not future.done():
                future.set_exception(error)
                future.exception()

    def _drain(self) -> None:
        self._scheduled = False
        items = self._items
        for _ in range(len(items)):
            fn, args = items.popleft()
            try:
                fn(*args)
            except Exception:
                log.exception("bridge hand-off %r failed", fn)
