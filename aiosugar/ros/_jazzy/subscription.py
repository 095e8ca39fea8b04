"""Loop-side delivery of one topic's messages."""

from __future__ import annotations

import asyncio
import inspect
import logging
from collections import deque
from collections.abc import Callable
from typing import Any

from ..abc import MessageHandler
from ..abc import Subscription as SubscriptionABC

log = logging.getLogger("aiosugar.ros")


class Subscription(SubscriptionABC):
    """Delivers messages to a handler, or buffers them for ``async for``.

    A ``def`` handler is called inline in the loop's hand-off (the fast path the event engine
    uses); an ``async def`` handler is awaited message by message in one task, so messages keep
    their order and a slow handler applies backpressure to this topic only. Without a handler the
    subscription is an async iterator with a bounded buffer: when it overflows the oldest message
    is dropped, counted in ``dropped`` and logged.
    """

    def __init__(self, topic: str, handler: MessageHandler | None, buffer: int,
                 on_close: Callable[[], None]) -> None:
        if buffer < 1:
            raise ValueError(f"buffer must be >= 1, not {buffer}")
        self.topic = topic
        self.dropped = 0
        self._handler = handler
        self._on_close = on_close
        self._closed = False
        self._buffer: deque[Any] = deque()
        self._maxlen = buffer
        self._wakeup: asyncio.Future[None] | None = None
        self._consumer: asyncio.Task[None] | None = None
        if handler is not None and inspect.iscoroutinefunction(handler):
            self._consumer = asyncio.get_running_loop().create_task(
                self._consume(handler), name=f"aiosugar-sub:{topic}")

    def deliver(self, msg: Any) -> None:
        """Called on the loop by the Inbox for every message taken from ROS."""
        if self._closed:
            return
        if self._handler is not None and self._consumer is None:
            try:
                self._handler(msg)
            except Exception:
                self._handler_failed()
            return
        if len(self._buffer) >= self._maxlen:
            self._buffer.popleft()
            self.dropped += 1
            if self.dropped == 1 or self.dropped % 1000 == 0:
                log.warning("topic '%s': loop-side buffer full (%d), %d oldest message(s) dropped",
                            self.topic, self._maxlen, self.dropped)
        self._buffer.append(msg)
        if self._wakeup is not None and not self._wakeup.done():
            self._wakeup.set_result(None)

    def __aiter__(self) -> Subscription:
        if self._handler is not None:
            raise TypeError(f"subscription to '{self.topic}' delivers to its handler; it is not iterable")
        return self

    async def __anext__(self) -> Any:
        while not self._buffer:
            if self._closed:
                raise StopAsyncIteration
            self._wakeup = asyncio.get_running_loop().create_future()
            await self._wakeup
        return self._buffer.popleft()

    async def _consume(self, handler: MessageHandler) -> None:
        async for msg in self._iterate():
            try:
                await handler(msg)  # type: ignore[misc]
            except Exception:
                self._handler_failed()

    def _handler_failed(self) -> None:
        log.exception("handler of topic '%s' raised; the subscription keeps running", self.topic)

    async def _iterate(self) -> Any:
        while True:
            try:
                yield await self.__anext__()
            except StopAsyncIteration:
                return

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._wakeup is not None and not self._wakeup.done():
            self._wakeup.set_result(None)
        if self._consumer is not None:
            self._consumer.cancel()
        self._on_close()
