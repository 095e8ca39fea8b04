"""The launcher in one process: the six flows of the seed, multi-owner events, execute, refusals."""

import asyncio

import pytest
from lifecycle_msgs.msg import State
from lifecycle_msgs.srv import GetState
from std_msgs.msg import Bool, Float32

from aiosugar import Action, BaseComponent, Event, Launcher, Topic, actions
from tests._support.waiting import matched
from tests.scenarios.flows.test_flows import Recipe, Worker

LEVEL = Topic("level", "Float32")
ALARM = Topic("alarm", "Bool")


@pytest.fixture
def worker() -> Worker:
    return Worker()


async def publish_level(launcher: Launcher, value: float, subscribers: int = 1) -> None:
    node = launcher._monitor.node
    pub = node.publisher("level", Float32, 10)
    await matched(pub, count=subscribers)
    pub.publish(Float32(data=value))


async def test_topic_condition_flows_1_2_3(worker: Worker) -> None:
    recipe = Recipe()
    low = Event(LEVEL.msg.data < 10.0, name="low")
    launcher = Launcher()
    launcher.add_pkg([worker], events_actions={low: [
        actions.publish_message(ALARM, Bool(data=True)),        # flow 1: Monitor
        Action(worker.on_value, args=(LEVEL.msg.data,)),        # flow 2: the component
        Action(recipe.note_level, args=(LEVEL.msg.data,)),      # flow 3: the Launcher
    ]})
    async with launcher:
        alarms = launcher._monitor.node.subscribe("alarm", Bool, 10)
        waits = asyncio.gather(launcher._monitor.engine.wait_for(low, 20), worker.engine.wait_for(low, 20))
        await asyncio.sleep(0)
        await publish_level(launcher, 3.0, subscribers=2)
        monitor_run, component_run = await waits
        assert (await asyncio.wait_for(anext(alarms), 10)).data is True
    assert monitor_run.results == [1, "level 3.0"] and component_run.results == [6.0]
    assert worker.values == [3.0] and recipe.levels == [3.0]


async def test_lifecycle_action_from_a_topic_condition(worker: Worker) -> None:
    stop = Event(LEVEL.msg.data > 100.0, name="stop worker")
    launcher = Launcher()
    launcher.add_pkg([worker], events_actions={stop: actions.stop(worker)})
    async with launcher:
        node = launcher._monitor.node
        get_state = node.client(GetState, "/worker/get_state")
        assert (await node.call(get_state, GetState.Request(), timeout=10)).current_state.id == \
            State.PRIMARY_STATE_ACTIVE
        waiter = asyncio.ensure_future(launcher.wait_for(stop, 20))
        await asyncio.sleep(0)
        await publish_level(launcher, 500.0)
        assert (await waiter).results == [True]
        assert (await node.call(get_state, GetState.Request(), timeout=10)).current_state.id == \
            State.PRIMARY_STATE_INACTIVE


async def test_callable_condition_flows_4_5_6(worker: Worker) -> None:
    recipe = Recipe()
    ready = Event(recipe.is_ready, check_rate=100, handle_once=True, name="ready")
    launcher = Launcher()
    launcher.add_pkg([worker], events_actions={ready: [
        actions.publish_message(ALARM, Bool(data=True)),        # flow 4: Monitor
        Action(worker.on_value, args=(42.0,)),                  # flow 5: bridge to the component
        Action(recipe.note_level, args=(7.0,)),                 # flow 6: the Launcher
    ]})
    async with launcher:
        (link,) = launcher.routing().bridges
        alarms = launcher._monitor.node.subscribe("alarm", Bool, 10)
        waiter = asyncio.ensure_future(launcher._monitor.engine.wait_for(ready, 20))
        await asyncio.sleep(0)
        recipe.ready = True
        run = await waiter
        assert (await asyncio.wait_for(anext(alarms), 10)).data is True
        async with asyncio.timeout(10):
            while not worker.values:
                await asyncio.sleep(0.01)
        assert worker.engine.stats(next(e for e in _events(worker) if e.name.endswith("@worker"))).runs == 1
    # the Monitor runs its system action, the Launcher's action, then signals the bridge (message 1)
    assert run.results == [1, "level 7.0", 1] and worker.values == [42.0]
    assert link.topic.startswith("/event_bridge/e_")


def _events(component: BaseComponent) -> list[Event]:
    return [event for event, _ in component._routed]


async def test_execute_runs_the_action_and_returns_its_result(worker: Worker) -> None:
    launcher = Launcher()
    launcher.add_pkg([worker])
    async with launcher:
        assert await launcher.execute(Action(worker.on_value, args=(5.0,))) == 10.0
        assert await launcher.execute(actions.stop(worker)) is True
        assert worker.lifecycle_state == "inactive"
        with pytest.raises(ZeroDivisionError):
            await launcher.execute(Action(lambda: 1 / 0))
    assert worker.node is None


async def test_refused_before_anything_starts(worker: Worker) -> None:
    stranger = Worker("stranger")
    launcher = Launcher()
    launcher.add_pkg([worker], events_actions={Event(LEVEL): Action(stranger.on_value, args=(1.0,))})
    with pytest.raises(ValueError, match="component 'stranger', which is not in the recipe"):
        async with launcher:
            pass
    assert worker.node is None
    with pytest.raises(ValueError, match="two components are named 'worker'"):
        Launcher().add_pkg([worker, Worker("worker")])
    with pytest.raises(ValueError, match="ros_log_level"):
        Launcher().add_pkg([worker], ros_log_level="loud")


class SelfStopping(BaseComponent):
    """Its timed step stops the component it runs in."""

    def __init__(self) -> None:
        super().__init__("self_stopping", inputs=[LEVEL], config=None)
        self.result: bool | None = None

    async def _execution_step(self) -> None:
        self.result = await self.stop()


async def test_a_component_can_stop_itself_from_its_own_step(ros) -> None:
    component = SelfStopping()
    await component.attach(ros)
    assert await component.start()
    async with asyncio.timeout(10):
        while component.lifecycle_state != "inactive":
            await asyncio.sleep(0.01)
    assert component._timer is None and component._subscriptions == []
    assert await component.start()  # and it comes back
    await component.detach()


class Refusing(Worker):
    def __init__(self) -> None:
        super().__init__("refusing")
        self.outputs = [ALARM]
        self.refuse = True

    def custom_on_activate(self) -> bool:
        return not self.refuse


async def test_a_failed_activation_is_rolled_back_and_components_can_be_attached_again(ros) -> None:
    component = Refusing()
    await component.attach(ros)
    assert not await component.start()
    assert component.publishers_dict == {} and component.lifecycle_state == "inactive"
    component.refuse = False
    assert await component.start()
    assert len(component.publishers_dict) == 1
    await component.detach()
    await component.attach(ros)  # a fresh node: status publisher and services again
    assert await component.start()
    await component.detach()


async def test_bridge_delivers_to_a_late_component_once_and_not_again_after_a_restart() -> None:
    recipe = Recipe()
    late = Worker("late")
    ready = Event(recipe.is_ready, check_rate=100, handle_once=True, name="ready")
    launcher = Launcher()
    launcher.add_pkg([late], events_actions={ready: Action(late.on_value, args=(1.0,))},
                     activate_all_components_on_start=False)
    async with launcher:
        recipe.ready = True  # fires while the component is not even configured
        assert await late.start()
        run = await launcher.wait_for(ready, 20)  # the component's run, not the Monitor's signal
        assert run.results == [2.0] and late.values == [1.0]
        assert await late.restart()
        await asyncio.sleep(0.2)  # a replay would arrive within this window
        assert late.values == [1.0]


async def test_activation_list_and_reserved_names_are_checked(worker: Worker) -> None:
    with pytest.raises(ValueError, match="is to be activated but is not among"):
        Launcher().add_pkg([worker], components_to_activate_on_start=[Worker("elsewhere")])
    with pytest.raises(ValueError, match="cannot be named 'monitor'"):  # where it is given
        Launcher().add_pkg([Worker("monitor")])
