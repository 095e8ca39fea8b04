"""One behaviour wherever a component runs: each scenario in the launcher's process, in a
component process and (where it applies) in the process that replaced a killed one.

The same test body runs in every placement (the ``placement`` fixtures), so the placements
cannot drift apart: namespaces, the launcher's config file and ``reconfigure(path)``, what a
recipe sets on a component after constructing it, and the refusals of bad declarations.
"""

from __future__ import annotations

import asyncio
import json
import logging
import os
import signal
import threading
from pathlib import Path
from typing import Any

import attrs
import pytest
from aiosugar_interfaces.srv import ExecuteMethod
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.exceptions import InvalidNamespaceException
from std_msgs.msg import Float32
from std_srvs.srv import Trigger

from aiosugar import (
    Action,
    BaseComponent,
    ComponentConfig,
    ComponentFallbacks,
    Event,
    Launcher,
    Topic,
    component_action,
    component_fallback,
)
from tests._support.waiting import until

IN_PROCESS, MULTIPROCESS, RESPAWNED = "in-process", "multiprocess", "respawned"
slow = pytest.mark.slow


@pytest.fixture(params=[IN_PROCESS, pytest.param(MULTIPROCESS, marks=slow)])
def placement(request: pytest.FixtureRequest) -> str:
    """Where the component runs: the launcher's process or a process of its own."""
    return request.param


@pytest.fixture(params=[IN_PROCESS, pytest.param(MULTIPROCESS, marks=slow),
                        pytest.param(RESPAWNED, marks=slow)])
def placement_or_respawn(request: pytest.FixtureRequest) -> str:
    """As ``placement``, and in the process that replaced a killed component process."""
    return request.param


def launched(launcher: Launcher, components: list[BaseComponent], placement: str, **options: Any) -> None:
    """``add_pkg`` the components in ``placement`` (with a respawn policy for ``respawned``)."""
    launcher.add_pkg(components, multiprocessing=placement != IN_PROCESS, **options)
    if placement == RESPAWNED:
        launcher.on_process_fail(max_retries=3, backoff=0.1)


async def respawn(launcher: Launcher, name: str, timeout: float = 60.0) -> None:
    """SIGKILL ``name``'s process, then wait until its successor is ACTIVE again."""
    killed = launcher._processes[name].pid
    assert killed is not None
    os.kill(killed, signal.SIGKILL)

    def back() -> bool:
        process = launcher._processes.get(name)
        return (process is not None and process.pid not in (None, killed) and process.returncode is None
                and process.lifecycle_state == "active" and process.answering.is_set())

    await until(back, timeout, f"'{name}' respawned and ACTIVE")


async def settle(launcher: Launcher, name: str, placement: str) -> None:
    """In the ``respawned`` placement, replace ``name``'s process; elsewhere nothing."""
    if placement == RESPAWNED:
        await respawn(launcher, name)


# -- 1. namespaces --------------------------------------------------------------------------

LEVEL = Topic("level", "Float32")


class Echo(BaseComponent):
    """Doubles what its routed event gives it; says which namespace its node is in."""

    def __init__(self, name: str = "echo") -> None:
        super().__init__(name, inputs=[LEVEL])

    @component_action
    def on_level(self, value: float) -> float:
        return value * 2

    @component_action
    def where(self) -> str:
        return self.node.namespace


@pytest.mark.parametrize(("namespace", "absolute"), [("robot", "/robot"), ("/robot", "/robot"),
                                                     ("a/b", "/a/b"), ("/a/b", "/a/b"), ("", "/")])
async def test_a_namespaced_recipe_runs_the_same_in_every_placement(
        ros: Any, placement: str, namespace: str, absolute: str) -> None:
    source = ros.create_node("level_source")
    publisher = source.publisher(f"{absolute.rstrip('/')}/level", Float32)
    echo = Echo()
    launcher = Launcher(namespace=namespace)
    assert launcher.namespace == absolute
    low = Event(LEVEL.msg.data < 10.0, handle_once=True, name="low")
    launched(launcher, [echo], placement, events_actions={low: Action(echo.on_level, args=(LEVEL.msg.data,))})
    async with launcher:
        assert launcher.monitor is not None and launcher.monitor.node.namespace == absolute
        assert await launcher.execute(Action(echo.where)) == absolute
        node = f"{absolute.rstrip('/')}/echo"
        await until(lambda: node in source.node_names(), 10, f"{node} in the graph")
        waiter = asyncio.ensure_future(launcher.wait_for(low, 30))
        try:
            async with asyncio.timeout(30):
                while not waiter.done():  # until the component's subscription has matched
                    publisher.publish(Float32(data=3.0))
                    await asyncio.wait({waiter}, timeout=0.1)
        finally:
            waiter.cancel()
        assert waiter.result().results == [6.0]


@slow
@pytest.mark.parametrize(("namespace", "absolute"), [("robot", "/robot"), ("a/b", "/a/b")])
async def test_a_respawned_component_keeps_its_launchers_relative_namespace(
        ros: Any, namespace: str, absolute: str) -> None:
    publisher = ros.create_node("level_source").publisher(f"{absolute}/level", Float32)
    echo = Echo()
    launcher = Launcher(namespace=namespace)
    low = Event(LEVEL.msg.data < 10.0, name="low")
    launched(launcher, [echo], RESPAWNED, events_actions={low: Action(echo.on_level, args=(LEVEL.msg.data,))})
    async with launcher:
        await respawn(launcher, "echo")
        assert await launcher.execute(Action(echo.where)) == absolute
        waiter = asyncio.ensure_future(launcher.wait_for(low, 30))
        try:
            async with asyncio.timeout(30):
                while not waiter.done():
                    publisher.publish(Float32(data=4.0))
                    await asyncio.wait({waiter}, timeout=0.1)
        finally:
            waiter.cancel()
        assert waiter.result().results == [8.0]


@pytest.mark.parametrize("namespace", ["/a/b/", "robot/", "ro bot", "a//b", "~/x", "1robot"])
def test_a_namespace_no_node_takes_is_refused_when_it_is_given(namespace: str) -> None:
    with pytest.raises(InvalidNamespaceException, match="Invalid namespace"):
        Launcher(namespace=namespace)
    launcher = Launcher()
    with pytest.raises(InvalidNamespaceException):
        launcher.namespace = namespace
    assert launcher.namespace == "/"
    with pytest.raises(TypeError, match="a namespace must be a string, not 3"):
        Launcher(namespace=3)  # type: ignore[arg-type]


async def test_a_node_rclpy_would_refuse_is_refused_before_it_is_made(ros: Any) -> None:
    """rclpy failing inside its node constructor while the executor runs can deadlock: the
    bridge refuses first, and keeps serving."""
    async with asyncio.timeout(10):
        with pytest.raises(InvalidNamespaceException):
            ros.create_node("fine", "/a/b/")
        with pytest.raises(InvalidNamespaceException):
            ros.create_lifecycle_node("fine", "ro bot")
    assert ros.create_node("fine", "robot").namespace == "/robot"


# -- 2. the launcher's config file, reconfigure(path) --------------------------------------


@attrs.define(kw_only=True)
class GainConfig(ComponentConfig):
    gain: float = 1.0


class Configured(BaseComponent):
    def __init__(self, name: str = "configured") -> None:
        super().__init__(name, config=GainConfig())

    @component_action
    def seen(self) -> dict[str, Any]:
        return {"file": self.config_file, "gain": self.config.gain}

    @component_action
    async def reload(self) -> dict[str, Any]:
        """Down to unconfigured and up again: a configure re-reads the config file."""
        async with self.safe_restart():
            pass
        return self.seen()


def write(path: Path, gain: float, extra: str = "") -> None:
    path.write_text(f"configured:\n  gain: {gain}\n{extra}")


def warnings_of(keys: tuple[str, ...], caplog: pytest.LogCaptureFixture,
                capfd: pytest.CaptureFixture[str]) -> dict[str, int]:
    """How often the unknown-key warning of each key was printed, here and by a component process."""
    there = [line for line in capfd.readouterr().err.splitlines() if line.startswith("[configured]")]
    here = [record.getMessage() for record in caplog.records if record.name == "aiosugar.config"]
    return {key: sum(f"unknown key '{key}'" in message for message in here)
            + sum(f"unknown key '{key}'" in line for line in there) for key in keys}


async def test_the_launchers_config_file_configures_components_in_every_placement(
        tmp_path: Path, placement_or_respawn: str, caplog: pytest.LogCaptureFixture,
        capfd: pytest.CaptureFixture[str]) -> None:
    caplog.set_level(logging.WARNING, "aiosugar.config")
    common = tmp_path / "system.yaml"
    write(common, 2.0, "  colour: red\n")  # an unknown key: warned about once
    configured = Configured()
    launcher = Launcher(config_file=str(common))
    launched(launcher, [configured], placement_or_respawn)
    async with launcher:
        assert await launcher.execute(Action(configured.seen)) == {"file": str(common), "gain": 2.0}
        write(common, 3.0, "  colour: red\n")
        assert await launcher.execute(Action(configured.reload)) == {"file": str(common), "gain": 3.0}
        write(common, 4.0, "  colour: red\n")  # read by the next configure, a respawned one's too
        if placement_or_respawn == RESPAWNED:
            await respawn(launcher, "configured")
        else:
            await launcher.execute(Action(configured.reload))
        assert await launcher.execute(Action(configured.seen)) == {"file": str(common), "gain": 4.0}

        own = tmp_path / "own.yaml"
        write(own, 5.0, "  shade: dark\n")  # first read where the component runs
        assert await launcher.execute(Action(configured.reconfigure, args=(str(own),))) is True
        assert await launcher.execute(Action(configured.seen)) == {"file": str(own), "gain": 5.0}
        write(own, 6.0, "  shade: dark\n")
        if placement_or_respawn == RESPAWNED:
            await respawn(launcher, "configured")
        else:
            await launcher.execute(Action(configured.reload))
        assert await launcher.execute(Action(configured.seen)) == {"file": str(own), "gain": 6.0}
    assert warnings_of(("colour", "shade"), caplog, capfd) == {"colour": 1, "shade": 1}


# -- 4. what a recipe sets after construction ------------------------------------------------


class Declared(BaseComponent):
    """A server component whose declaration the recipe changes after constructing it."""

    def __init__(self, name: str = "declared") -> None:
        super().__init__(name, inputs=[Topic("first", "Float32")], config=ComponentConfig(run_type="server"),
                         main_srv_type="Trigger")
        self.threshold = 1.0
        self.labels: list[str] = ["built"]
        self.lock = threading.Lock()  # does not pickle: constructed again in a component process

    def main_service_callback(self, request: Any, response: Any) -> Any:
        response.success, response.message = True, f"{self.node_name} over {self.threshold}"
        return response

    @component_action
    def described(self) -> dict[str, Any]:
        return {"main_srv_name": self.main_srv_name, "inputs": [topic.name for topic in self.inputs],
                "outputs": [topic.name for topic in self.outputs], "threshold": self.threshold,
                "labels": self.labels, "max_request_bytes": self.max_request_bytes,
                "max_json_depth": self.max_json_depth, "max_restart_wait": self.max_restart_wait,
                "lock": type(self.lock).__name__}

    @component_action
    def echo(self, text: str) -> str:
        return text


async def test_what_a_recipe_sets_after_construction_travels_to_every_placement(
        ros: Any, placement_or_respawn: str) -> None:
    declared = Declared()
    declared.main_srv_name = "custom/trigger"        # assigned anew
    declared.inputs.append(Topic("second", "Float32"))  # changed in place
    declared.outputs = [Topic("out", "Float32")]
    declared.threshold = 7.5                          # a subclass attribute
    declared.labels.append("recipe")
    declared.max_request_bytes = 64                   # a class attribute, set on the instance
    declared.max_json_depth = 3
    declared.max_restart_wait = 5.0
    client_node = ros.create_node("declared_client")
    client = client_node.client(Trigger, "/custom/trigger")
    execute = client_node.client(ExecuteMethod, "/declared/execute_method")

    async def call(name: str, kwargs_json: str) -> ExecuteMethod.Response:
        return await client_node.call(execute, ExecuteMethod.Request(name=name, kwargs_json=kwargs_json),
                                      timeout=10)

    launcher = Launcher()
    launched(launcher, [declared], placement_or_respawn)
    async with launcher:
        await settle(launcher, "declared", placement_or_respawn)
        assert await launcher.execute(Action(declared.described)) == {
            "main_srv_name": "custom/trigger", "inputs": ["first", "second"], "outputs": ["out"],
            "threshold": 7.5, "labels": ["built", "recipe"], "max_request_bytes": 64,
            "max_json_depth": 3, "max_restart_wait": 5.0, "lock": "lock"}
        response = await client_node.call(client, Trigger.Request(), timeout=10)
        assert (response.success, response.message) == (True, "declared over 7.5")
        refused = await call("echo", json.dumps({"text": "x" * 100}))
        assert not refused.success and "64" in refused.error_msg, refused.error_msg
        refused = await call("echo", json.dumps({"text": [[["deep"]]]}))
        assert not refused.success and "3" in refused.error_msg, refused.error_msg
        refused = await call("restart", json.dumps({"wait_time": 6.0}))
        assert not refused.success and "from 0 to 5" in refused.error_msg, refused.error_msg
        assert (await call("echo", json.dumps({"text": "ok"}))).response_json == '"ok"'


async def test_an_attribute_set_after_construction_that_cannot_travel_is_refused(placement: str) -> None:
    declared = Declared()
    declared.handle = threading.Lock()  # type: ignore[attr-defined]
    launcher = Launcher()
    launched(launcher, [declared], placement)
    if placement == IN_PROCESS:  # nothing travels: it is the object itself
        async with launcher:
            assert await launcher.execute(Action(declared.echo, args=("ok",))) == "ok"
        return
    with pytest.raises(ValueError, match=r"component 'declared': its attribute 'handle' was set or "
                                         r"changed after construction and cannot be sent to its process: "
                                         r"TypeError"):
        async with launcher:
            pass
    changed = Declared()
    changed.run_listeners.append(lambda run: None)  # changed in place, into what does not pickle
    launcher = Launcher()
    launched(launcher, [changed], placement)
    with pytest.raises(ValueError, match=r"its attribute 'run_listeners' was set or changed after"):
        async with launcher:
            pass


# -- 8. refusals where they belong -----------------------------------------------------------


async def test_a_component_named_monitor_is_refused_by_add_pkg(placement: str) -> None:
    with pytest.raises(ValueError, match="a component cannot be named 'monitor'"):
        Launcher().add_pkg([Echo("monitor")], multiprocessing=placement != IN_PROCESS)


async def test_declaring_while_the_launcher_runs_is_refused(placement: str) -> None:
    echo = Echo()
    launcher = Launcher()
    launched(launcher, [echo], placement)
    low = Event(LEVEL.msg.data < 10.0, name="low")
    async with launcher:
        with pytest.raises(RuntimeError, match="the launcher is running: add components before"):
            launcher.add_pkg([Echo("late")], multiprocessing=placement != IN_PROCESS)
        with pytest.raises(RuntimeError, match="the launcher is running: add events before"):
            launcher.on(low, Action(echo.on_level, args=(1.0,)))
        with pytest.raises(RuntimeError, match="the launcher is running: set its respawn policy"):
            launcher.on_process_fail()
        with pytest.raises(RuntimeError, match="the launcher is running: set its namespace"):
            launcher.namespace = "other"
        with pytest.raises(RuntimeError, match="the launcher is running already"):
            await launcher.__aenter__()
        assert [c.node_name for c in launcher._components] == ["echo"]
    launcher.on(low, Action(echo.on_level, args=(1.0,)))  # declared again once it is down


def _in(options: list[str]) -> Any:
    return attrs.validators.in_(options)


@attrs.define(kw_only=True)
class ModeConfig(ComponentConfig):
    mode: str = attrs.field(default="a", validator=_in(["a", "b"]))
    speed: float = attrs.field(default=1.0, validator=attrs.validators.gt(0.0))


class Moded(BaseComponent):
    def __init__(self, name: str = "moded") -> None:
        super().__init__(name, config=ModeConfig(run_type="event"))

    @component_action
    def mode(self) -> str:
        return self.config.mode


async def set_parameter(node: Any, client: Any, name: str, value: ParameterValue) -> tuple[bool, str]:
    request = SetParameters.Request(parameters=[Parameter(name=name, value=value)])
    result = (await node.call(client, request, timeout=10)).results[0]
    return result.successful, result.reason


async def test_a_validators_refusal_reaches_a_parameter_client_as_its_message(
        ros: Any, placement: str) -> None:
    node = ros.create_node("moded_params")
    client = node.client(SetParameters, "/moded/set_parameters")
    moded = Moded()
    launcher = Launcher()
    launched(launcher, [moded], placement)
    async with launcher:
        ok, reason = await set_parameter(node, client, "mode", ParameterValue(
            type=ParameterType.PARAMETER_STRING, string_value="c"))
        assert not ok and reason == "mode: 'mode' must be in ['a', 'b'] (got 'c')", reason
        ok, reason = await set_parameter(node, client, "speed", ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE, double_value=-1.0))
        assert not ok and reason == "speed: 'speed' must be > 0.0: -1.0", reason
        assert await set_parameter(node, client, "mode", ParameterValue(
            type=ParameterType.PARAMETER_STRING, string_value="b")) == (True, "")
        assert await launcher.execute(Action(moded.mode)) == "b"


class GivesUp(BaseComponent):
    """Fails, cannot repair itself, and reports its giveup with an action that returns None."""

    def __init__(self, name: str = "gives_up") -> None:
        super().__init__(name, config=ComponentConfig(run_type="event"), fallbacks=ComponentFallbacks(
            on_any_fail=Action(self.repair), on_giveup=Action(self.report_giveup), rate=20.0))
        self.giveups = 0

    @component_fallback
    def repair(self) -> bool:
        return False

    @component_fallback
    def report_giveup(self) -> None:
        self.giveups += 1

    @component_action
    def break_down(self) -> None:
        self.health_status.set_fail_component()

    @component_action
    def reported(self) -> int:
        return self.giveups


async def test_an_on_giveup_action_returning_none_is_not_a_failure(
        placement: str, caplog: pytest.LogCaptureFixture, capfd: pytest.CaptureFixture[str]) -> None:
    caplog.set_level(logging.INFO, "aiosugar")
    gives_up = GivesUp()
    launcher = Launcher()
    launched(launcher, [gives_up], placement)
    async with launcher:
        await launcher.execute(Action(gives_up.break_down))
        async with asyncio.timeout(30):
            while await launcher.execute(Action(gives_up.reported)) < 1:
                await asyncio.sleep(0.05)
    text = caplog.text + capfd.readouterr().err
    assert "fallback on_giveup 'GivesUp.report_giveup' (attempt 1) ran" in text, text
    assert "on_any_fail 'GivesUp.repair' (attempt 1) failed: returned False" in text
    assert "returned None" not in text


async def test_an_attribute_set_while_the_component_runs_takes_effect_or_is_refused(placement: str) -> None:
    """In the launcher's process the object is the component: a change takes effect. In a
    process of its own the object is its declaration: a change is refused, never lost."""
    declared = Declared()
    launcher = Launcher()
    launched(launcher, [declared], placement)
    async with launcher:
        if placement == IN_PROCESS:
            declared.threshold = 9.0
            assert (await launcher.execute(Action(declared.described)))["threshold"] == 9.0
        else:
            with pytest.raises(RuntimeError, match="component 'declared' runs in a process of its own: "
                                                   "'threshold' set on this object would not reach it"):
                declared.threshold = 9.0
            assert (await launcher.execute(Action(declared.described)))["threshold"] == 1.0
    declared.threshold = 9.0  # a declaration again once the launcher is down


def test_a_components_name_is_set_by_its_constructor_only() -> None:
    """Its status and main service names derive from it: a rename is refused in any placement."""
    declared = Declared()
    with pytest.raises(AttributeError, match="component 'declared': 'node_name' is set by the constructor"):
        declared.node_name = "renamed"
    assert declared.node_name == "declared" and declared.health_status.component == "declared"


@slow
async def test_a_change_in_place_while_running_elsewhere_is_named_and_not_sent_to_a_respawn(
        caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.WARNING, "aiosugar.launcher")
    declared = Declared()
    launcher = Launcher()
    launched(launcher, [declared], RESPAWNED)
    async with launcher:
        declared.labels.append("while running")  # cannot be refused: it is not an assignment
        await respawn(launcher, "declared")
        # the respawn runs as its predecessor did: as first sent, with its reported configuration
        assert (await launcher.execute(Action(declared.described)))["labels"] == ["built"]
    assert ("component 'declared': labels changed in place on the launcher's object while it runs in a "
            "process of its own: not sent") in caplog.text
