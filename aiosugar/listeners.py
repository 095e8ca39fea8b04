"""Fan-out of completed runs to ``engine.runs()`` iterators, bounded and collectable."""

from __future__ import annotations

import asyncio
import logging
import weakref
from collections import deque
from collections.abc import AsyncIterator

from .outcomes import EventRun

log = logging.getLogger("aiosugar.engine")

#: runs kept for an iterator that does not keep up; older ones are dropped (and logged)
BUFFER = 10_000


class _Listener:
    def __init__(self) -> None:
        self.runs: deque[EventRun] = deque()
        self.dropped = 0
        self.closed = False
        self.wakeup: asyncio.Future[None] | None = None

    def push(self, run: EventRun) -> None:
        if len(self.runs) >= BUFFER:
            self.runs.popleft()
            self.dropped += 1
            if self.dropped == 1 or self.dropped % BUFFER == 0:
                log.warning("a runs() iterator is %d runs behind: %d oldest dropped", BUFFER, self.dropped)
        self.runs.append(run)
        self._wake()

    def close(self) -> None:
        self.closed = True
        self._wake()

    def _wake(self) -> None:
        if self.wakeup is not None and not self.wakeup.done():
            self.wakeup.set_result(None)


class RunListeners:
    """The iterators of one engine. They are held weakly: an iterator the caller dropped (even one
    never started) is garbage-collected instead of buffering runs forever."""

    def __init__(self) -> None:
        self._listeners: weakref.WeakSet[_Listener] = weakref.WeakSet()

    def listen(self) -> AsyncIterator[EventRun]:
        listener = _Listener()
        self._listeners.add(listener)
        return _iterate(listener)

    def publish(self, run: EventRun) -> None:
        if not len(self._listeners):  # the hot path: nobody iterates
            return
        for listener in list(self._listeners):
            listener.push(run)

    def close(self) -> None:
        for listener in list(self._listeners):
            listener.close()
        self._listeners = weakref.WeakSet()


async def _iterate(listener: _Listener) -> AsyncIterator[EventRun]:
    while True:
        while listener.runs:
            yield listener.runs.popleft()
        if listener.closed:
            return
        listener.wakeup = asyncio.get_running_loop().create_future()
        await listener.wakeup
