"""The forward-only deadline (``aiosugar._core.deadline``): fires once per silence, pushed by
arrivals without re-creating its timer, re-armed by the next arrival, late-loop margin.

The loop's clock is shifted forward by the tests (``shifted``), so silences pass without waiting.
"""

from __future__ import annotations

import asyncio
import time

import pytest

from aiosugar._core.deadline import Deadline
from tests.engine.test_deadlines import ShiftedClock, timers_due


@pytest.fixture
async def shifted(monkeypatch: pytest.MonkeyPatch) -> ShiftedClock:
    clock = ShiftedClock(asyncio.get_running_loop())
    monkeypatch.setattr(asyncio.get_running_loop(), "time", clock)
    return clock


async def test_fires_once_per_silence_and_rearms_on_the_next_push(shifted: ShiftedClock) -> None:
    fired: list[float] = []
    deadline = Deadline(2.0, lambda: fired.append(shifted()))
    assert not deadline.armed
    deadline.push()
    shifted.advance(1.5)
    await timers_due()
    deadline.push()  # 2 s from now
    shifted.advance(1.5)
    await timers_due()  # the timer expired early, found due ahead and sleeps again
    assert fired == [] and deadline.armed
    shifted.advance(0.6)
    await timers_due()
    assert len(fired) == 1 and not deadline.armed
    shifted.advance(60)  # still silent: fired once only
    await timers_due()
    assert len(fired) == 1
    deadline.push()
    shifted.advance(2.0)
    await timers_due()
    assert len(fired) == 2


async def test_pushes_move_due_forward_without_touching_the_timer(shifted: ShiftedClock) -> None:
    checks: list[None] = []
    deadline = Deadline(2.0, lambda: None, on_check=lambda: checks.append(None))
    deadline.push()
    armed = deadline.handle
    for _ in range(1000):
        deadline.push()
        shifted.advance(0.0015)
    assert deadline.handle is armed and not armed.cancelled()
    assert deadline.due == pytest.approx(shifted() + 2.0, abs=0.01)
    await timers_due()
    assert checks == []
    deadline.cancel()
    assert armed.cancelled() and deadline.handle is None


async def test_push_with_a_time_and_a_custom_clock(shifted: ShiftedClock) -> None:
    fired: list[None] = []
    deadline = Deadline(1.0, lambda: fired.append(None), clock=shifted)
    deadline.push(shifted() - 0.5)  # arrived half a second ago
    assert deadline.due == pytest.approx(shifted() + 0.5)
    shifted.advance(1.0)  # the timer sleeps the full second, then finds due passed
    await timers_due()
    assert fired == [None]


async def test_cancel_stops_it_until_the_next_push(shifted: ShiftedClock) -> None:
    fired: list[None] = []
    deadline = Deadline(1.0, lambda: fired.append(None))
    deadline.push()
    deadline.cancel()
    shifted.advance(5)
    await timers_due()
    assert fired == [] and not deadline.armed
    deadline.push()
    shifted.advance(1)
    await timers_due()
    assert fired == [None]


async def test_inactive_it_neither_arms_nor_fires(shifted: ShiftedClock) -> None:
    active = True
    fired: list[None] = []
    checks: list[None] = []
    deadline = Deadline(1.0, lambda: fired.append(None), active=lambda: active,
                        on_check=lambda: checks.append(None))
    deadline.push()
    active = False
    shifted.advance(1)
    await timers_due()  # the expiry finds it inactive: disarmed, not counted, not fired
    assert (fired, checks, deadline.armed) == ([], [], False)
    deadline.push()
    assert not deadline.armed
    active = True
    deadline.push()
    shifted.advance(1)
    await timers_due()
    assert (len(fired), len(checks)) == (1, 1)


async def test_a_late_timer_looks_again_before_it_fires() -> None:
    loop = asyncio.get_running_loop()
    fired = asyncio.Event()
    deadline = Deadline(0.3, fired.set, late=0.1)
    deadline.push()
    time.sleep(0.5)  # this loop is held up past the deadline and past the late margin
    await timers_due()  # the timer ran late: it looks again in 0.1 s instead of firing
    assert not fired.is_set() and deadline.armed
    pushed = loop.time()
    deadline.push()  # the arrival the hold-up delayed, read now
    await asyncio.sleep(0.2)
    assert not fired.is_set()  # the second look found due ahead
    await asyncio.wait_for(fired.wait(), 5)
    assert loop.time() - pushed >= 0.3


async def test_a_late_timer_with_no_arrival_meanwhile_fires_after_the_margin() -> None:
    loop = asyncio.get_running_loop()
    fired: list[float] = []
    done = asyncio.Event()
    deadline = Deadline(0.05, lambda: (fired.append(loop.time()), done.set()), late=0.1)
    deadline.push()
    time.sleep(0.3)
    held = loop.time()
    await timers_due()
    assert fired == []
    await asyncio.wait_for(done.wait(), 5)
    assert len(fired) == 1 and fired[0] - held >= 0.09


async def test_made_outside_a_loop() -> None:
    fired = asyncio.Event()
    deadline = await asyncio.to_thread(Deadline, 0.01, fired.set, clock=time.monotonic)
    deadline.push()
    await asyncio.wait_for(fired.wait(), 5)
