"""Deadline-bounded waits the tests share (graph matches have no event in Jazzy's rclpy)."""

import asyncio
import time
from collections.abc import Callable
from typing import Any


async def matched(pub: Any, count: int = 1, timeout: float = 10.0) -> None:
    """Until ``pub`` sees ``count`` subscriptions."""
    async with asyncio.timeout(timeout):
        while pub.get_subscription_count() < count:
            await asyncio.sleep(0.005)


async def until(check: Callable[[], bool], timeout: float = 10.0, what: str = "the condition") -> float:
    """Seconds until ``check()`` holds; ``TimeoutError`` naming ``what`` after ``timeout``."""
    start = time.monotonic()
    try:
        async with asyncio.timeout(timeout):
            while not check():
                await asyncio.sleep(0.005)
    except TimeoutError:
        raise TimeoutError(f"{what} not within {timeout} s") from None
    return time.monotonic() - start
