"""Lifecycle nodes: async hooks on the loop, the standard services, invalid requests survived."""

import asyncio
import logging
import threading

import pytest
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.lifecycle import TransitionCallbackReturn
from std_msgs.msg import Float64

from aiosugar.ros import Bridge
from tests._support.waiting import matched


class Hooks:
    def __init__(self) -> None:
        self.calls: list[tuple[str, str, threading.Thread]] = []

    async def on_configure(self, previous):
        await asyncio.sleep(0.01)  # a real await on the loop
        self.calls.append(("configure", previous.label, threading.current_thread()))

    def on_activate(self, previous):
        self.calls.append(("activate", previous.label, threading.current_thread()))
        return TransitionCallbackReturn.SUCCESS

    async def on_deactivate(self, previous):
        self.calls.append(("deactivate", previous.label, threading.current_thread()))
        return False  # refuse: stays active


async def get_state(node, name: str) -> int:
    response = await node.call(node.client(GetState, f"/{name}/get_state"), GetState.Request(), timeout=10)
    return response.current_state.id


async def change_state(node, name: str, transition: Transition) -> bool:
    client = node.client(ChangeState, f"/{name}/change_state")
    return (await node.call(client, ChangeState.Request(transition=transition), timeout=10)).success


async def test_transitions_through_the_standard_services(ros: Bridge) -> None:
    hooks = Hooks()
    ros.create_lifecycle_node("managed", hooks=hooks)
    manager = ros.create_node("manager")
    assert await change_state(manager, "managed", Transition(id=Transition.TRANSITION_CONFIGURE))
    assert await change_state(manager, "managed", Transition(label="activate"))
    assert await get_state(manager, "managed") == State.PRIMARY_STATE_ACTIVE
    assert not await change_state(manager, "managed", Transition(label="deactivate"))
    assert await get_state(manager, "managed") == State.PRIMARY_STATE_ACTIVE
    assert [(name, prev) for name, prev, _ in hooks.calls] == [
        ("configure", "unconfigured"), ("activate", "inactive"), ("deactivate", "active")]
    assert {thread for *_, thread in hooks.calls} == {threading.main_thread()}


async def test_invalid_requests_are_refused_and_the_node_keeps_serving(ros: Bridge, caplog) -> None:
    ros.create_lifecycle_node("sturdy")
    manager = ros.create_node("manager")
    with caplog.at_level(logging.WARNING, logger="aiosugar.ros"):
        assert not await change_state(manager, "sturdy", Transition(id=Transition.TRANSITION_ACTIVATE))
        assert not await change_state(manager, "sturdy", Transition(id=99))
        assert not await change_state(manager, "sturdy", Transition(label="fly"))
    assert "transition 3 is not available in state 'unconfigured'" in caplog.text
    assert await get_state(manager, "sturdy") == State.PRIMARY_STATE_UNCONFIGURED
    assert await change_state(manager, "sturdy", Transition(id=Transition.TRANSITION_CONFIGURE))
    assert await get_state(manager, "sturdy") == State.PRIMARY_STATE_INACTIVE


async def test_raising_hook_is_an_error_transition(ros: Bridge, caplog) -> None:
    class Broken:
        async def on_configure(self, _previous):
            raise RuntimeError("cannot configure")

    node = ros.create_lifecycle_node("broken", hooks=Broken())
    with caplog.at_level(logging.ERROR, logger="aiosugar.ros"):
        assert not await node.configure()
    assert "on_configure raised" in caplog.text and "cannot configure" in caplog.text
    assert node.state.state_id == State.PRIMARY_STATE_UNCONFIGURED  # on_error recovered it
    assert await node.shutdown()
    assert node.state.state_id == State.PRIMARY_STATE_FINALIZED


async def test_lifecycle_publisher_follows_activation(ros: Bridge) -> None:
    node = ros.create_lifecycle_node("talker")
    pub = node.rcl.create_lifecycle_publisher(Float64, "lifecycle_out", 10)
    listener = ros.create_node("listener")
    sub = listener.subscribe("lifecycle_out", Float64)
    await matched(pub)
    await node.configure()
    pub.publish(Float64(data=1.0))  # inactive: not sent
    await node.activate()
    pub.publish(Float64(data=2.0))
    assert (await asyncio.wait_for(anext(sub), 10)).data == 2.0


async def test_invalid_requests_from_another_process(ros: Bridge, peer) -> None:
    ros.create_lifecycle_node("target")
    poker = peer("lifecycle_poker.py", "target")
    await asyncio.to_thread(poker.wait_for_line, "done")
    assert poker.lines[1:] == ["id=99 success=False", "label=fly success=False", "id=activate success=False",
                               "id=configure success=True", f"state={State.PRIMARY_STATE_INACTIVE}", "done"]


async def test_cancelled_hook_leaves_the_node_usable(ros: Bridge) -> None:
    entered = asyncio.Event()

    class Slow:
        async def on_configure(self, _previous):
            entered.set()
            await asyncio.sleep(60)

    node = ros.create_lifecycle_node("slow", hooks=Slow())
    task = asyncio.create_task(node.configure())
    await asyncio.wait_for(entered.wait(), 10)
    task.cancel()
    with pytest.raises(asyncio.CancelledError):
        await task
    assert node.state.state_id == State.PRIMARY_STATE_UNCONFIGURED
    node._hooks = None
    assert await node.configure()


async def test_a_destroyed_lifecycle_node_leaves_the_graph(ros: Bridge) -> None:
    """rclpy leaves the state machine (holding the node) to the garbage collector; we do not."""
    async with Bridge() as other:
        node = other.create_lifecycle_node("short_lived")
        observer = ros.create_node("observer")
        names = observer.rcl.get_node_names
        async with asyncio.timeout(10):
            while "short_lived" not in names():
                await asyncio.sleep(0.01)
        node.destroy()
        async with asyncio.timeout(10):
            while "short_lived" in names():
                await asyncio.sleep(0.01)
