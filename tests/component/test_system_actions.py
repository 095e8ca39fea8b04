"""System actions run by an engine owner: publish, service request, action goal (flows 1 and 4)."""

import asyncio
import logging

import pytest
from std_msgs.msg import Bool, Float32
from std_srvs.srv import Trigger
from test_msgs.action import Fibonacci

from aiosugar import Bridge, Event, EventEngine, Topic, actions
from tests._support.waiting import matched

LEVEL = Topic("level", "Float32")
ALARM = Topic("alarm", "Bool")


async def fire(engine: EventEngine, event: Event, node, timeout: float = 20.0):
    """Publish a level that satisfies ``event`` until it runs; return the run."""
    pub = node.publisher("level", Float32, 10)
    await matched(pub)
    waiter = asyncio.ensure_future(engine.wait_for(event, timeout))
    await asyncio.sleep(0)
    pub.publish(Float32(data=1.0))
    return await waiter


async def test_topic_condition_publishes_a_message(ros: Bridge) -> None:
    monitor, listener = ros.create_node("monitor"), ros.create_node("listener")
    alarms = listener.subscribe("alarm", Bool, 10)
    low = Event(LEVEL.msg.data < 10.0)
    engine = EventEngine(monitor)
    engine.add(low, actions.publish_message(ALARM, Bool(data=True)))
    async with engine:
        run = await fire(engine, low, monitor)
        assert run.results == [1]
        assert (await asyncio.wait_for(anext(alarms), 10)).data is True


async def test_publish_at_a_rate_for_a_period(ros: Bridge) -> None:
    monitor = ros.create_node("monitor")
    low = Event(LEVEL.msg.data < 10.0)
    engine = EventEngine(monitor)
    engine.add(low, actions.publish_message(ALARM, Bool(data=True), publish_rate=50, publish_period=0.2))
    async with engine:
        run = await fire(engine, low, monitor)
    assert run.results == [10]
    assert run.outcomes[0].ended - run.outcomes[0].started >= 0.15


async def test_service_request_and_action_goal_to_real_servers(ros: Bridge, servers) -> None:
    monitor = ros.create_node("monitor")
    low = Event(LEVEL.msg.data < 10.0)
    engine = EventEngine(monitor)
    goal = Fibonacci.Goal(order=5)
    engine.add(low, [actions.send_srv_request("/peer/trigger", "std_srvs/srv/Trigger", timeout=10),
                     actions.send_action_goal("/peer/fibonacci", Fibonacci, goal, timeout=10)])
    async with engine:
        run = await fire(engine, low, monitor)
    assert run.ok, run.outcomes
    response, result = run.results
    assert isinstance(response, Trigger.Response) and response.message == "peer"
    assert list(result.sequence) == [0, 1, 1, 2, 3, 5]


async def test_callable_condition_runs_a_system_action(ros: Bridge) -> None:
    monitor, listener = ros.create_node("monitor"), ros.create_node("listener")
    alarms = listener.subscribe("alarm", Bool, 10)
    ready = asyncio.Event()
    event = Event(ready.is_set, check_rate=100, handle_once=True)
    engine = EventEngine(monitor)
    engine.add(event, actions.publish_message(ALARM, Bool(data=True)))
    async with engine:
        waiter = asyncio.ensure_future(engine.wait_for(event, 20))
        await matched(monitor.publisher("alarm", Bool, 10))  # discovery done before the trigger
        ready.set()
        assert (await waiter).results == [1]
        assert (await asyncio.wait_for(anext(alarms), 10)).data is True


async def test_log_action(caplog) -> None:
    event = Event(LEVEL)
    engine = EventEngine()
    engine.add(event, actions.log("battery checked", logger_name="recipe"))
    with caplog.at_level(logging.INFO, logger="recipe"):
        async with engine:
            waiter = asyncio.ensure_future(engine.wait_for(event, 10))
            await asyncio.sleep(0)
            engine.feed(LEVEL, Float32())
            await waiter
    assert "battery checked" in caplog.text


def test_bad_system_actions_are_refused_when_declared() -> None:
    with pytest.raises(TypeError, match="carries std_msgs/msg/Bool, not Float32"):
        actions.publish_message(ALARM, Float32())
    with pytest.raises(ValueError, match="publish_period needs a publish_rate"):
        actions.publish_message(ALARM, Bool(), publish_period=1.0)
    with pytest.raises(ValueError, match="publish_rate must be a positive number"):
        actions.publish_message(ALARM, Bool(), publish_rate=0)
    with pytest.raises(TypeError, match="takes a Trigger_Request"):
        actions.send_srv_request("/x", Trigger, Bool())
    with pytest.raises(TypeError, match="takes a Fibonacci_Goal"):
        actions.send_action_goal("/x", Fibonacci, Trigger.Request())
    with pytest.raises(TypeError, match="runs on a ROS node"):
        EventEngine().add(Event(LEVEL), actions.publish_message(ALARM, Bool()))


async def test_execute_reuses_the_bound_entities(ros: Bridge) -> None:
    monitor = ros.create_node("monitor")
    publish = actions.publish_message(ALARM, Bool(data=True))
    async with EventEngine(monitor) as engine:
        for _ in range(3):
            assert (await engine.execute(publish)).result == 1
        assert monitor.rcl.count_publishers("/alarm") == 1
