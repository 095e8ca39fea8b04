"""Every run of every owner reaches the launcher (issue 14, item 1), in both placements:
``Launcher.runs()`` and a ``wait_for`` loop each see every run of a burst, in the order the owner
completed them, each numbered by its owner (``seq``) with no report lost (``run_gaps``).

A plain rclpy process (``_support/peers/talker.py``) publishes the burst, paced.
"""

from __future__ import annotations

import asyncio
import time
from typing import Any

import pytest

from aiosugar import (
    Action,
    BaseComponent,
    EngineStoppedError,
    Event,
    EventRun,
    Launcher,
    Topic,
    component_action,
)

MODES = ["in-process", "multiprocess"]
BURST = 300
#: reliable and deep enough that the subscription never overwrites a message of the burst
BURST_TOPIC = Topic("run_burst", "Float64", qos_profile=20_000)


class Counter(BaseComponent):
    """Returns the value of each message it is run with; importable by a component process."""

    @component_action
    def seen(self, value: float = 0.0) -> float:
        return value


def burst_event(name: str) -> Event:
    return Event(BURST_TOPIC, busy="queue", queue_size=20_000, name=name)


async def collect(stream: Any, count: int) -> list[EventRun]:
    runs = []
    async for run in stream:
        runs.append(run)
        if len(runs) == count:
            break
    return runs


async def wait_loop(launcher: Launcher, event: Event, count: int, owner: str | None = None) -> list[EventRun]:
    return [await launcher.wait_for(event, 60, owner=owner) for _ in range(count)]


@pytest.mark.parametrize("placement", MODES)
async def test_runs_and_a_wait_for_loop_see_every_run_of_a_1khz_burst(placement: str, peer) -> None:
    counter = Counter("counter")
    event = burst_event("burst")
    launcher = Launcher()
    launcher.add_pkg([counter], multiprocessing=placement == "multiprocess",
                     events_actions={event: Action(counter.seen, args=(BURST_TOPIC.msg.data,))})
    async with launcher:
        streamed = asyncio.ensure_future(asyncio.wait_for(collect(launcher.runs(), BURST), 60))
        looped = asyncio.ensure_future(wait_loop(launcher, event, BURST))
        other_loop = asyncio.ensure_future(wait_loop(launcher, event, BURST, owner="counter"))
        await asyncio.sleep(0)  # the iterator and both loops are listening
        talker = peer("talker.py", "/run_burst", str(BURST), str(BURST), "1000")
        await asyncio.to_thread(talker.wait_for_line, "sent", 60)
        streamed_runs, looped_runs, owner_runs = await asyncio.gather(streamed, looped, other_loop)
        gaps = launcher.run_gaps
    for runs in (streamed_runs, looped_runs, owner_runs):
        assert [run.results[0] for run in runs] == [float(i) for i in range(BURST)]
        assert [run.seq for run in runs] == list(range(1, BURST + 1))
        assert {run.owner for run in runs} == {"/counter"}
        assert [run.data["run_burst"].data for run in runs] == [float(i) for i in range(BURST)]
    assert gaps == 0


async def test_a_wait_for_loop_gets_the_runs_that_completed_while_it_was_busy() -> None:
    counter = Counter("busy_counter")
    event = Event(lambda: True, check_rate=200.0, name="often")
    launcher = Launcher()
    launcher.add_pkg([counter], events_actions={event: Action(counter.seen)})
    async with launcher:
        stream = launcher.runs()
        first = await launcher.wait_for(event, 10)
        meanwhile = await asyncio.wait_for(collect(stream, 5), 10)  # this task is not waiting
        then = [await launcher.wait_for(event, 10) for _ in range(3)]
    after_first = [run.seq for run in meanwhile if run.seq > first.seq]
    assert [run.seq for run in then] == [first.seq + 1, first.seq + 2, first.seq + 3] == after_first[:3]


async def test_runs_iterators_end_and_waits_fail_when_the_system_stops() -> None:
    counter = Counter("stopping_counter")
    event = burst_event("never")
    launcher = Launcher()
    launcher.add_pkg([counter], events_actions={event: Action(counter.seen)})
    async with launcher:
        stream = launcher.runs()
        waiting = asyncio.ensure_future(launcher.wait_for(event, 30))
        await asyncio.sleep(0)
    assert await collect(stream, 1) == []
    with pytest.raises(EngineStoppedError):
        await waiting


@pytest.mark.slow
@pytest.mark.timeout(300)
async def test_20000_runs_at_2000_per_second_from_two_component_processes_lose_none(peer) -> None:
    per_process = 10_000
    left, right = Counter("left_counter"), Counter("right_counter")
    left_event, right_event = burst_event("left_burst"), burst_event("right_burst")
    launcher = Launcher()
    launcher.add_pkg([left, right], multiprocessing=True, events_actions={
        left_event: Action(left.seen, args=(BURST_TOPIC.msg.data,)),
        right_event: Action(right.seen, args=(BURST_TOPIC.msg.data,))})
    async with launcher:
        streamed = asyncio.ensure_future(asyncio.wait_for(collect(launcher.runs(), 2 * per_process), 120))
        loops = asyncio.ensure_future(asyncio.gather(wait_loop(launcher, left_event, per_process),
                                                     wait_loop(launcher, right_event, per_process)))
        await asyncio.sleep(0)
        started = time.monotonic()
        talker = peer("talker.py", "/run_burst", str(per_process), str(per_process), "1000", "2")
        await asyncio.to_thread(talker.wait_for_line, "sent", 120)
        runs = await streamed
        seconds = time.monotonic() - started
        left_runs, right_runs = await loops
        gaps = launcher.run_gaps
    print(f"run stream: {len(runs)} runs from two component processes in {seconds:.1f} s, gaps {gaps}")
    for owner, looped in (("/left_counter", left_runs), ("/right_counter", right_runs)):
        mine = [run for run in runs if run.owner == owner]
        assert [run.results[0] for run in mine] == [float(i) for i in range(per_process)]
        assert [run.seq for run in mine] == list(range(1, per_process + 1))
        assert [run.results[0] for run in looped] == [float(i) for i in range(per_process)]
    assert gaps == 0
