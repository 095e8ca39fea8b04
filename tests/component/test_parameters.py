"""Configuration as ROS parameters, the parameter and reconfigure actions, trigger_*, shutdown."""

import asyncio
from pathlib import Path

import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from std_srvs.srv import Trigger

from aiosugar import Action, ComponentConfig, Event, Launcher, actions
from tests._support.waiting import until
from tests.scenarios.flows.test_flows import Worker


class Parameters:
    """The standard parameter services of a component, from another node (made before it starts)."""

    def __init__(self, ros: object, name: str) -> None:
        self.node = ros.create_node(f"{name}_params")
        self.getter = self.node.client(GetParameters, f"/{name}/get_parameters")
        self.setter = self.node.client(SetParameters, f"/{name}/set_parameters")

    async def get(self, name: str) -> object:
        response = await self.node.call(self.getter, GetParameters.Request(names=[name]), timeout=10)
        value = response.values[0]
        return {ParameterType.PARAMETER_DOUBLE: value.double_value,
                ParameterType.PARAMETER_STRING: value.string_value}[value.type]

    async def set_double(self, name: str, value: float) -> tuple[bool, str]:
        parameter = Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                              double_value=value))
        request = SetParameters.Request(parameters=[parameter])
        response = await self.node.call(self.setter, request, timeout=10)
        return response.results[0].successful, response.results[0].reason


async def test_config_fields_are_ros_parameters_read_and_set_by_the_standard_services(ros) -> None:
    params = Parameters(ros, "worker")
    worker = Worker()
    launcher = Launcher()
    launcher.add_pkg([worker])
    async with launcher:
        assert await params.get("loop_rate") == 100.0 and await params.get("run_type") == "timed"
        assert await params.set_double("loop_rate", 5.0) == (True, "")
        await until(lambda: worker.config.loop_rate == 5.0)
        ok, reason = await params.set_double("loop_rate", -1.0)
        assert not ok and "loop_rate must be a number within" in reason
        assert worker.config.loop_rate == 5.0
        assert await worker.set_param("loop_rate", 7.0) is True  # written back to the parameter
        assert await params.get("loop_rate") == 7.0


@pytest.mark.parametrize("multiprocessing", [False, True], ids=["in-process", "multiprocess"])
async def test_parameter_and_reconfigure_actions_reach_the_component_wherever_it_runs(
        ros, tmp_path: Path, multiprocessing: bool) -> None:
    params = Parameters(ros, "worker")
    worker = Worker()
    launcher = Launcher()
    launcher.add_pkg([worker], multiprocessing=multiprocessing)
    config_file = tmp_path / "worker.yaml"
    config_file.write_text("/**:\n  loop_rate: 4.0\nworker:\n  wait_for_restart_time: 30.0\n")
    async with launcher:
        assert await launcher.execute(actions.update_parameter(worker, "loop_rate", 20.0)) is True
        assert await params.get("loop_rate") == 20.0
        update = actions.update_parameters(worker, ["loop_rate", "run_type"], [8.0, "event"],
                                           keep_alive=False)
        assert await launcher.execute(update) is True  # stopped, set, started again
        assert await params.get("run_type") == "event"
        assert await launcher.execute(actions.reconfigure(worker, ComponentConfig(loop_rate=3.0))) is True
        assert await params.get("loop_rate") == 3.0 and await params.get("run_type") == "timed"
        assert await launcher.execute(actions.reconfigure(worker, str(config_file))) is True
        assert await params.get("loop_rate") == 4.0
        assert await launcher.execute(Action(worker.seen)) == []  # still serving, active again
        with pytest.raises(Exception, match="has no configuration field"):
            await launcher.execute(Action(worker.set_param, args=("volume", 3)))


def test_parameter_actions_check_their_input_when_built() -> None:
    worker = Worker()
    with pytest.raises(ValueError, match="loop_rate must be a number within"):
        actions.update_parameter(worker, "loop_rate", -5.0)
    with pytest.raises(TypeError, match="volume"):
        actions.update_parameter(worker, "volume", 1)
    with pytest.raises(ValueError, match="2 names but 1 values"):
        actions.update_parameters(worker, ["loop_rate", "run_type"], [1.0])
    with pytest.raises(TypeError, match="expected a ComponentConfig or a file path"):
        actions.reconfigure(worker, {"loop_rate": 1.0})
    with pytest.raises(TypeError, match="expected a component"):
        actions.update_parameter(object(), "loop_rate", 1.0)


async def test_trigger_service_and_action_server_send_defaults(servers) -> None:
    launcher = Launcher()
    launcher.add_pkg([Worker()])
    async with launcher:
        response = await launcher.execute(actions.trigger_service("/peer/trigger", Trigger, timeout=10))
        assert response.success
        result = await launcher.execute(actions.trigger_action_server("/peer/fibonacci", "Fibonacci",
                                                                      timeout=10))
        assert list(result.sequence) == [0, 1]  # the peer's answer to a default goal (order 0)


async def test_shutdown_action_sets_shutdown_requested() -> None:
    flag = {"go": False}
    go = Event(lambda: flag["go"], handle_once=True, name="go")
    launcher = Launcher()
    launcher.add_pkg([Worker()], events_actions={go: actions.shutdown()})
    async with launcher:
        assert not launcher.shutdown_requested.is_set()
        flag["go"] = True
        await asyncio.wait_for(launcher.shutdown_requested.wait(), 10)


def test_shutdown_action_ends_bringup() -> None:
    go = Event(lambda: True, handle_once=True, name="go")
    launcher = Launcher()
    launcher.add_pkg([Worker()], multiprocessing=True, events_actions={go: actions.shutdown()})
    launcher.bringup()  # returns: the event fired at once
