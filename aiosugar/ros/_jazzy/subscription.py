"""Loop-side delivery of one topic's messages."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from typing import Any

from ..._core.callables import handler_runs_inline
from ..._core.mailbox import Mailbox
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
        self.topic = topic
        self._handler = handler
        self._on_close = on_close
        self._mailbox: Mailbox[Any] = Mailbox(
            buffer, log, f"topic '{topic}': loop-side buffer full (%d), %d oldest message(s) dropped")
        self._consumer: asyncio.Task[None] | None = None
        if handler is not None and not handler_runs_inline(handler):
            self._consumer = asyncio.get_running_loop().create_task(
                self._consume(handler), name=f"aiosugar-sub:{topic}")

    @property
    def dropped(self) -> int:  # type: ignore[override]
        return self._mailbox.dropped

    def deliver(self, msg: Any) -> None:
        """Called on the loop by the Inbox for every message taken from ROS."""
        if self._mailbox.closed:
            return
        if self._handler is not None and self._consumer is None:
            try:
                self._handler(msg)
            except Exception:
                self._handler_failed()
            return
        self._mailbox.push(msg)

    def __aiter__(self) -> Subscription:
        if self._handler is not None:
            raise TypeError(f"subscription to '{self.topic}' delivers to its handler; it is not iterable")
        return self

    async def __anext__(self) -> Any:
        return await self._mailbox.__anext__()

    async def _consume(self, handler: MessageHandler) -> None:
        async for msg in self._mailbox:
            try:
                await handler(msg)  # type: ignore[misc]
            except Exception:
                self._handler_failed()

    def _handler_failed(self) -> None:
        log.exception("handler of topic '%s' raised; the subscription keeps running", self.topic)

    def close_unsubscribed(self) -> None:
        """End delivery of a subscription whose ROS subscription could not be made."""
        self._mailbox.close()
        if self._consumer is not None:
            self._consumer.cancel()

    def close(self) -> None:
        if self._mailbox.closed:
            return
        self._mailbox.close()
        if self._consumer is not None:
            self._consumer.cancel()
        self._on_close()
