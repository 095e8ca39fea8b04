"""``aiosugar inspect RECIPE``, run as a subprocess on recipes written here: the six flows of the
seed in its JSON, the tables and the Mermaid drawing, the ways a recipe names its launcher, bad
input (exit 2, one line) and failing recipes (exit 1, their traceback). No ROS is started: a
recipe counts the rclpy contexts initialised while the command runs."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
TIMEOUT_S = 60

SIX_FLOWS = '''
from std_msgs.msg import Bool

from aiosugar import Action, BaseComponent, Event, Launcher, Topic, actions, component_action

battery = Topic("battery", "Float32")
alarm = Topic("alarm", "Bool")


class Planner(BaseComponent):
    @component_action
    def go_home(self) -> bool:
        return True


planner = Planner("planner")
driver = Planner("driver")


def notify() -> None:
    """A recipe function."""


def docked() -> bool:
    return True


low = Event(battery.msg.data < 10.0, on_change=True, name="low_battery")
polled = Event(docked, check_rate=5.0, name="docked")
silent = Event(battery.silent_for(2.0), name="battery_silent")
any_alarm = Event(alarm, name="any_alarm")

launcher = Launcher(namespace="robot")
launcher.add_pkg(components=[planner], multiprocessing=True, events_actions={
    low: [actions.publish_message(alarm, Bool(data=True)), Action(planner.go_home), Action(notify)],
    polled: [actions.publish_message(alarm, Bool(data=False)), Action(planner.go_home),
             actions.restart(planner)],
    silent: [Action(driver.go_home), actions.shutdown()],
    any_alarm: [actions.update_parameter(planner, "loop_rate", 5.0), Action(planner.stop)],
})
launcher.add_pkg(components=[driver], activate_all_components_on_start=False)
'''


def run_cli(*args: str, cwd: Path | None = None,
            columns: int | None = None) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    if columns is not None:
        env["COLUMNS"] = str(columns)
    return subprocess.run([sys.executable, "-m", "aiosugar", *args], capture_output=True, text=True,
                          env=env, cwd=cwd or ROOT, timeout=TIMEOUT_S)


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text))
    return path


def inspect_json(*args: str, cwd: Path | None = None) -> dict[str, Any]:
    done = run_cli("inspect", *args, "--json", cwd=cwd)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


@pytest.fixture(scope="module")
def six_flows(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write(tmp_path_factory.mktemp("recipes") / "six_flows.py", SIX_FLOWS)


@pytest.fixture(scope="module")
def view(six_flows: Path) -> dict[str, Any]:
    return inspect_json(str(six_flows))


def rows(view: dict[str, Any]) -> dict[tuple[str, int], dict[str, Any]]:
    return {(event["name"], action["index"]): action
            for event in view["events"] for action in event["actions"]}


def test_the_six_flows(view: dict[str, Any]) -> None:
    placed = {key: (a["name"], a["kind"], a["owner"], a["evaluated_by"], a["flow"], a["flow_name"])
              for key, a in rows(view).items()}
    assert placed == {
        ("low_battery", 0): ("publish_message(alarm)", "system", "monitor", "monitor", 1, "topic-monitor"),
        ("low_battery", 1): ("Planner.go_home", "component", "planner", "planner", 2, "topic-component"),
        ("low_battery", 2): ("notify", "recipe", "launcher", "monitor", 3, "topic-launcher"),
        ("docked", 0): ("publish_message(alarm)", "system", "monitor", "monitor", 4, "callable-monitor"),
        ("docked", 1): ("Planner.go_home", "component", "planner", "monitor", 5, "callable-bridge-component"),
        ("docked", 2): ("restart(planner)", "lifecycle", "launcher", "monitor", 6, "callable-launcher"),
        ("battery_silent", 0): ("Planner.go_home", "component", "driver", "driver", 2, "topic-component"),
        ("battery_silent", 1): ("shutdown", "shutdown", "launcher", "monitor", 3, "topic-launcher"),
        ("any_alarm", 0): ("set_params(planner)", "system", "monitor", "monitor", 1, "topic-monitor"),
        ("any_alarm", 1): ("BaseComponent.stop", "lifecycle", "launcher", "monitor", 3, "topic-launcher"),
    }
    assert {f["number"]: f["actions"] for f in view["flows"]} == {1: 2, 2: 2, 3: 3, 4: 1, 5: 1, 6: 1}
    assert [f["name"] for f in view["flows"]] == ["topic-monitor", "topic-component", "topic-launcher",
                                                  "callable-monitor", "callable-bridge-component",
                                                  "callable-launcher"]


def test_the_header_components_and_bridges(view: dict[str, Any], six_flows: Path) -> None:
    assert (view["schema"], view["version"]) == ("aiosugar.inspect", 1)
    assert view["recipe"] == f"{six_flows}:launcher" and view["namespace"] == "/robot"
    assert view["components"] == [
        {"name": "planner", "class": f"{six_flows}:Planner", "process": "own", "activate_on_start": True},
        {"name": "driver", "class": f"{six_flows}:Planner", "process": "launcher",
         "activate_on_start": False}]
    docked = next(event for event in view["events"] if event["name"] == "docked")
    topic = f"/event_bridge/e_{docked['id']}_planner"
    assert view["bridges"] == [{"topic": topic, "ack_topic": f"{topic}/ack", "type": "std_msgs/msg/UInt64",
                                "event_id": docked["id"], "event": "docked", "from": "monitor",
                                "to": "planner", "actions": ["Planner.go_home"]}]
    bridged = [a for a in rows(view).values() if a["bridge_topic"] is not None]
    assert [(a["flow"], a["bridge_topic"]) for a in bridged] == [(5, topic)]
    assert topic in bridged[0]["reason"]


def test_the_events_and_their_triggers(view: dict[str, Any]) -> None:
    events = {event["name"]: event for event in view["events"]}
    assert list(events) == ["low_battery", "docked", "battery_silent", "any_alarm"]  # the recipe's order
    triggers = {name: (e["trigger"]["kind"], e["trigger"]["label"], e["trigger"]["text"])
                for name, e in events.items()}
    assert triggers == {
        "low_battery": ("condition", "topic condition", "battery.msg.data < 10.0"),
        "docked": ("callable", "polled callable", "docked() polled at 5 Hz"),
        "battery_silent": ("deadline", "deadline", "no message on battery for 2 s"),
        "any_alarm": ("on_any", "any message", "every message on alarm"),
    }
    assert events["battery_silent"]["trigger"]["silent_for"] == 2.0
    docked = events["docked"]["trigger"]
    assert (docked["callable"], docked["check_rate"]) == ("docked", 5.0)
    assert events["low_battery"]["topics"] == [{"name": "battery", "type": "std_msgs/msg/Float32",
                                                "data_timeout": 1.0}]
    assert events["docked"]["topics"] == []
    assert events["low_battery"]["on_change"] is True and events["low_battery"]["busy"] == "drop"
    assert {name: e["watched_by"] for name, e in events.items()} == {
        "low_battery": ["monitor", "planner"], "docked": ["monitor"],
        "battery_silent": ["driver", "monitor"], "any_alarm": ["monitor"]}
    for action in rows(view).values():
        assert action["reason"], action


def test_the_tables_name_every_flow(six_flows: Path) -> None:
    done = run_cli("inspect", str(six_flows), columns=200)
    assert done.returncode == 0, done.stderr
    for text in ("Components", "Events", "Routing", "Why", "Bridge topics", "Flows", "low_battery",
                 "topic-monitor", "topic-component", "topic-launcher", "callable-monitor",
                 "callable-bridge-component", "callable-launcher", "/event_bridge/e_"):
        assert text in done.stdout, text


def test_mermaid_draws_each_owner_and_the_bridge(six_flows: Path) -> None:
    done = run_cli("inspect", str(six_flows), "--mermaid")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == "flowchart LR"
    assert 'subgraph main["recipe process"]' in done.stdout
    for owner in ('o_monitor["Monitor"]', 'o_launcher["Launcher"]', 'c_driver["component driver"]',
                  'c_planner["component planner (own process)"]'):
        assert f"subgraph {owner}" in done.stdout
    assert sum(line.strip() == "end" for line in lines) == 5
    assert "battery.msg.data #lt; 10.0" in done.stdout  # escaped for Mermaid
    bridge = next(line.split("[", 1)[0].strip() for line in lines if "/event_bridge/" in line)
    assert any(line.strip().endswith(f'-->|"flow 5"| {bridge}') for line in lines)
    for flow in range(1, 7):
        assert f'-->|"flow {flow}"|' in done.stdout


def test_the_main_block_does_not_run_and_no_ros_is_started(tmp_path: Path) -> None:
    marker = tmp_path / "main_ran"
    recipe = write(tmp_path / "probe.py", f'''
        import atexit, json, sys
        import rclpy
        from rclpy.context import Context

        inits = []
        _init = Context.init

        def spy(self, *args, **kwargs):
            inits.append(1)
            return _init(self, *args, **kwargs)

        Context.init = spy

        def report():
            sys.stderr.write("PROBE " + json.dumps({{"inits": len(inits), "ok": rclpy.ok(),
                                                     "name": __name__}}) + "\\n")

        atexit.register(report)
        print("the recipe prints while it loads")

        from aiosugar import Event, Launcher, Topic, actions

        launcher = Launcher()
        launcher.on(Event(Topic("battery", "Float32")), actions.log("battery"))

        if __name__ == "__main__":
            open({str(marker)!r}, "w").write("ran")
            launcher.bringup()
        ''')
    done = run_cli("inspect", str(recipe), "--json")
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["events"][0]["actions"][0]["flow"] == 3  # stdout is the JSON only
    assert "the recipe prints while it loads" in done.stderr
    probe = json.loads(next(line for line in done.stderr.splitlines() if line.startswith("PROBE "))[6:])
    assert probe == {"inits": 0, "ok": False, "name": "__aiosugar_recipe__"}
    assert not marker.exists()


@pytest.mark.parametrize("form", ["function", "async function", "module", "module function"])
def test_a_recipe_names_its_launcher(tmp_path: Path, form: str) -> None:
    write(tmp_path / "recipes_pkg" / "__init__.py", "")
    write(tmp_path / "recipes_pkg" / "robot.py", '''
        from aiosugar import Event, Launcher, Topic, actions

        battery = Topic("battery", "Float32")


        def make():
            system = Launcher()
            system.on(Event(battery, name="sync_made"), actions.log("made"))
            return system


        async def make_later():
            system = Launcher()
            system.on(Event(lambda: True, name="async_made"), actions.log("made"))
            return system


        launcher = make()
        ''')
    recipe = {"function": str(tmp_path / "recipes_pkg" / "robot.py:make"),
              "async function": str(tmp_path / "recipes_pkg" / "robot.py:make_later"),
              "module": "recipes_pkg.robot",
              "module function": "recipes_pkg.robot:make_later"}[form]
    view = inspect_json(recipe, cwd=tmp_path)
    expected = {"function": ("sync_made", 3), "async function": ("async_made", 6),
                "module": ("sync_made", 3), "module function": ("async_made", 6)}[form]
    (event,) = view["events"]
    assert (event["name"], event["actions"][0]["flow"]) == expected
    assert view["recipe"] == (recipe if ":" in recipe else f"{recipe}:launcher")


BAD_RECIPE = '''
    from aiosugar import Launcher

    main_launcher = Launcher()
    spare = Launcher()
    answer = 42


    def needs(arg):
        return Launcher()


    def not_one():
        return 3
    '''


@pytest.mark.parametrize(("suffix", "message"), [
    ("", "recipe '{path}' has no 'launcher' (close matches: main_launcher, spare)"),
    (":main_launchr", "recipe '{path}' has no 'main_launchr' (close matches: main_launcher, spare)"),
    (":answer", "recipe '{path}': 'answer' (int) is not a Launcher nor a function that returns one"),
    (":needs", "recipe '{path}': 'needs' is called without arguments to build the launcher, but it "
               "requires arg"),
    (":not_one", "recipe '{path}': 'not_one()' returned 3 (int), not a Launcher"),
])
def test_a_missing_launcher_is_one_line_and_exit_2(tmp_path: Path, suffix: str, message: str) -> None:
    recipe = write(tmp_path / "bad.py", BAD_RECIPE)
    done = run_cli("inspect", f"{recipe}{suffix}")
    assert done.returncode == 2, done.stderr
    assert done.stderr.splitlines() == [f"aiosugar: {message.format(path=recipe)}"]
    assert done.stdout == ""


def test_a_recipe_without_launchers_says_so(tmp_path: Path) -> None:
    recipe = write(tmp_path / "empty.py", "value = 1\n")
    done = run_cli("inspect", str(recipe), "--json")
    assert done.returncode == 2
    assert done.stderr.splitlines() == [f"aiosugar: recipe '{recipe}' has no 'launcher' "
                                        "(it defines no Launcher at module level)"]


@pytest.mark.parametrize(("recipe", "message"), [
    ("missing.py", "recipe file 'missing.py' does not exist"),
    ("missing/recipe.py:launcher", "recipe file 'missing/recipe.py' does not exist"),
    ("no_such_pkg.recipe",
     "recipe module 'no_such_pkg.recipe' does not exist (no module named 'no_such_pkg')"),
])
def test_a_missing_recipe_is_one_line_and_exit_2(tmp_path: Path, recipe: str, message: str) -> None:
    done = run_cli("inspect", recipe, cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.splitlines() == [f"aiosugar: {message}"]


def test_json_and_mermaid_together_is_a_usage_error(six_flows: Path) -> None:
    done = run_cli("inspect", str(six_flows), "--json", "--mermaid")
    assert done.returncode == 2
    assert done.stderr.splitlines() == ["aiosugar: --json and --mermaid cannot be combined: choose one"]


def test_a_recipe_that_fails_to_import_shows_its_traceback_and_exits_1(tmp_path: Path) -> None:
    recipe = write(tmp_path / "broken.py", '''
        from aiosugar import Launcher


        def level():
            return 1 / 0


        launcher = Launcher()
        threshold = level()
        ''')
    done = run_cli("inspect", str(recipe), "--json")
    assert done.returncode == 1
    assert done.stdout == ""
    lines = done.stderr.splitlines()
    assert lines[0] == "Traceback (most recent call last):"
    assert f'File "{recipe}", line 10, in <module>' in lines[1]  # the recipe's frames, not the loader's
    assert f'File "{recipe}", line 6, in level' in done.stderr
    assert "importlib" not in done.stderr and "recipes.py" not in done.stderr
    assert lines[-2] == "ZeroDivisionError: division by zero"
    assert lines[-1] == f"aiosugar: recipe '{recipe}' failed to import: ZeroDivisionError: division by zero"


def test_a_recipe_that_does_not_finish_loading_is_interrupted(tmp_path: Path) -> None:
    recipe = write(tmp_path / "starts_at_import.py", '''
        import time

        from aiosugar import Launcher


        def serve_forever():
            try:
                time.sleep(600)  # as a bringup at import would
            except Exception:
                pass


        launcher = Launcher()
        serve_forever()
        ''')
    done = run_cli("inspect", str(recipe), "--timeout", "0.5")
    assert done.returncode == 1
    lines = done.stderr.splitlines()
    assert lines[0] == "Traceback (most recent call last):"
    assert f'File "{recipe}", line 9, in serve_forever' in done.stderr
    assert lines[-1] == (f"aiosugar: recipe '{recipe}' did not load within 0.5 s (interrupted where the "
                         "traceback shows): does it start its system at import? Start it under "
                         "'if __name__ == \"__main__\":'")


@pytest.mark.parametrize("timeout", ["0", "-1", "nan"])
def test_a_timeout_is_a_positive_number(six_flows: Path, timeout: str) -> None:
    done = run_cli("inspect", str(six_flows), "--timeout", timeout)
    assert done.returncode == 2
    assert done.stderr.splitlines()[-1].startswith("aiosugar: --timeout must be a positive number")


def test_a_recipe_that_cannot_be_routed_exits_1(tmp_path: Path) -> None:
    recipe = write(tmp_path / "unrouted.py", '''
        from aiosugar import Action, BaseComponent, Event, Launcher, Topic, component_action


        class Worker(BaseComponent):
            @component_action
            def work(self) -> None:
                pass


        stray = Worker("stray")
        launcher = Launcher()
        launcher.on(Event(Topic("battery", "Float32"), name="tick"), Action(stray.work))
        ''')
    done = run_cli("inspect", str(recipe))
    assert done.returncode == 1
    assert done.stderr.splitlines() == [
        f"aiosugar: recipe '{recipe}:launcher' cannot be routed: event 'tick': action 'Worker.work' belongs "
        "to component 'stray', which is not in the recipe (known: none)"]


def test_the_example_recipe(tmp_path: Path) -> None:
    view = inspect_json(str(ROOT / "examples" / "low_battery.py"))
    (event,) = view["events"]
    assert event["name"] == "low_battery" and event["trigger"]["text"] == "battery.msg.data < 10.0"
    assert [(a["name"], a["owner"], a["flow"]) for a in event["actions"]] == [("notify", "launcher", 3)]


def test_the_console_script_and_the_package_import() -> None:
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts == {"aiosugar": "aiosugar._cli.app:main"}
    code = ("import sys, aiosugar, aiosugar.routing, aiosugar.actions; aiosugar.Launcher; "
            "print(sorted(m for m in sys.modules if m.startswith('aiosugar._cli')))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=TIMEOUT_S,
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"  # ``import aiosugar`` never loads the command line


def test_help_and_version() -> None:
    done = run_cli("--help", columns=120)
    assert done.returncode == 0 and "inspect" in done.stdout
    done = run_cli("--version")
    assert (done.returncode, done.stdout.strip()) == (0, "aiosugar 0.1.0")


def test_compound_conditions_read_as_a_recipe_writes_them() -> None:
    from aiosugar import Topic
    from aiosugar._launch.inspection import condition_text

    level, docked, mode = Topic("level", "Float32"), Topic("docked", "Bool"), Topic("mode", "String")
    condition = ((level.msg.data > 1) & (~docked.msg.data | mode.msg.data.contains("x"))
                 & ~(level.msg.data < 0))
    assert condition_text(condition) == ('(level.msg.data > 1) & ((docked.msg.data == False) | '
                                         'mode.msg.data.contains("x")) & ~(level.msg.data < 0)')
    either = level.msg.data.is_in([1.0, 2.0]) | docked
    assert condition_text(either) == "level.msg.data.is_in([1.0, 2.0]) | docked"
