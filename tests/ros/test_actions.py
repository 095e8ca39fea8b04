"""Action goals through the bridge against a real action server in another process."""

import asyncio

import pytest
from action_msgs.msg import GoalStatus, GoalStatusArray
from rclpy.qos import qos_profile_action_status_default
from test_msgs.action import Fibonacci

from aiosugar.ros import Bridge, GoalFailedError, GoalRejectedError, ServiceUnavailableError

ACTION = "/peer/fibonacci"


async def test_goal_result_and_feedback(ros: Bridge, servers) -> None:
    node = ros.create_node("goals")
    client = node.action_client("test_msgs/action/Fibonacci", ACTION)
    goal = await node.send_goal(client, Fibonacci.Goal(order=5), timeout=10)
    feedback = [list(f.sequence) async for f in goal.feedback()]
    result = await asyncio.wait_for(goal.result(), 10)
    assert list(result.sequence) == [0, 1, 1, 2, 3, 5]
    assert feedback[-1] == [0, 1, 1, 2, 3, 5]
    assert goal.status == GoalStatus.STATUS_SUCCEEDED


async def test_rejected_goal_raises(ros: Bridge, servers) -> None:
    node = ros.create_node("goals")
    client = node.action_client(Fibonacci, ACTION)
    with pytest.raises(GoalRejectedError, match="rejected"):
        await node.send_goal(client, Fibonacci.Goal(order=-1), timeout=10)


async def test_cancel_then_result_reports_canceled(ros: Bridge, servers) -> None:
    node = ros.create_node("goals")
    client = node.action_client(Fibonacci, ACTION)
    goal = await node.send_goal(client, Fibonacci.Goal(order=200), timeout=10)
    assert await goal.cancel(timeout=10)
    with pytest.raises(GoalFailedError, match="CANCELED") as failed:
        await asyncio.wait_for(goal.result(), 10)
    assert failed.value.status == GoalStatus.STATUS_CANCELED


async def test_cancelling_the_awaiting_task_cancels_the_goal(ros: Bridge, servers) -> None:
    node = ros.create_node("goals")
    canceled = asyncio.Event()
    goal_ids: list[bytes] = []

    def on_status(msg: GoalStatusArray) -> None:
        for status in msg.status_list:
            ours = bytes(status.goal_info.goal_id.uuid) in goal_ids
            if ours and status.status == GoalStatus.STATUS_CANCELED:
                canceled.set()

    # transient-local like the server's status publisher: a late match still gets the latest array
    node.subscribe(f"{ACTION}/_action/status", GoalStatusArray, qos_profile_action_status_default,
                   handler=on_status)
    client = node.action_client(Fibonacci, ACTION)
    accepted: asyncio.Future = asyncio.get_running_loop().create_future()

    async def navigate() -> object:  # a recipe task that owns the goal
        goal = await node.send_goal(client, Fibonacci.Goal(order=200), timeout=10)
        accepted.set_result(goal)
        return await goal.result()

    task = asyncio.create_task(navigate())
    goal = await asyncio.wait_for(accepted, 10)
    goal_ids.append(bytes(goal._rcl.goal_id.uuid))
    await anext(goal.feedback())  # the goal is executing
    task.cancel()
    with pytest.raises(asyncio.CancelledError):
        await task
    await asyncio.wait_for(canceled.wait(), 10)


async def test_missing_action_server(ros: Bridge) -> None:
    node = ros.create_node("goals")
    client = node.action_client(Fibonacci, "/nobody/here")
    with pytest.raises(ServiceUnavailableError, match="action server '/nobody/here'"):
        await node.send_goal(client, Fibonacci.Goal(order=1), timeout=0.3)
