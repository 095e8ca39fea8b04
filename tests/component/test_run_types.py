"""Ports of the original's server_run_test, timed_run_test and safe_restart_test, in this process."""

import asyncio

import pytest
from aiosugar_interfaces.msg import ComponentStatus
from std_srvs.srv import SetBool
from test_msgs.action import Fibonacci

from aiosugar import BaseComponent, Bridge, ComponentConfig, Event, Launcher, Topic, actions
from aiosugar.ros import GoalFailedError


class Switch(BaseComponent):
    """A ``server`` component: its main service is ``switch/set_bool``."""

    def __init__(self) -> None:
        super().__init__("switch", config=ComponentConfig(run_type="server"), main_srv_type="SetBool")
        self.requests: list[bool] = []

    async def main_service_callback(self, request: SetBool.Request, response: SetBool.Response):
        self.requests.append(request.data)
        response.success = True
        response.message = f"set to {request.data}"
        return response


async def test_server_run_type_answers_its_main_service_from_a_monitor_action() -> None:
    switch = Switch()
    assert switch.main_srv_name == "switch/set_bool"
    status = Topic("switch/status", "ComponentStatus")
    up = Event(status, handle_once=True, name="switch up")
    launcher = Launcher()
    launcher.add_pkg([switch], ros_log_level="debug", events_actions={
        up: actions.send_srv_request("switch/set_bool", SetBool, SetBool.Request(data=True), timeout=10)})
    async with launcher:
        run = await launcher.wait_for(up, 20)
    (response,) = run.results
    assert response.success and response.message == "set to True" and switch.requests == [True]


async def test_a_server_without_a_service_type_fails_to_activate(ros: Bridge) -> None:
    component = BaseComponent("typeless", config=ComponentConfig(run_type="server"))
    await component.attach(ros)
    assert not await component.start()
    assert component.lifecycle_state != "active"
    await component.detach()


class Ticking(BaseComponent):
    def __init__(self, name: str = "ticking", **kwargs) -> None:
        super().__init__(name, config=ComponentConfig(loop_rate=10.0, **kwargs))
        self.steps = 0
        self.once_after: int | None = None
        self.once = asyncio.Event()

    def _execution_step(self) -> None:
        self.steps += 1

    async def _execute_once(self) -> None:
        self.once_after = self.steps
        self.once.set()


async def test_timed_run_type_steps_then_executes_once(ros: Bridge) -> None:
    component = Ticking()
    await component.attach(ros)
    assert await component.start()
    await asyncio.wait_for(component.once.wait(), 10)
    assert component.once_after == 1  # after the first step, as in the original
    await component.detach()


class Restarting(Ticking):
    """Calls ``safe_restart`` from its first step, as the original's test does."""

    def __init__(self, name: str, block: str) -> None:
        super().__init__(name, wait_for_restart_time=10.0)
        self.block = block
        self.value = 0
        self.outcome: asyncio.Future[BaseException | None] = asyncio.get_running_loop().create_future()

    async def _execution_step(self) -> None:
        self.steps += 1
        if self.steps > 1 or self.outcome.done():
            return
        try:
            async with self.safe_restart():
                assert self.lifecycle_state == "unconfigured"
                if self.block == "raises":
                    raise ValueError("inside the block")
                self.value = 42
        except (ValueError, RuntimeError) as exc:
            self.outcome.set_result(exc)
        else:
            self.outcome.set_result(None)


async def test_safe_restart_runs_the_block_and_comes_back(ros: Bridge) -> None:
    component = Restarting("happy", "sets")
    await component.attach(ros)
    assert await component.start()
    assert await asyncio.wait_for(component.outcome, 30) is None
    assert component.value == 42 and component.lifecycle_state == "active"
    await component.detach()


async def test_safe_restart_propagates_the_blocks_error_and_still_comes_back(ros: Bridge) -> None:
    component = Restarting("raising", "raises")
    await component.attach(ros)
    assert await component.start()
    error = await asyncio.wait_for(component.outcome, 30)
    assert isinstance(error, ValueError) and component.lifecycle_state == "active"
    await component.detach()


async def test_safe_restart_that_cannot_restart_raises_and_reports_a_component_failure(ros: Bridge) -> None:
    component = Restarting("stuck", "sets")
    statuses = ros.create_node("status_reader").subscribe("/stuck/status", ComponentStatus, 10)
    await component.attach(ros)

    async def no_start() -> bool:
        return True

    start, component.start = component.start, no_start  # the original's test makes start a no-op
    assert await start()
    error = await asyncio.wait_for(component.outcome, 30)
    assert isinstance(error, RuntimeError) and "Error restarting the component" in str(error)
    assert not component.health_status.is_healthy
    async with asyncio.timeout(10):  # published at once (and by the heartbeat)
        async for status in statuses:
            if status.status == ComponentStatus.STATUS_FAILURE_COMPONENT_LEVEL:
                break
    assert list(status.src_components) == ["stuck"]
    await component.detach()


def test_constructor_refuses_fallbacks_that_are_not_component_fallbacks() -> None:
    with pytest.raises(TypeError, match="ComponentFallbacks"):
        BaseComponent("x", fallbacks=object())


class Counter(BaseComponent):
    """An ``action_server`` component: ``counter/fibonacci``, one feedback per step."""

    def __init__(self, step_time: float = 0.0) -> None:
        super().__init__("counter", config=ComponentConfig(run_type="action_server"),
                         main_action_type=Fibonacci)
        self.step_time = step_time

    async def main_action_callback(self, goal_handle) -> Fibonacci.Result:
        sequence = [0, 1]
        for _ in range(goal_handle.request.order - 1):
            sequence.append(sequence[-1] + sequence[-2])
            goal_handle.publish_feedback(Fibonacci.Feedback(sequence=sequence))
            await asyncio.sleep(self.step_time)
        return Fibonacci.Result(sequence=sequence)


@pytest.mark.parametrize("multiprocessing", [False, True], ids=["in-process", "multiprocess"])
async def test_action_server_run_type_executes_goals_on_the_loop(multiprocessing: bool) -> None:
    counter = Counter()
    assert counter.main_action_name == "counter/fibonacci"
    launcher = Launcher()
    launcher.add_pkg([counter], multiprocessing=multiprocessing)
    async with launcher:
        goal = actions.send_action_goal("counter/fibonacci", Fibonacci, Fibonacci.Goal(order=6), timeout=10)
        result = await launcher.execute(goal)
    assert list(result.sequence) == [0, 1, 1, 2, 3, 5, 8]


async def test_a_new_goal_aborts_the_one_executing(ros: Bridge) -> None:
    counter = Counter(step_time=0.5)
    await counter.attach(ros)
    assert await counter.start()
    node = ros.create_node("goals")
    client = node.action_client(Fibonacci, "/counter/fibonacci")
    first = await node.send_goal(client, Fibonacci.Goal(order=20), timeout=10)
    second = await node.send_goal(client, Fibonacci.Goal(order=2), timeout=10)
    assert list((await second.result()).sequence) == [0, 1, 1]
    with pytest.raises(GoalFailedError, match=r"(?i)aborted"):
        await first.result()
    await counter.detach()
