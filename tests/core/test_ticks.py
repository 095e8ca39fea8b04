"""The fixed tick grid (``aiosugar._core.ticks``): due times from the tick number (no drift),
missed ticks skipped and logged, not burst; the ``ticks()`` iterator and the ``Ticker`` chain."""

from __future__ import annotations

import asyncio
import logging
import math
import time

import pytest

from aiosugar._core.ticks import Ticker, TickGrid, ticks


def test_grid_from_its_first_start_and_aligned_grids() -> None:
    grid = TickGrid(0.5, "g")
    assert grid.start(10.2) == pytest.approx(10.7) and grid.tick == 1
    assert grid.advance(10.71) == pytest.approx(11.2) and grid.tick == 2  # on time: the next one
    aligned = TickGrid(0.5, "a", origin=0.0)
    assert aligned.start(10.2) == pytest.approx(10.5) and aligned.tick == 21
    assert aligned.start(10.5) == pytest.approx(11.0)  # a tick due now is not "after now"


def test_missed_ticks_are_skipped_and_logged(caplog: pytest.LogCaptureFixture) -> None:
    log = logging.getLogger("aiosugar.test-grid")
    grid = TickGrid(1.0, "slow consumer", log, origin=0.0)
    grid.start(0.0)
    with caplog.at_level(logging.DEBUG, logger="aiosugar.test-grid"):
        assert grid.advance(3.5) == 4.0  # ticks 2 and 3 passed while tick 1 was handled
    assert grid.tick == 4 and "slow consumer overran: 2 tick(s) skipped" in caplog.text
    caplog.clear()
    with caplog.at_level(logging.DEBUG, logger="aiosugar.test-grid"):
        assert grid.advance(4.2) == 5.0
    assert caplog.text == ""


def test_due_times_do_not_drift() -> None:
    grid = TickGrid(0.1, "g")
    grid.start(0.0)
    for _ in range(999):
        grid.advance(grid.due + 0.05)  # each tick handled half a period late
    assert grid.tick == 1000 and grid.due == pytest.approx(100.0)


async def test_ticks_skip_a_consumer_overrun(caplog: pytest.LogCaptureFixture) -> None:
    loop = asyncio.get_running_loop()
    numbers: list[int] = []
    start = loop.time()
    with caplog.at_level(logging.DEBUG, logger="aiosugar.test-ticks"):
        async for number in ticks(0.02, "consumer", logging.getLogger("aiosugar.test-ticks")):
            numbers.append(number)
            if number == 2:
                time.sleep(0.07)  # overruns three ticks
            if len(numbers) == 4:
                break
    assert numbers[:2] == [1, 2] and numbers[2] >= 5 and numbers[3] == numbers[2] + 1
    assert loop.time() - start >= numbers[3] * 0.02 - 0.005  # on the grid: never early
    assert "consumer overran" in caplog.text


async def test_ticker_ticks_on_the_aligned_grid_until_stopped() -> None:
    loop = asyncio.get_running_loop()
    at: list[float] = []
    done = asyncio.Event()

    def tick() -> None:
        at.append(loop.time())
        if len(at) == 5:
            done.set()

    ticker = Ticker(0.01, tick, "t")
    assert not ticker.running and ticker.period == 0.01
    ticker.start()
    ticker.start()  # running: no second chain
    await asyncio.wait_for(done.wait(), 5)
    ticker.stop()
    assert not ticker.running
    count = len(at)
    await asyncio.sleep(0.05)
    assert len(at) == count == 5
    assert len({math.floor(t / 0.01 + 1e-6) for t in at}) == 5  # one call per slot of the grid


async def test_ticker_survives_a_raising_callback_and_may_stop_itself() -> None:
    calls = 0
    stopped = asyncio.Event()
    handler_saw: list[object] = []
    loop = asyncio.get_running_loop()
    loop.set_exception_handler(lambda _loop, context: handler_saw.append(context.get("exception")))

    def tick() -> None:
        nonlocal calls
        calls += 1
        if calls == 1:
            raise RuntimeError("first tick fails")
        if calls == 3:
            ticker.stop()
            loop.call_soon(stopped.set)

    ticker = Ticker(0.01, tick, "t")
    try:
        ticker.start()
        await asyncio.wait_for(stopped.wait(), 5)
        await asyncio.sleep(0.05)
    finally:
        loop.set_exception_handler(None)
    assert calls == 3 and not ticker.running
    assert [type(error) for error in handler_saw] == [RuntimeError]


async def test_ticker_restarted_from_its_callback_keeps_one_chain() -> None:
    calls = 0
    enough = asyncio.Event()

    def tick() -> None:
        nonlocal calls
        calls += 1
        if calls == 2:
            ticker.stop()
            ticker.start()
        if calls == 6:
            ticker.stop()
            enough.set()

    ticker = Ticker(0.01, tick, "t")
    ticker.start()
    await asyncio.wait_for(enough.wait(), 5)
    await asyncio.sleep(0.05)
    assert calls == 6  # one chain: a second one would have kept ticking
