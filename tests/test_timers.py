"""Loop timers: fixed-rate ticks, async callbacks, exceptions survived, bad periods refused."""

import asyncio
import logging

import pytest

from aiosugar.ros import Bridge


async def test_sync_and_async_timers_tick(ros: Bridge) -> None:
    node = ros.create_node("timers")
    ticks: list[str] = []
    done = asyncio.Event()

    async def slow_tick() -> None:
        await asyncio.sleep(0.001)
        ticks.append("async")
        if ticks.count("async") == 3:
            done.set()

    node.timer(0.01, lambda: ticks.append("sync"))
    node.timer(0.02, slow_tick)
    await asyncio.wait_for(done.wait(), 10)
    assert ticks.count("sync") >= 3


async def test_raising_callback_keeps_the_timer_running(ros: Bridge, caplog) -> None:
    node = ros.create_node("timers")
    count = 0
    done = asyncio.Event()

    def tick() -> None:
        nonlocal count
        count += 1
        if count == 3:
            done.set()
        raise ValueError("tick failed")

    with caplog.at_level(logging.ERROR, logger="aiosugar.ros"):
        timer = node.timer(0.01, tick)
        await asyncio.wait_for(done.wait(), 10)
        timer.cancel()
    assert caplog.text.count("tick failed") >= 3


@pytest.mark.parametrize("period", [0, -1.0, float("inf"), float("nan")])
async def test_bad_period_is_refused(ros: Bridge, period: float) -> None:
    with pytest.raises(ValueError, match="positive number of seconds"):
        ros.create_node("timers").timer(period, lambda: None)
