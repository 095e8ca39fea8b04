"""The six execution flows of the seed, end to end with real processes, in both modes.

A publisher process (``peers/level.py``) feeds the topic conditions; the components run in the
launcher's process (``in-process``) or each in a process of its own (``multiprocess``), where
the launcher sees their runs through their action traces and runs their actions through
``execute_method``.
"""

import asyncio
from collections.abc import Callable

import pytest
from lifecycle_msgs.msg import State
from lifecycle_msgs.srv import GetState
from std_msgs.msg import Bool, Float32
from std_srvs.srv import Trigger
from test_msgs.action import Fibonacci

from aiosugar import Action, BaseComponent, Event, Launcher, Topic, actions, component_action

LEVEL = Topic("level", "Float32")
ALARM = Topic("alarm", "Bool")
MODES = ["in-process", "multiprocess"]


class Worker(BaseComponent):
    """Records what its actions received; importable by a component process (module level)."""

    def __init__(self, name: str = "worker") -> None:
        super().__init__(name)
        self.values: list[float] = []

    @component_action
    async def on_value(self, value: float) -> float:
        self.values.append(value)
        return value * 2

    @component_action
    def on_value_sync(self, value: float) -> float:
        self.values.append(value)
        return value * 3

    @component_action
    def seen(self) -> list[float]:
        return self.values


class Recipe:
    def __init__(self) -> None:
        self.levels: list[float] = []
        self.ready = False

    async def note_level(self, level: float) -> str:
        self.levels.append(level)
        return f"level {level}"

    def is_ready(self) -> bool:
        return self.ready


@pytest.fixture(params=MODES)
def multiprocessing(request: pytest.FixtureRequest) -> bool:
    return request.param == "multiprocess"


@pytest.fixture
def level(peer: Callable[..., object]) -> Callable[[float], object]:
    """Start the publisher process with a value: ``level(3.0)``."""
    return lambda value: peer("level.py", "/level", str(value))


class StateProbe:
    """``lifecycle_msgs/GetState`` of a component from another node. Made before the launcher
    starts, so the service has long discovered the client when the first call comes (Fast DDS
    drops a response to a client whose reader the server has not matched yet)."""

    def __init__(self, ros: object, name: str) -> None:
        self.node = ros.create_node("probe")
        self.client = self.node.client(GetState, f"/{name}/get_state")

    async def __call__(self) -> int:
        return (await self.node.call(self.client, GetState.Request(), timeout=10)).current_state.id


async def test_flow_1_topic_condition_to_monitor_system_actions(multiprocessing: bool, servers: object,
                                                                level: Callable[[float], object]) -> None:
    low = Event(LEVEL.msg.data < 10.0, name="low")
    worker = Worker()
    launcher = Launcher()
    launcher.add_pkg([worker], multiprocessing=multiprocessing, events_actions={low: [
        actions.publish_message(ALARM, Bool(data=True)),
        actions.send_srv_request("/peer/trigger", Trigger, timeout=10),
        actions.send_action_goal("/peer/fibonacci", Fibonacci, Fibonacci.Goal(order=5), timeout=10)]})
    async with launcher:
        alarms = launcher.monitor.node.subscribe("alarm", Bool, 10)
        waiter = asyncio.ensure_future(launcher.wait_for(low, 30))
        await asyncio.sleep(0)
        level(3.0)
        published, response, result = (await waiter).results
        assert (await asyncio.wait_for(anext(alarms), 10)).data is True
    assert published == 1 and response.success and list(result.sequence) == [0, 1, 1, 2, 3, 5]


async def test_flow_2_topic_condition_to_component_actions(multiprocessing: bool,
                                                          level: Callable[[float], object]) -> None:
    low = Event(LEVEL.msg.data < 10.0, handle_once=True, name="low")
    worker = Worker()
    launcher = Launcher()
    launcher.add_pkg([worker], multiprocessing=multiprocessing, events_actions={low: [
        Action(worker.on_value, args=(LEVEL.msg.data,)),
        Action(worker.on_value_sync, args=(LEVEL.msg.data,))]})
    assert [r.event for r in launcher.routing().components["worker"]] == [low]
    async with launcher:
        waiter = asyncio.ensure_future(launcher.wait_for(low, 30))
        await asyncio.sleep(0)
        level(3.0)
        run = await waiter
        assert run.results == [6.0, 9.0]
        assert await launcher.execute(Action(worker.seen)) == [3.0, 3.0]


async def test_flow_3_topic_condition_to_launcher_actions(multiprocessing: bool, ros: object,
                                                         level: Callable[[float], object]) -> None:
    get_state = StateProbe(ros, "worker")
    recipe = Recipe()
    high = Event(LEVEL.msg.data > 100.0, handle_once=True, name="high")
    worker = Worker()
    launcher = Launcher()
    launcher.add_pkg([worker], multiprocessing=multiprocessing, events_actions={high: [
        Action(recipe.note_level, args=(LEVEL.msg.data,)), actions.stop(worker)]})
    async with launcher:
        assert await get_state() == State.PRIMARY_STATE_ACTIVE
        waiter = asyncio.ensure_future(launcher.wait_for(high, 30))
        await asyncio.sleep(0)
        level(500.0)
        assert (await waiter).results == ["level 500.0", True]
        assert await get_state() == State.PRIMARY_STATE_INACTIVE
        assert await launcher.execute(actions.start(worker)) is True
        assert await get_state() == State.PRIMARY_STATE_ACTIVE
        assert await launcher.execute(actions.restart(worker, wait_time=0.1)) is True
        assert await launcher.execute(Action(worker.restart)) is True  # its own action: same route
        assert await get_state() == State.PRIMARY_STATE_ACTIVE
    assert recipe.levels == [500.0]


async def test_flows_4_5_6_callable_condition(multiprocessing: bool) -> None:
    recipe = Recipe()
    ready = Event(recipe.is_ready, check_rate=100, handle_once=True, name="ready")
    worker = Worker()
    launcher = Launcher()
    launcher.add_pkg([worker], multiprocessing=multiprocessing, events_actions={ready: [
        actions.publish_message(ALARM, Bool(data=True)),        # flow 4: Monitor
        Action(worker.on_value, args=(42.0,)),                  # flow 5: bridge to the component
        Action(recipe.note_level, args=(7.0,)),                 # flow 6: the Launcher
    ]})
    async with launcher:
        alarms = launcher.monitor.node.subscribe("alarm", Bool, 10)
        monitor_run = asyncio.ensure_future(launcher.monitor.engine.wait_for(ready, 30))
        component_run = asyncio.ensure_future(launcher.wait_for(ready, 30, owner="worker"))
        await asyncio.sleep(0)
        recipe.ready = True
        assert (await monitor_run).results == [1, "level 7.0", 1]  # its actions, then the bridge signal
        assert (await component_run).results == [84.0]
        assert (await asyncio.wait_for(anext(alarms), 10)).data is True
        assert await launcher.execute(Action(worker.seen)) == [42.0]  # exactly one bridge message


async def test_bridge_reaches_a_component_activated_later_exactly_once(multiprocessing: bool) -> None:
    recipe = Recipe()
    late = Worker("late")
    ready = Event(recipe.is_ready, check_rate=100, handle_once=True, name="ready")
    launcher = Launcher()
    launcher.add_pkg([late], multiprocessing=multiprocessing, activate_all_components_on_start=False,
                     events_actions={ready: Action(late.on_value, args=(1.0,))})
    async with launcher:
        run = asyncio.ensure_future(launcher.wait_for(ready, 30))
        recipe.ready = True  # fires while the component is not even configured
        assert await launcher.execute(actions.start(late)) is True
        assert (await run).results == [2.0]
        assert await launcher.execute(actions.restart(late)) is True  # no replay on re-activation
        assert await launcher.execute(Action(late.seen)) == [1.0]


async def test_an_event_with_three_owners_fires_all_three(multiprocessing: bool,
                                                         level: Callable[[float], object]) -> None:
    recipe = Recipe()
    low = Event(LEVEL.msg.data < 10.0, handle_once=True, name="low")
    worker = Worker()
    launcher = Launcher()
    launcher.add_pkg([worker], multiprocessing=multiprocessing, events_actions={low: [
        actions.publish_message(ALARM, Bool(data=True)),        # the Monitor
        Action(worker.on_value, args=(LEVEL.msg.data,)),        # the component
        Action(recipe.note_level, args=(LEVEL.msg.data,)),      # the Launcher
    ]})
    plan = launcher.routing()
    assert len(plan.monitor) == len(plan.launcher) == len(plan.components["worker"]) == 1
    async with launcher:
        alarms = launcher.monitor.node.subscribe("alarm", Bool, 10)
        runs = asyncio.gather(launcher.wait_for(low, 30, owner="monitor"),
                              launcher.wait_for(low, 30, owner="worker"))
        await asyncio.sleep(0)
        level(3.0)
        monitor_run, worker_run = await runs
        assert (await asyncio.wait_for(anext(alarms), 10)).data is True
    assert monitor_run.results == [1, "level 3.0"] and worker_run.results == [6.0]


class Tested(BaseComponent):
    """The component of the original's actions_test."""

    def __init__(self) -> None:
        super().__init__("tested")
        self.parsed: list[float] = []
        self.acted = 0

    @component_action
    def test_action(self) -> bool:
        self.acted += 1
        return True

    @component_action
    def test_parsing_from_topic(self, topic_data: float) -> float:
        self.parsed.append(topic_data)
        return topic_data

    @component_action
    def record(self) -> dict[str, object]:
        return {"acted": self.acted, "parsed": self.parsed}


async def test_the_original_actions_test(multiprocessing: bool) -> None:
    """Routing counts at setup (2 Launcher, 2 component, 1 Monitor) and the runtime checks: the
    inline method and the component action run, and the component parses 3.0 from the message
    the Monitor published. (The original publishes once and relies on it arriving; here the
    Monitor repeats it for 3 s, so a subscription that matches late still gets one.)"""
    component = Tested()
    status = Topic("tested/status", "ComponentStatus")
    test_topic = Topic("test_topic", "Float32")
    inline_ran = asyncio.Event()

    async def inline() -> None:
        inline_ran.set()

    first = Event(status, handle_once=True, name="status seen")
    second = Event(test_topic, handle_once=True, name="test_topic seen")
    launcher = Launcher()
    launcher.add_pkg([component], multiprocessing=multiprocessing, events_actions={
        first: [Action(inline), Action(component.test_action),
                actions.publish_message(test_topic, Float32(data=3.0), publish_rate=10, publish_period=3)],
        second: [actions.log("test_topic seen"),
                 Action(component.test_parsing_from_topic, args=(test_topic.msg.data,))]})
    plan = launcher.routing()
    counts = [sum(len(r.actions) for r in routes)
              for routes in (plan.launcher, plan.components["tested"], plan.monitor)]
    assert counts == [2, 2, 1]
    async with launcher:
        parsed = asyncio.ensure_future(launcher.wait_for(second, 20, owner="tested"))
        await asyncio.wait_for(inline_ran.wait(), 20)
        assert (await parsed).results == [3.0]
        assert await launcher.execute(Action(component.record)) == {"acted": 1, "parsed": [3.0]}
