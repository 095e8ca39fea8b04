"""Component configuration: validation on every assignment, files with a common section."""

import json
import logging

import attrs
import pytest

from aiosugar import BaseComponent, Bridge, ComponentConfig


@attrs.define(kw_only=True)
class PlannerConfig(ComponentConfig):
    speed: float = attrs.field(default=1.0, validator=attrs.validators.instance_of(float))


def test_validated_on_every_assignment() -> None:
    config = ComponentConfig(loop_rate=10.0, run_type="TIMED")
    assert config.run_type == "timed"
    with pytest.raises(ValueError, match="loop_rate must be a number within"):
        config.loop_rate = -1
    with pytest.raises(ValueError, match="run_type must be one of"):
        config.run_type = "sometimes"
    assert ComponentConfig(run_type="Server").run_type == "server"
    assert ComponentConfig(run_type="ACTION_SERVER").run_type == "action_server"


@pytest.mark.parametrize("suffix", [".yaml", ".json", ".toml"])
def test_files_merge_the_common_section_with_the_component_s_own(tmp_path, suffix: str, caplog) -> None:
    sections = {"/**": {"loop_rate": 5.0, "speed": 2.0}, "planner": {"speed": 3.0, "colour": "red"},
                "other": {"speed": 9.0}}
    path = tmp_path / f"config{suffix}"
    if suffix == ".yaml":
        import yaml

        path.write_text(yaml.safe_dump(sections))
    elif suffix == ".json":
        path.write_text(json.dumps(sections))
    else:
        path.write_text('["/**"]\nloop_rate = 5.0\nspeed = 2.0\n[planner]\nspeed = 3.0\ncolour = "red"\n'
                        '[other]\nspeed = 9.0\n')
    with caplog.at_level(logging.WARNING, logger="aiosugar.config"):
        config = PlannerConfig.from_file(path, "planner")
    assert (config.loop_rate, config.speed) == (5.0, 3.0)
    assert "unknown key 'colour'" in caplog.text


def test_bad_files_are_refused(tmp_path) -> None:
    (tmp_path / "c.ini").write_text("x")
    with pytest.raises(ValueError, match=r"expected \.yaml"):
        ComponentConfig.from_file(tmp_path / "c.ini", "c")
    (tmp_path / "c.json").write_text('{"c": {"loop_rate": 0}}')
    with pytest.raises(ValueError, match="loop_rate"):
        ComponentConfig.from_file(tmp_path / "c.json", "c")
    (tmp_path / "d.json").write_text('{"c": 3}')
    with pytest.raises(ValueError, match="section 'c' must be a mapping"):
        ComponentConfig.from_file(tmp_path / "d.json", "c")


async def test_component_rereads_its_file_on_configure(tmp_path, ros: Bridge) -> None:
    path = tmp_path / "c.json"
    path.write_text(json.dumps({"planner": {"loop_rate": 20.0, "speed": 1.5}}))
    component = BaseComponent("planner", config=PlannerConfig(), config_file=str(path))
    assert component.config.speed == 1.5
    path.write_text(json.dumps({"planner": {"loop_rate": 20.0, "speed": 4.5}}))
    await component.attach(ros)
    assert await component.node.configure()
    assert component.config.speed == 4.5 and isinstance(component.config, PlannerConfig)
