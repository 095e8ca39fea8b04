"""Deadline-bounded waits the tests share (graph matches have no event in Jazzy's rclpy)."""

import asyncio
from typing import Any


async def matched(pub: Any, count: int = 1, timeout: float = 10.0) -> None:
    """Until ``pub`` sees ``count`` subscriptions."""
    async with asyncio.timeout(timeout):
        while pub.get_subscription_count() < count:
            await asyncio.sleep(0.005)
