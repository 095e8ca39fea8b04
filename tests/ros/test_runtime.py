"""The bridge under every supported loop, embedded in the caller's loop, and its clean shutdown."""

import asyncio
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path

import anyio
import pytest
import uvloop
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from aiosugar.ros import Bridge, BridgeClosedError
from tests._support.waiting import matched

EXAMPLES = Path(__file__).parents[2] / "examples"


async def scenario() -> tuple[list[float], bool, int]:
    """Pub/sub, a service round trip and a timer: the bridge's main paths in one run."""
    async with Bridge() as ros:
        node = ros.create_node("runtime")
        sub = node.subscribe("rt", Float64, 10)
        pub = node.publisher("rt", Float64, 10)
        node.serve(Trigger, "rt_srv", lambda _req: Trigger.Response(success=True))
        ticks = 0

        def tick() -> None:
            nonlocal ticks
            ticks += 1

        node.timer(0.01, tick)
        await matched(pub)
        for i in range(3):
            pub.publish(Float64(data=float(i)))
        got = [(await asyncio.wait_for(anext(sub), 10)).data for _ in range(3)]
        response = await node.call(node.client(Trigger, "rt_srv"), Trigger.Request(), timeout=10)
        async with asyncio.timeout(10):
            while ticks < 2:
                await asyncio.sleep(0.01)
        return got, response.success, ticks


def executor_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name == "aiosugar-ros-executor"]


RUNNERS: dict[str, Callable[[], tuple[list[float], bool, int]]] = {
    "asyncio": lambda: asyncio.run(scenario()),
    "uvloop": lambda: uvloop.run(scenario()),
    "anyio": lambda: anyio.run(scenario, backend="asyncio"),
}


@pytest.mark.parametrize("runner", RUNNERS)
def test_same_behaviour_under_every_loop(runner: str) -> None:
    got, served, ticks = RUNNERS[runner]()
    assert got == [0.0, 1.0, 2.0] and served and ticks >= 2
    assert executor_threads() == []  # joined


async def test_two_bridges_share_one_loop_and_stop_cleanly() -> None:
    async with Bridge() as first, Bridge(executor="single") as second:
        pub = first.create_node("a").publisher("shared", Float64, 10)
        sub = second.create_node("b").subscribe("shared", Float64, 10)
        await matched(pub)
        pub.publish(Float64(data=4.0))
        assert (await asyncio.wait_for(anext(sub), 10)).data == 4.0
        assert len(executor_threads()) == 2
    assert executor_threads() == []


async def test_use_outside_the_running_window_is_a_clear_error() -> None:
    bridge = Bridge()
    with pytest.raises(BridgeClosedError, match="not running"):
        bridge.create_node("early")
    async with bridge:
        pass
    with pytest.raises(BridgeClosedError, match="not running"):
        bridge.create_node("late")


@pytest.mark.processes
def test_demo_prints_what_fired_and_exits_cleanly() -> None:
    done = subprocess.run([sys.executable, str(EXAMPLES / "low_battery.py")],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "event 'low_battery' fired" in done.stdout
    assert "Traceback" not in done.stderr and "Exception" not in done.stderr


async def test_closing_the_bridge_releases_pending_callers(servers) -> None:
    from test_msgs.action import Fibonacci

    bridge = Bridge()
    await bridge.start()
    node = bridge.create_node("leaving")
    client = node.action_client(Fibonacci, "/peer/fibonacci")
    goal = await node.send_goal(client, Fibonacci.Goal(order=200), timeout=10)
    waiter = asyncio.ensure_future(goal.result())
    feedback = asyncio.ensure_future(anext(goal.feedback()))
    await asyncio.wait_for(feedback, 10)
    await bridge.aclose()
    with pytest.raises(BridgeClosedError, match="closed before an answer"):
        await asyncio.wait_for(waiter, 5)
