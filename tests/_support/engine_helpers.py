"""Shared pieces of the engine tests: a settable clock, a recording action, run collection."""

import asyncio
from typing import Any

from aiosugar import Action, EventRun


class Clock:
    """A monotonic clock the test moves by hand (TTLs without sleeping)."""

    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


class Recorder:
    """An ``async def`` action that records its argument."""

    def __init__(self) -> None:
        self.calls: list[Any] = []

    async def __call__(self, value: Any = None) -> Any:
        self.calls.append(value)
        return value

    def action(self, *args: Any) -> Action:
        return Action(self, args=args)


async def take_runs(runs, count: int, timeout: float = 10.0) -> list[EventRun]:
    """The next ``count`` runs from an ``engine.runs()`` iterator, with a deadline."""
    async with asyncio.timeout(timeout):
        return [await anext(runs) for _ in range(count)]
