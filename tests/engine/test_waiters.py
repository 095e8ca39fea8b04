"""``RunWaiters``: the next run after a call, and a cursor per task that makes a loop of waits
see every run, even runs resolved in one batch while the task was busy."""

from __future__ import annotations

import asyncio
import logging

import pytest

from aiosugar import Event
from aiosugar._engine.outcomes import EventRun, Trigger
from aiosugar._engine.waiters import RunWaiters

EVENT = Event(lambda: True, name="tick")


def run_number(n: int) -> EventRun:
    return EventRun(Trigger(EVENT, {}, {}, float(n)), seq=n)


async def test_a_first_wait_gets_only_runs_after_it_and_a_loop_gets_every_later_one() -> None:
    waiters = RunWaiters()
    waiters.resolve(run_number(1))  # before anyone waited: nobody's
    got: list[int] = []

    async def loop() -> None:
        for _ in range(5):
            got.append((await waiters.wait(EVENT.id, 5, lambda: "none")).seq)

    looping = asyncio.ensure_future(loop())
    await asyncio.sleep(0)
    for n in range(2, 7):  # one batch, the loop busy in between
        waiters.resolve(run_number(n))
    await asyncio.wait_for(looping, 5)
    assert got == [2, 3, 4, 5, 6]


async def test_two_tasks_each_see_every_run_and_a_new_task_starts_from_now() -> None:
    waiters = RunWaiters()

    async def take(count: int) -> list[int]:
        return [(await waiters.wait(EVENT.id, 5, lambda: "none")).seq for _ in range(count)]

    first, second = asyncio.ensure_future(take(4)), asyncio.ensure_future(take(4))
    await asyncio.sleep(0)
    for n in range(1, 5):
        waiters.resolve(run_number(n))
    assert await first == [1, 2, 3, 4] and await second == [1, 2, 3, 4]
    late = asyncio.ensure_future(take(1))
    await asyncio.sleep(0)
    waiters.resolve(run_number(5))
    assert await late == [5]


async def test_a_loop_further_behind_than_the_backlog_skips_the_oldest_counted_and_logged(caplog) -> None:
    waiters = RunWaiters(backlog=3)
    asyncio.get_running_loop().call_soon(waiters.resolve, run_number(1))
    assert (await waiters.wait(EVENT.id, 5, lambda: "none")).seq == 1  # this task's cursor: 1
    for n in range(2, 8):  # 6 while the task does not wait: only the last 3 are kept
        waiters.resolve(run_number(n))
    with caplog.at_level(logging.WARNING, "aiosugar.engine"):
        assert (await waiters.wait(EVENT.id, 5, lambda: "none")).seq == 5
    assert waiters.skipped == 3 and "3 runs of it skipped" in caplog.text
    assert [(await waiters.wait(EVENT.id, 5, lambda: "none")).seq for _ in range(2)] == [6, 7]


async def test_nothing_is_kept_when_no_task_waits_and_timeouts_say_what() -> None:
    waiters = RunWaiters()
    for n in range(1, 100):
        waiters.resolve(run_number(n))
    assert waiters._kept == {}
    with pytest.raises(TimeoutError, match="no tick"):
        await waiters.wait(EVENT.id, 0.01, lambda: "no tick")
