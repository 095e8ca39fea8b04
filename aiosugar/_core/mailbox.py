"""A bounded loop-side buffer read with ``async for``: what subscriptions, goal feedback and
``engine.runs()`` share. Full, it drops the oldest item, counts it and logs (rate-limited)."""

from __future__ import annotations

import asyncio
import logging
from collections import deque
from typing import Generic, TypeVar

T = TypeVar("T")


class Mailbox(Generic[T]):
    """Items pushed on the loop, read in order by one consumer; ``close`` ends the iteration once
    the buffer is drained. ``overflow`` (with ``%d`` for the capacity and the count) is logged on
    the first drop and every ``capacity`` drops after."""

    def __init__(self, capacity: int, logger: logging.Logger, overflow: str) -> None:
        if capacity < 1:
            raise ValueError(f"buffer must be >= 1, not {capacity}")
        self.capacity = capacity
        self.dropped = 0
        self.closed = False
        self._items: deque[T] = deque()
        self._wakeup: asyncio.Future[None] | None = None
        self._logger = logger
        self._overflow = overflow

    def push(self, item: T) -> None:
        if len(self._items) >= self.capacity:
            self._items.popleft()
            self.dropped += 1
            if self.dropped == 1 or self.dropped % self.capacity == 0:
                self._logger.warning(self._overflow, self.capacity, self.dropped)
        self._items.append(item)
        self._wake()

    def close(self) -> None:
        self.closed = True
        self._wake()

    def _wake(self) -> None:
        if self._wakeup is not None and not self._wakeup.done():
            self._wakeup.set_result(None)

    def __aiter__(self) -> Mailbox[T]:
        return self

    async def __anext__(self) -> T:
        while not self._items:
            if self.closed:
                raise StopAsyncIteration
            self._wakeup = asyncio.get_running_loop().create_future()
            await self._wakeup
        return self._items.popleft()
