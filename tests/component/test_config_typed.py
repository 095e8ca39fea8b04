"""Typed configuration: a file's values built into nested attrs classes, lists of them, numpy
arrays, Literal, Union, Optional and enum fields, refused with their key path when wrong, and the
same values as ROS parameters (dotted names), wherever the component runs."""

from __future__ import annotations

import enum
import json
import logging
import pickle
import re
from pathlib import Path
from typing import Literal, Optional, Union

import attrs
import numpy as np
import numpy.typing as npt
import pytest
import yaml

from aiosugar import Action, BaseComponent, ComponentConfig, ConfigError, Launcher, actions, component_action
from aiosugar._component.parameters import parameter_values
from aiosugar._procs import spec

MODES = ["in-process", "multiprocess"]


class Mode(enum.Enum):
    FAST = "fast"
    SLOW = "slow"


@attrs.define
class Limits:
    speed: float = attrs.field(default=1.0, validator=attrs.validators.le(10.0))
    accel: float = 0.5


@attrs.define
class Waypoint:
    x: float
    y: float = 0.0


def _array_eq(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and np.array_equal(a, b)


@attrs.define(kw_only=True)
class PlannerConfig(ComponentConfig):
    limits: Limits = attrs.Factory(Limits)
    waypoints: list[Waypoint] = attrs.Factory(list)
    gains: npt.NDArray[np.float64] = attrs.field(factory=lambda: np.zeros(3),
                                                 eq=attrs.cmp_using(eq=_array_eq))
    matrix: np.ndarray = attrs.field(factory=lambda: np.eye(2), eq=attrs.cmp_using(eq=_array_eq))
    shape: Literal["circle", "square"] = "circle"
    size: Union[float, str] = 1.0  # noqa: UP007 (the typing form is what users write, too)
    mode: Mode = Mode.SLOW
    tolerance: Optional[float] = None  # noqa: UP045
    names: list[str] = attrs.Factory(list)
    enabled: bool = True
    backup: Limits | None = None


PLANNER = {
    "limits": {"speed": 2.5},
    "waypoints": [{"x": 1.0, "y": 2.0}, {"x": 3}],
    "gains": [1, 2, 3],
    "matrix": [[1.0, 2.0], [3.0, 4.0]],
    "shape": "square",
    "size": "large",
    "mode": "FAST",
    "tolerance": 0.1,
    "names": ["a", "b"],
    "backup": {"speed": 4.0, "accel": 1.0},
}
EXPECTED = PlannerConfig(
    loop_rate=10.0, limits=Limits(speed=2.5), waypoints=[Waypoint(1.0, 2.0), Waypoint(3.0)],
    gains=np.array([1.0, 2.0, 3.0]), matrix=np.array([[1.0, 2.0], [3.0, 4.0]]), shape="square",
    size="large", mode=Mode.FAST, tolerance=0.1, names=["a", "b"], backup=Limits(4.0, 1.0))
#: what the ROS parameters of EXPECTED hold
EXPECTED_PARAMETERS = {
    "loop_rate": 10.0, "run_type": "timed", "wait_for_restart_time": 60.0, "status_rate": 1.0,
    "limits.speed": 2.5, "limits.accel": 0.5, "gains": [1.0, 2.0, 3.0], "shape": "square",
    "size": "large", "mode": "fast", "tolerance": 0.1, "names": ["a", "b"], "enabled": True,
    "backup.speed": 4.0, "backup.accel": 1.0,
}


def write(path: Path, planner: dict[str, object]) -> Path:
    sections = {"/**": {"loop_rate": 10.0}, "planner": planner}
    if path.suffix == ".json":
        path.write_text(json.dumps(sections))
    else:
        path.write_text(yaml.safe_dump(sections))
    return path


def described(config: PlannerConfig) -> list[str]:
    """What a test compares across processes: the values and the types they arrived as."""
    return [repr(config), type(config.limits).__name__, type(config.waypoints[0]).__name__,
            type(config.gains).__name__, str(config.gains.dtype), type(config.mode).__name__,
            type(config.backup).__name__]


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
def test_a_file_gives_typed_values(tmp_path: Path, suffix: str) -> None:
    config = PlannerConfig.from_file(write(tmp_path / f"c{suffix}", PLANNER), "planner")
    assert config == EXPECTED
    assert isinstance(config.limits, Limits) and isinstance(config.waypoints[1], Waypoint)
    assert config.gains.dtype == np.float64 and config.mode is Mode.FAST
    assert described(config) == described(EXPECTED)


def test_toml_files_are_typed_too(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text('[planner]\ngains = [1, 2, 3]\nmode = "slow"\n[planner.limits]\nspeed = 3\n'
                    '[[planner.waypoints]]\nx = 1.5\n')
    config = PlannerConfig.from_file(path, "planner")
    assert config.limits == Limits(speed=3.0) and config.waypoints == [Waypoint(1.5)]
    assert _array_eq(config.gains, np.array([1.0, 2.0, 3.0])) and config.mode is Mode.SLOW


def test_plain_data_round_trips() -> None:
    plain = EXPECTED.to_plain()
    assert plain["gains"] == [1.0, 2.0, 3.0] and plain["mode"] == "fast" and plain["limits"] == {
        "speed": 2.5, "accel": 0.5}
    assert json.loads(json.dumps(plain)) == plain
    assert PlannerConfig().updated(plain) == EXPECTED


def test_typed_values_survive_pickling_as_a_respawn_restores_them() -> None:
    assert pickle.loads(pickle.dumps(EXPECTED)) == EXPECTED

    class Holder:
        node_name = "planner"
        config: ComponentConfig = EXPECTED
        config_file: str | None = None

    holder, restored = Holder(), Holder()
    restored.config = PlannerConfig()
    spec.restore_config(restored, spec.config_state(holder))
    assert restored.config == EXPECTED and described(restored.config) == described(EXPECTED)


def test_a_mapping_for_a_nested_config_updates_the_fields_it_names() -> None:
    base = PlannerConfig(limits=Limits(speed=2.0, accel=3.0))
    assert base.updated({"limits": {"speed": 4}}).limits == Limits(speed=4.0, accel=3.0)
    assert base.updated({"limits.accel": 1}).limits == Limits(speed=2.0, accel=1.0)
    assert base.updated({"limits": Limits()}).limits == Limits()  # an instance replaces
    assert base.updated({"limits": Limits(speed=5.0), "limits.accel": 1.0}).limits == Limits(5.0, 1.0)
    assert base.updated({"backup": {"accel": 2.0}}).backup == Limits(accel=2.0)  # None: built whole
    assert base.limits == Limits(speed=2.0, accel=3.0)  # a copy; the original is unchanged


BAD = [
    ({"limits": {"speed": "fast"}}, "limits.speed", "expected float, got 'fast'"),
    ({"limits": 3}, "limits", "expected a mapping of Limits's fields, got 3"),
    ({"limits": {"speed": 20.0}}, "limits.speed", "'speed' must be <= 10.0: 20.0"),
    ({"limits": {"sped": 1.0}}, "limits.sped", "no such field in Limits (its fields: speed, accel)"),
    ({"waypoints": [{"x": 1}, 5]}, "waypoints[1]", "expected a mapping of Waypoint's fields, got 5"),
    ({"waypoints": [{"x": "a"}]}, "waypoints[0].x", "expected float, got 'a'"),
    ({"waypoints": [{"y": 1.0}]}, "waypoints[0].x", "required, missing"),
    ({"waypoints": [{"x": 1.0, "z": 1.0}]}, "waypoints[0].z", "no such field in Waypoint (its fields: x, y)"),
    ({"waypoints": {"x": 1.0}}, "waypoints", "expected list[Waypoint] (a list), got {'x': 1.0}"),
    ({"gains": ["a", 1]}, "gains", "expected array of float64"),
    ({"gains": 3}, "gains", "expected array of float64 (a list of numbers), got 3"),
    ({"matrix": [[1.0], [1.0, 2.0]]}, "matrix",
     "expected array (a list of numbers, nested lists of one length)"),
    ({"matrix": [["a", "b"]]}, "matrix", "expected array (a list of numbers), got [['a', 'b']]"),
    ({"shape": "oval"}, "shape", "expected one of 'circle', 'square', got 'oval'"),
    ({"size": [1]}, "size", "expected float | str, got [1]"),
    ({"mode": "medium"}, "mode", "expected a Mode ('fast', 'slow', or a member's name), got 'medium'"),
    ({"tolerance": "x"}, "tolerance", "expected float | None, got 'x'"),
    ({"backup": 3}, "backup", "expected Limits | None, got 3"),
    ({"backup": {"speed": 11.0}}, "backup.speed", "'speed' must be <= 10.0: 11.0"),
    ({"names": "ab"}, "names", "expected list[str] (a list), got 'ab'"),
    ({"names": ["a", 2]}, "names[1]", "expected str, got 2"),
    ({"enabled": 1}, "enabled", "expected bool, got 1"),
    ({"loop_rate": "fast"}, "loop_rate", "expected float, got 'fast'"),
    ({"loop_rate": 0}, "loop_rate", "loop_rate must be a number within"),
    ({"limits.speed": "x"}, "limits.speed", "expected float, got 'x'"),
    ({"size.x": 1}, "size", "is not a nested configuration"),
]


@pytest.mark.parametrize(("planner", "path", "reason"), BAD,
                         ids=[f"{case[1]}-{i}" for i, case in enumerate(BAD)])
def test_each_wrong_value_is_refused_with_its_key_path(tmp_path: Path, planner: dict[str, object], path: str,
                                                      reason: str) -> None:
    file = write(tmp_path / "c.yaml", planner)
    with pytest.raises(ConfigError) as refused:
        PlannerConfig.from_file(file, "planner")
    assert str(refused.value).startswith(f"config file {file}, component 'planner': {path}: {reason}")
    assert [where for where, _ in refused.value.errors] == [path]
    assert refused.value.errors[0][1].startswith(reason)
    assert isinstance(refused.value, ValueError) and isinstance(refused.value, TypeError)
    with pytest.raises(ConfigError, match=f"^{re.escape(path)}: "):  # the same without a file
        PlannerConfig().updated(planner)


def test_every_wrong_value_of_a_file_is_named_in_one_message(tmp_path: Path) -> None:
    file = write(tmp_path / "c.yaml", {"limits": {"speed": "fast"}, "shape": "oval",
                                       "waypoints": [{"x": 1}, {"x": "b"}]})
    with pytest.raises(ConfigError) as refused:
        PlannerConfig.from_file(file, "planner")
    assert sorted(path for path, _ in refused.value.errors) == ["limits.speed", "shape", "waypoints[1].x"]
    assert "limits.speed: expected float, got 'fast'" in str(refused.value)


def test_no_value_is_coerced_from_another_kind() -> None:
    with pytest.raises(ConfigError, match="status_rate: expected float, got '3'"):
        PlannerConfig().updated({"status_rate": "3"})
    with pytest.raises(ConfigError, match="enabled: expected bool, got 'false'"):
        PlannerConfig().updated({"enabled": "false"})
    assert PlannerConfig().updated({"size": 2}).size == 2.0  # an int is a float
    assert PlannerConfig().updated({"mode": "slow"}).mode is Mode.SLOW  # by value
    assert PlannerConfig().updated({"mode": Mode.FAST}).mode is Mode.FAST


def test_an_unknown_top_level_key_is_still_reported_and_skipped(tmp_path: Path, caplog) -> None:
    file = write(tmp_path / "c.yaml", {"colour": "red", "colour.shade": 1, "shape": "square"})
    with caplog.at_level(logging.WARNING, logger="aiosugar.config"):
        config = PlannerConfig.from_file(file, "planner")
    assert config.shape == "square"
    assert "unknown key 'colour'" in caplog.text and "unknown key 'colour.shade'" in caplog.text


def test_parameters_are_the_simple_values_by_dotted_name() -> None:
    assert parameter_values(EXPECTED) == EXPECTED_PARAMETERS
    assert "backup.speed" not in parameter_values(PlannerConfig())  # None: no parameters


class Planner(BaseComponent):
    """Reports its configuration (importable by a component process: module level)."""

    def __init__(self, config_file: str | None = None, config: PlannerConfig | None = None) -> None:
        super().__init__("planner", config=config or PlannerConfig(), config_file=config_file)

    @component_action
    def described(self) -> list[str]:
        return described(self.config)


def test_parameter_actions_refuse_wrong_values_with_their_path() -> None:
    planner = Planner()
    with pytest.raises(ConfigError, match=re.escape("limits.speed: expected float, got 'fast'")):
        actions.update_parameter(planner, "limits.speed", "fast")
    with pytest.raises(ConfigError, match=r"waypoints\[0\]: expected a mapping"):
        actions.update_parameter(planner, "waypoints", [3])


class RosParameters:
    """The standard parameter services of a component, from another node (made before it starts)."""

    def __init__(self, ros: object, name: str) -> None:
        from rcl_interfaces.srv import GetParameters, SetParameters

        self.node = ros.create_node(f"{name}_typed_params")
        self.getter = self.node.client(GetParameters, f"/{name}/get_parameters")
        self.setter = self.node.client(SetParameters, f"/{name}/set_parameters")

    async def get(self, names: list[str], timeout: float = 10) -> dict[str, object]:
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        response = await self.node.call(self.getter, GetParameters.Request(names=names), timeout=timeout)
        values = [parameter_value_to_python(value) for value in response.values]
        return {name: list(value) if not isinstance(value, bool | int | float | str) else value
                for name, value in zip(names, values, strict=True)}

    async def set(self, name: str, value: object) -> tuple[bool, str]:
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        response = await self.node.call(self.setter, request, timeout=10)
        return response.results[0].successful, response.results[0].reason


@pytest.mark.parametrize("multiprocessing", [False, True], ids=MODES)
async def test_file_values_reach_the_component_and_its_parameters_typed_wherever_it_runs(
        ros, tmp_path: Path, multiprocessing: bool) -> None:
    params = RosParameters(ros, "planner")
    planner = Planner(str(write(tmp_path / "planner.yaml", PLANNER)))
    assert planner.config == EXPECTED
    launcher = Launcher()
    launcher.add_pkg([planner], multiprocessing=multiprocessing)
    async with launcher:
        assert await launcher.execute(Action(planner.described)) == described(EXPECTED)
        assert await params.get(list(EXPECTED_PARAMETERS)) == EXPECTED_PARAMETERS

        assert await params.set("limits.speed", 7.5) == (True, "")
        assert await params.set("gains", [4, 5, 6]) == (True, "")  # an integer array, stored as doubles
        assert await params.set("mode", "SLOW") == (True, "")  # a member's name, stored as its value
        changed = attrs.evolve(EXPECTED, limits=Limits(speed=7.5), gains=np.array([4.0, 5.0, 6.0]),
                               mode=Mode.SLOW)
        assert await launcher.execute(Action(planner.described)) == described(changed)
        assert await params.get(["limits.speed", "gains", "mode"]) == {
            "limits.speed": 7.5, "gains": [4.0, 5.0, 6.0], "mode": "slow"}

        ok, reason = await params.set("limits.speed", 20.0)
        assert not ok and reason.startswith("limits.speed: 'speed' must be <= 10.0")
        ok, reason = await params.set("shape", "oval")
        assert not ok and reason == "shape: expected one of 'circle', 'square', got 'oval'"
        ok, reason = await params.set("limits.accel", "fast")
        assert not ok and "limits.accel takes a float" in reason
        ok, reason = await params.set("names", [1, 2])
        assert not ok and "names[0] takes a str" in reason
        assert await launcher.execute(Action(planner.described)) == described(changed)  # nothing applied

        assert await launcher.execute(actions.update_parameter(planner, "limits.accel", 2.0)) is True
        assert (await params.get(["limits.accel"]))["limits.accel"] == 2.0  # written back, dotted
        again = attrs.evolve(changed, limits=Limits(speed=7.5, accel=2.0))
        assert await launcher.execute(actions.reconfigure(planner, again)) is True  # arrays travel
        assert await launcher.execute(Action(planner.described)) == described(again)
        with pytest.raises(Exception, match=r"waypoints\[0\].x: expected float, got 'a'"):
            await launcher.execute(Action(planner.set_param, args=("waypoints", [{"x": "a"}])))


class Opaque:
    """A type no file builds (as a ROS message field would be)."""


@attrs.define(kw_only=True)
class ContainersConfig(ComponentConfig):
    stops: dict[str, Waypoint] = attrs.Factory(dict)
    pair: tuple[int, str] = (0, "")
    labels: frozenset[str] = frozenset()
    limits_by_name: dict[str, Limits | None] = attrs.Factory(dict)
    handle: Opaque | None = None
    anything: object = None


@attrs.define(kw_only=True)
class UntypedConfig(ComponentConfig):
    untyped = attrs.field(default=0)  # no annotation: any value, as given


def test_containers_of_configs_and_types_no_file_builds() -> None:
    config = ContainersConfig().updated({
        "stops": {"home": {"x": 1}}, "pair": [2, "b"], "labels": ["a", "a", "b"],
        "limits_by_name": {"slow": {"speed": 0.5}, "none": None}, "anything": [1, "x"]})
    assert config.stops == {"home": Waypoint(1.0)} and config.pair == (2, "b")
    assert config.labels == frozenset({"a", "b"})
    assert config.limits_by_name == {"slow": Limits(speed=0.5), "none": None}
    assert config.anything == [1, "x"] and UntypedConfig().updated({"untyped": "u"}).untyped == "u"
    handle = Opaque()
    assert ContainersConfig().updated({"handle": handle}).handle is handle
    for values, refusal in [
            ({"stops": {"home": {"x": "a"}}}, "stops.home.x: expected float, got 'a'"),
            ({"stops": {"my stop": 1}}, "stops['my stop']: expected a mapping of Waypoint's fields, got 1"),
            ({"pair": [1]}, "pair: expected tuple[int, str] (2 items), got [1]"),
            ({"pair": [1, 2]}, "pair[1]: expected str, got 2"),
            ({"labels": "ab"}, "labels: expected frozenset[str] (a list), got 'ab'"),
            ({"limits_by_name": {"x": {"speed": 30.0}}}, "limits_by_name.x.speed: 'speed' must be <= 10.0"),
            ({"handle": "h"}, "handle: expected Opaque | None, got 'h'"),
            ({"handle.x": 1}, "handle: is not a nested configuration")]:
        with pytest.raises(ConfigError) as refused:
            ContainersConfig().updated(values)
        assert str(refused.value).startswith(refusal), str(refused.value)


def test_a_config_class_whose_annotations_cannot_be_resolved_is_named() -> None:
    @attrs.define(kw_only=True)
    class Local(ComponentConfig):
        nested: Undefined | None = None  # noqa: F821 (what the test is about)

    with pytest.raises(TypeError, match=r"config class .*Local: its field types cannot be resolved"):
        Local().updated({"nested": None})


@attrs.define(kw_only=True)
class CheckedConfig(ComponentConfig):
    ratio: float = attrs.field(default=0.5, validator=attrs.validators.instance_of(float))
    #: checked against ratio: a validator that reads the instance
    ceiling: float = attrs.field(default=1.0)

    @ceiling.validator
    def _above_ratio(self, attribute: attrs.Attribute, value: float) -> None:
        if value < self.ratio:
            raise ValueError(f"ceiling {value} is below ratio {self.ratio}")


def test_validators_refuse_with_their_message_at_their_field() -> None:
    assert CheckedConfig().updated({"ratio": 1}).ratio == 1.0  # built as a float, so instance_of holds
    with pytest.raises(ConfigError, match=r"^ceiling: ceiling 0.1 is below ratio 0.5$"):
        CheckedConfig().updated({"ceiling": 0.1})
    with pytest.raises(ConfigError, match=r"^ceiling: ceiling 1.0 is below ratio 2.0$"):
        CheckedConfig().updated({"ratio": 2.0})
    config = CheckedConfig()
    with pytest.raises(TypeError, match="'ratio' must be <class 'float'>"):  # assignment: attrs as ever
        config.ratio = "x"


@pytest.mark.slow
async def test_typed_values_set_at_run_time_survive_a_respawn(ros, tmp_path: Path) -> None:
    import asyncio
    import os
    import signal

    from aiosugar.errors import CallTimeoutError, ServerLostError
    from tests._support.waiting import until

    params = RosParameters(ros, "planner")
    # the file's values, read once (a component with a config file reads it again on every configure)
    planner = Planner(config=PlannerConfig.from_file(write(tmp_path / "planner.yaml", PLANNER), "planner"))
    launcher = Launcher()
    launcher.add_pkg([planner], multiprocessing=True)
    launcher.on_process_fail(backoff=0.1)
    async with launcher:
        assert await params.set("limits.speed", 6.0) == (True, "")  # a nested field, by its dotted name
        gains = actions.update_parameter(planner, "gains", np.array([7.0, 8.0]))  # travels as a list
        assert await launcher.execute(gains) is True
        changed = attrs.evolve(EXPECTED, limits=Limits(speed=6.0), gains=np.array([7.0, 8.0]))
        assert await launcher.execute(Action(planner.described)) == described(changed)
        old = launcher._processes["planner"]
        os.kill(old.pid, signal.SIGKILL)
        await old.exited()
        await until(lambda: launcher._processes["planner"] is not old
                    and launcher._processes["planner"].lifecycle_state == "active", 20, "ACTIVE again")
        assert await launcher.execute(Action(planner.described)) == described(changed)
        # the client may still know the dead process's server for a while, and Fast DDS drops the
        # answer to a request the new server got before it matched the client: ask again, in 20 s
        deadline = asyncio.get_running_loop().time() + 20
        while True:
            try:
                values = await params.get(["limits.speed", "gains"], timeout=2)
                break
            except (ServerLostError, CallTimeoutError):
                if asyncio.get_running_loop().time() > deadline:
                    raise
        assert values == {"limits.speed": 6.0, "gains": [7.0, 8.0]}
