"""Waiters for the next run of an event: what every owner's ``wait_for`` is built on."""

from __future__ import annotations

import asyncio
from collections.abc import Callable

import anyio

from aiosugar._engine.outcomes import EventRun


class RunWaiters:
    """Futures waiting for the next completed run of an event, keyed by event id."""

    def __init__(self) -> None:
        self._waiting: dict[str, list[asyncio.Future[EventRun]]] = {}

    async def wait(self, event_id: str, timeout: float | None, describe: Callable[[], str]) -> EventRun:
        """The next run given to ``resolve`` for ``event_id``; ``TimeoutError`` with ``describe()``."""
        future: asyncio.Future[EventRun] = asyncio.get_running_loop().create_future()
        waiters = self._waiting.setdefault(event_id, [])
        waiters.append(future)
        try:
            with anyio.fail_after(timeout):
                return await future
        except TimeoutError:
            raise TimeoutError(describe()) from None
        finally:
            if future in waiters:
                waiters.remove(future)

    def resolve(self, run: EventRun) -> None:
        for future in self._waiting.pop(run.event.id, ()):
            if not future.done():
                future.set_result(run)

    def fail_all(self, error: BaseException) -> None:
        for waiters in self._waiting.values():
            for future in waiters:
                if not future.done():
                    future.set_exception(error)
