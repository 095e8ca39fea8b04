"""Loop timers: fixed-rate ticks, async callbacks, exceptions survived, bad periods refused."""

import asyncio
import itertools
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


async def test_retime_takes_effect_at_once_from_outside_and_from_its_own_callback(ros: Bridge) -> None:
    node = ros.create_node("timers")
    loop = asyncio.get_running_loop()
    ticks: list[float] = []
    fast = asyncio.Event()

    def tick() -> None:
        ticks.append(loop.time())
        if len(ticks) == 3:
            timer.retime(0.01)  # from its own callback: a new grid once it returns
        if len(ticks) == 8:
            fast.set()

    timer = node.timer(3600.0, tick)
    retimed = loop.time()
    timer.retime(0.02)  # from outside, while it waits an hour for its first tick
    await asyncio.wait_for(fast.wait(), 10)
    assert ticks[0] - retimed < 0.5 and timer.period == 0.01
    assert all(b - a < 0.5 for a, b in itertools.pairwise(ticks))
    with pytest.raises(ValueError, match="positive number of seconds"):
        timer.retime(0.0)
    timer.cancel()
