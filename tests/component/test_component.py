"""Components in this process: lifecycle through the standard services, the timed step, inputs and
outputs, events routed to the component, built-in actions and the execute_method service."""

import asyncio
import json

import pytest
from aiosugar_interfaces.msg import ComponentStatus
from aiosugar_interfaces.srv import ExecuteMethod
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from std_msgs.msg import Float32

from aiosugar import Action, BaseComponent, Bridge, ComponentConfig, Event, Topic, component_action
from aiosugar._component.decorators import ComponentStateError
from tests._support.waiting import matched

LEVEL = Topic("level", "Float32")
ECHO = Topic("echo", "Float32")


class Echo(BaseComponent):
    """Republishes its input, counts its steps, and records what its actions receive."""

    def __init__(self, name: str = "echo", **kwargs) -> None:
        super().__init__(name, inputs=[LEVEL], outputs=[ECHO], **kwargs)
        self.steps = 0
        self.got: list[float] = []
        self.configured = False

    async def custom_on_configure(self) -> None:
        await asyncio.sleep(0)
        self.configured = True

    async def _execution_step(self) -> None:
        self.steps += 1

    @component_action
    async def on_low(self, level: float) -> bool:
        self.got.append(level)
        self.publishers_dict["echo"].publish(Float32(data=level))
        return True

    @component_action
    def returns(self, kind: str):
        return {"dict": {"a": 1}, "int": 3, "str": "x", "none": None, "true": True, "false": False,
                "object": object()}[kind]

    @component_action(active=True)
    def only_when_active(self) -> str:
        return "ran"

    def not_an_action(self) -> str:
        return "secret"


async def call(node, name: str, srv_type, request, timeout: float = 10.0):
    return await node.call(node.client(srv_type, name), request, timeout=timeout)


async def state(node, component: str) -> int:
    return (await call(node, f"/{component}/get_state", GetState, GetState.Request())).current_state.id


async def execute(node, component: str, method: str, **kwargs) -> ExecuteMethod.Response:
    request = ExecuteMethod.Request(name=method, kwargs_json=json.dumps(kwargs))
    return await call(node, f"/{component}/execute_method", ExecuteMethod, request)


async def test_lifecycle_inputs_outputs_and_the_timed_step(ros: Bridge) -> None:
    echo = Echo(config=ComponentConfig(loop_rate=200.0))
    await echo.attach(ros)
    manager = ros.create_node("manager")
    statuses = manager.subscribe("/echo/status", ComponentStatus, 10)
    change = ChangeState.Request(transition=Transition(id=Transition.TRANSITION_CONFIGURE))
    assert (await call(manager, "/echo/change_state", ChangeState, change)).success and echo.configured
    change = ChangeState.Request(transition=Transition(label="activate"))
    assert (await call(manager, "/echo/change_state", ChangeState, change)).success
    assert await state(manager, "echo") == State.PRIMARY_STATE_ACTIVE
    assert (await asyncio.wait_for(anext(statuses), 10)).status == ComponentStatus.STATUS_HEALTHY
    pub = manager.publisher("level", Float32, 10)
    await matched(pub)
    pub.publish(Float32(data=4.0))
    async with asyncio.timeout(10):
        while "level" not in echo.inputs_msgs or echo.steps < 3:
            await asyncio.sleep(0.01)
    assert echo.inputs_msgs["level"].data == 4.0
    assert await echo.stop() and echo.lifecycle_state == "inactive"
    assert echo.publishers_dict == {} and echo._timer is None  # the step timer is gone


async def test_event_routed_to_the_component_runs_its_action(ros: Bridge) -> None:
    echo = Echo()
    echo.add_event(Event(LEVEL.msg.data < 10.0, name="low"), Action(echo.on_low, args=(LEVEL.msg.data,)))
    await echo.attach(ros)
    assert await echo.start()
    tester = ros.create_node("tester")
    echoes = tester.subscribe("echo", Float32, 10)
    pub = tester.publisher("level", Float32, 10)
    await matched(pub, count=2)  # the input and the event's own subscription
    await matched(echo.publishers_dict["echo"])
    pub.publish(Float32(data=3.0))
    assert (await asyncio.wait_for(anext(echoes), 10)).data == 3.0
    assert echo.got == [3.0]


async def test_builtin_actions_through_execute_method(ros: Bridge) -> None:
    echo = Echo()
    await echo.attach(ros)
    manager = ros.create_node("manager")
    assert (await execute(manager, "echo", "start")).success
    assert await state(manager, "echo") == State.PRIMARY_STATE_ACTIVE
    assert (await execute(manager, "echo", "restart", wait_time=0.01)).success
    assert (await execute(manager, "echo", "stop")).success
    assert await state(manager, "echo") == State.PRIMARY_STATE_INACTIVE


@pytest.mark.parametrize(("kind", "success", "response_json", "error"), [
    ("dict", True, '{"a": 1}', ""), ("int", True, "3", ""), ("str", True, '"x"', ""),
    ("none", True, "", ""), ("true", True, "true", ""), ("false", False, "false", "returned False"),
    ("object", True, "", "not JSON serializable"),
])
async def test_execute_method_response_mapping(ros: Bridge, kind: str, success: bool, response_json: str,
                                               error: str) -> None:
    echo = Echo()
    await echo.attach(ros)
    response = await execute(ros.create_node("manager"), "echo", "returns", kind=kind)
    assert (response.success, response.response_json) == (success, response_json)
    assert error in response.error_msg


async def test_execute_method_bad_input_and_the_component_keeps_serving(ros: Bridge) -> None:
    echo = Echo()
    await echo.attach(ros)
    manager = ros.create_node("manager")
    unknown = await execute(manager, "echo", "fly")
    assert not unknown.success and "does not have a method" in unknown.error_msg
    hidden = await execute(manager, "echo", "not_an_action")
    assert not hidden.success and "does not have a method" in hidden.error_msg
    served = hidden.error_msg.partition("; its methods are: ")[2].split(", ")  # for close matches
    assert "returns" in served and "not_an_action" not in served and served == sorted(served)
    request = ExecuteMethod.Request(name="returns", kwargs_json="{not json")
    invalid = await call(manager, "/echo/execute_method", ExecuteMethod, request)
    assert not invalid.success and "invalid kwargs_json" in invalid.error_msg
    wrong = await execute(manager, "echo", "returns", colour="red")
    assert not wrong.success and "TypeError" in wrong.error_msg
    inactive = await execute(manager, "echo", "only_when_active")
    assert not inactive.success and "runs only in state active" in inactive.error_msg
    assert (await execute(manager, "echo", "returns", kind="int")).response_json == "3"


async def test_declaration_errors(ros: Bridge) -> None:
    with pytest.raises(Exception, match="node name"):
        BaseComponent("not a name")
    with pytest.raises(TypeError, match="inputs must be Topic objects"):
        BaseComponent("c", inputs=["level"])
    with pytest.raises(ValueError, match="run_type"):
        ComponentConfig(run_type="sometimes")
    with pytest.raises(ValueError, match="loop_rate"):
        ComponentConfig(loop_rate=0)
    echo = Echo()
    with pytest.raises(ComponentStateError):
        echo.only_when_active()
    with pytest.raises(TypeError, match="is a component action"):
        Event(echo.on_low)
