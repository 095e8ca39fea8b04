"""Every bridge executor kind serves the same ROS I/O; the kind is validated and reaches every process."""

import asyncio

import pytest
from std_msgs.msg import Float64
from std_srvs.srv import Trigger
from test_msgs.action import Fibonacci

from aiosugar import Action, BaseComponent, ComponentConfig, Launcher, component_action
from aiosugar.ros import Bridge
from aiosugar.ros.executors import DEFAULT_EXECUTOR, EXECUTOR_KINDS
from tests._support.waiting import matched

#: the rclpy executor class each kind runs
CLASSES = {"waitset": "WaitSetExecutor", "events": "EventsExecutor", "single": "SingleThreadedExecutor"}


class Probe(BaseComponent):
    """Reports which rclpy executor serves its node."""

    def __init__(self) -> None:
        super().__init__("probe", config=ComponentConfig(run_type="event"))

    @component_action
    def executor_class(self) -> str:
        return type(self.node.rcl.executor).__name__


def test_the_default_is_the_waitset_executor() -> None:
    assert DEFAULT_EXECUTOR == "waitset" == EXECUTOR_KINDS[0]
    assert Bridge().executor == "waitset" and Launcher().executor == "waitset"


@pytest.mark.parametrize("bad", ["multi", "", None, 1])
def test_an_unknown_executor_kind_is_refused_at_construction(bad: object) -> None:
    with pytest.raises(ValueError, match="executor must be one of 'waitset', 'events', 'single'"):
        Bridge(executor=bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="executor must be one of"):
        Launcher(executor=bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("kind", EXECUTOR_KINDS)
async def test_every_kind_serves_topics_services_and_goals(kind: str, servers) -> None:
    async with Bridge(executor=kind) as ros:
        node = ros.create_node("user")
        assert type(node.rcl.executor).__name__ == CLASSES[kind]
        sub = node.subscribe("kinds", Float64, 10)
        pub = node.publisher("kinds", Float64, 10)
        await matched(pub)
        for value in (1.0, 2.0, 3.0):
            pub.publish(Float64(data=value))
        assert [(await asyncio.wait_for(anext(sub), 10)).data for _ in range(3)] == [1.0, 2.0, 3.0]
        node.serve(Trigger, "own", lambda _req: Trigger.Response(success=True, message=kind))
        own = await node.call(node.client(Trigger, "own"), Trigger.Request(), timeout=10)
        assert own.message == kind
        remote = await node.call(node.client(Trigger, "/peer/trigger"), Trigger.Request(), timeout=10)
        assert remote.message == "peer"
        goal = await node.send_goal(node.action_client(Fibonacci, "/peer/fibonacci"), Fibonacci.Goal(order=4),
                                    timeout=10)
        feedback = [list(f.sequence) async for f in goal.feedback()]
        assert list((await goal.result()).sequence) == [0, 1, 1, 2, 3] and feedback


async def test_entities_made_and_destroyed_while_the_thread_waits_never_stop_delivery() -> None:
    """The waitset executor holds what it waits on; destroying it from the loop defers to the wait."""
    async with Bridge() as ros:
        node = ros.create_node("churner")
        kept = node.subscribe("steady", Float64, 1000)
        pub = node.publisher("steady", Float64, 1000)
        await matched(pub)
        for cycle in range(300):
            sub = node.subscribe("steady", Float64, 10, handler=lambda _msg: None)
            client = node.client(Trigger, "nowhere")
            action = node.action_client(Fibonacci, "nowhere")
            pub.publish(Float64(data=float(cycle)))
            await asyncio.sleep(0)  # the thread is waiting (or taking) while these go
            sub.close()
            node.rcl.destroy_client(client)
            action.destroy()
        got = [(await asyncio.wait_for(anext(kept), 10)).data for _ in range(300)]
        assert got == [float(cycle) for cycle in range(300)]


@pytest.mark.parametrize("multiprocessing", [False, True], ids=["in-process", "multiprocess"])
@pytest.mark.parametrize("kind", ["waitset", "single"])
async def test_the_launcher_runs_its_kind_in_its_bridge_and_every_component_process(
        kind: str, multiprocessing: bool) -> None:
    probe = Probe()
    launcher = Launcher(executor=kind)
    launcher.add_pkg([probe], multiprocessing=multiprocessing)
    async with launcher:
        assert launcher.monitor is not None
        assert type(launcher.monitor.node.rcl.executor).__name__ == CLASSES[kind]
        assert await launcher.execute(Action(probe.executor_class)) == CLASSES[kind]
