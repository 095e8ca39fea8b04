"""Slow lifecycle hooks, crashes during the bringup, runtime configuration across a respawn."""

import asyncio
import itertools
import os
import signal
import statistics
import time
from pathlib import Path
from typing import Any

import pytest
from aiosugar_interfaces.msg import ComponentStatus

from aiosugar import Action, BaseComponent, BringupError, ComponentConfig, Launcher, actions
from tests._support.waiting import until
from tests.scenarios.faults.lifecycle_components import CrashOnce, Refuses, Slow, Tuned

PLACEMENTS = pytest.mark.parametrize("multiprocessing", [False, True], ids=["in-process", "multiprocess"])
SPAWNS = pytest.mark.parametrize("spawn", ["fork", "exec"])


class Beats:
    """Arrival times of ``name``'s status messages (its heartbeat), seen from the test's node."""

    def __init__(self, ros: Any, name: str) -> None:
        self.node = ros.create_node(f"{name}_beats")
        self.times: list[float] = []
        self.node.subscribe(f"/{name}/status", ComponentStatus, 10,
                            handler=lambda _msg: self.times.append(time.monotonic()))

    def after(self, since: float) -> list[float]:
        return [t for t in self.times if t >= since]

    def max_gap(self, since: float, until_: float) -> float:
        """The longest silence between the first beat after ``since`` and ``until_``."""
        times = [*(t for t in self.times if since <= t <= until_), until_]
        return max(b - a for a, b in itertools.pairwise(times))

    async def period_after(self, since: float, beats: int = 6, timeout: float = 20.0) -> float:
        """The median interval of the first ``beats`` heartbeats after ``since``."""
        await until(lambda: len(self.after(since)) > beats, timeout, f"{beats} heartbeats")
        times = self.after(since)[:beats + 1]
        return statistics.median(b - a for a, b in itertools.pairwise(times))

    async def mean_period_after(self, since: float, beats: int = 5, timeout: float = 20.0) -> float:
        """The mean interval of ``beats`` heartbeats, from the second one after ``since`` (the
        first may be the change's own message)."""
        await until(lambda: len(self.after(since)) > beats + 1, timeout, f"{beats + 2} heartbeats")
        times = self.after(since)[1:beats + 2]
        return (times[-1] - times[0]) / beats


def current(launcher: Launcher, name: str) -> Any:
    """What runs ``name`` now: its (current) process, or the in-process component."""
    return launcher._processes.get(name) or next(c for c in launcher._components if c.node_name == name)


# -- item 6: slow hooks are not hangs ---------------------------------------------------------------


@pytest.mark.slow
@PLACEMENTS
async def test_a_6s_sync_activate_comes_up_under_default_liveness_and_keeps_beating(
        ros, multiprocessing: bool, record) -> None:
    slow = Slow(activate_s=6.0, status_rate=2.0)
    beats = Beats(ros, "slow")
    launcher = Launcher()
    launcher.add_pkg([slow], multiprocessing=multiprocessing)
    launcher.on_process_fail()  # defaults: liveness 5 s
    started = time.monotonic()
    async with launcher:
        seconds = time.monotonic() - started
        host = current(launcher, "slow")
        assert host.lifecycle_state == "active"
        assert launcher._processes.attempts("slow") == 0  # never killed nor respawned
        if multiprocessing:
            assert await launcher.execute(Action(slow.pid)) == host.pid
        # the heartbeat went on through the 6 s hook: no gap near the 5 s liveness deadline
        gap = beats.max_gap(started, time.monotonic())
    assert seconds >= 6.0
    assert gap < 1.5, f"heartbeat gap of {gap:.2f} s during the hook"
    record(True, seconds)


@pytest.mark.slow
async def test_a_30s_sync_configure_comes_up_under_on_process_fail_defaults(record) -> None:
    slow = Slow(configure_s=30.0)
    launcher = Launcher()
    launcher.add_pkg([slow], multiprocessing=True)
    launcher.on_process_fail()
    started = time.monotonic()
    async with launcher:
        seconds = time.monotonic() - started
        assert launcher._processes["slow"].lifecycle_state == "active"
        assert launcher._processes.attempts("slow") == 0
    assert 30.0 <= seconds < 60.0
    record(True, seconds)


# -- item 11: a resilient bringup -------------------------------------------------------------------


@SPAWNS
@pytest.mark.parametrize("hook", ["configure", "activate"])
async def test_a_crash_during_the_first_transition_is_respawned_and_comes_up(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, spawn: str, hook: str, record) -> None:
    monkeypatch.setenv("AIOSUGAR_SPAWN", spawn)
    marker = tmp_path / "crashed"
    # 1 s into the hook (loading a model): a process killed within ~0.1 s of its start, while
    # discovery traffic flows, can leave the launcher's Fast DDS shared-memory port unusable for
    # its respawn (its execute_method replies never arrive); that is not the bringup's to fix
    crasher = CrashOnce("crash_once", str(marker), hook, after_s=1.0)
    launcher = Launcher()
    launcher.add_pkg([crasher], multiprocessing=True)
    launcher.on_process_fail(backoff=0.1)
    started = time.monotonic()
    async with launcher:
        seconds = time.monotonic() - started
        assert marker.exists()  # the first process did crash
        assert launcher._processes["crash_once"].lifecycle_state == "active"
        assert launcher._processes.attempts("crash_once") == 1
        assert await launcher.execute(actions.restart(crasher)) is True  # and it is served as usual
    record(True, seconds)


class Failing:
    """The ways a bringup fails: (component, multiprocessing, on_process_fail kwargs or None,
    activation_timeout, what the message must say)."""

    @staticmethod
    def cases(tmp_path: Path) -> dict[str, tuple[BaseComponent, bool, dict | None, float | None, str]]:
        marker = str(tmp_path / "crashed")
        return {
            "raises in-process": (Refuses(), False, None, None,
                                  "failed to activate (activate raised RuntimeError: the camera is not "
                                  "connected; it is unconfigured)"),
            "raises in its process": (Refuses(), True, {"backoff": 0.05}, None,
                                      "failed to activate (activate raised RuntimeError: the camera is "
                                      "not connected; it is unconfigured)"),
            "crashes without respawn": (CrashOnce("refuses", marker, always=True), True, None, None,
                                        "exited with code 3 during the command"),  # after its pid
            "crashes every time": (CrashOnce("refuses", marker, always=True), True,
                                   {"max_retries": 2, "backoff": 0.05}, None,
                                   "exited with code 3; given up after 2 respawn(s)"),
            "hangs": (Slow("refuses", hang=True), True, {}, 10.0,
                      "not ACTIVE within 10.0 s ('refuses' activating)"),
        }


@pytest.mark.parametrize("case", ["raises in-process", "raises in its process", "crashes without respawn",
                                  "crashes every time", pytest.param("hangs", marks=pytest.mark.slow)])
async def test_a_failed_bringup_raises_one_error_naming_the_component_and_why(
        tmp_path: Path, case: str, record) -> None:
    component, multiprocessing, on_fail, timeout, why = Failing.cases(tmp_path)[case]
    bystander = Slow("bystander")  # comes up, and is shut down again with the rest
    launcher = Launcher(activation_timeout=timeout)
    launcher.add_pkg([component], multiprocessing=multiprocessing)
    launcher.add_pkg([bystander])
    if on_fail is not None:
        launcher.on_process_fail(**on_fail)
    started = time.monotonic()
    with pytest.raises(BringupError) as raised:
        async with launcher:
            pytest.fail("the bringup should have failed")
    seconds = time.monotonic() - started
    message = str(raised.value)
    assert message.startswith("bringup failed: component 'refuses': ") and message.endswith(why), message
    assert "\n" not in message and raised.value.components == ("refuses",)
    assert not launcher._processes._processes and launcher.monitor is None  # all shut down again
    record("error", seconds)


# -- item 7: runtime configuration is kept, and takes effect at once ---------------------------------


async def settings(launcher: Launcher, tuned: Tuned) -> dict[str, Any]:
    return await launcher.execute(Action(tuned.settings), timeout=10)


@pytest.mark.parametrize("how, spawn", [("set_param", "fork"), ("SetParameters", "fork"),
                                        ("reconfigure", "fork"), ("set_param", "exec")])
async def test_runtime_config_is_kept_across_a_respawn(peer, monkeypatch: pytest.MonkeyPatch, how: str,
                                                       spawn: str, record) -> None:
    monkeypatch.setenv("AIOSUGAR_SPAWN", spawn)
    tuned = Tuned()
    launcher = Launcher()
    launcher.add_pkg([tuned], multiprocessing=True)
    launcher.on_process_fail(backoff=0.1)
    new = {"loop_rate": 20.0, "status_rate": 4.0, "run_type": "event"}
    async with launcher:
        if how == "set_param":
            update = actions.update_parameters(tuned, list(new), list(new.values()))
            assert await launcher.execute(update) is True
        elif how == "SetParameters":  # a plain rclpy peer; run_type in capitals
            setter = peer("set_parameters.py", "tuned", "loop_rate=20.0", "status_rate=4.0", "run_type=EVENT")
            await asyncio.to_thread(setter.wait_for_line, "done")
            assert setter.lines[1:] == [
                "loop_rate successful=True reason=", "status_rate successful=True reason=",
                "run_type successful=True reason=", "loop_rate=20.0", "status_rate=4.0", "run_type=event",
                "done"]
        else:
            assert await launcher.execute(actions.reconfigure(tuned, ComponentConfig(**new))) is True
        before = await settings(launcher, tuned)
        assert {key: before[key] for key in new} == new and before["parameters"] == new
        old = launcher._processes["tuned"]
        os.kill(old.pid, signal.SIGKILL)
        await old.exited()
        killed = time.monotonic()
        await until(lambda: launcher._processes["tuned"] is not old
                    and launcher._processes["tuned"].lifecycle_state == "active", 20, "ACTIVE again")
        seconds = time.monotonic() - killed
        after = await settings(launcher, tuned)
        assert after["pid"] != before["pid"]
        assert {key: after[key] for key in new} == new and after["parameters"] == new
        # and a second respawn keeps it too (the new process reported nothing new)
        again = launcher._processes["tuned"]
        os.kill(again.pid, signal.SIGKILL)
        await again.exited()
        await until(lambda: launcher._processes["tuned"] is not again
                    and launcher._processes["tuned"].lifecycle_state == "active", 20, "ACTIVE again")
        third = await settings(launcher, tuned)
        assert {key: third[key] for key in new} == new
    record(True, seconds)


async def set_by_peer(peer: Any, name: str, **values: object) -> list[str]:
    """Set parameters of ``name`` from a plain rclpy peer; what it printed (results, read-backs).
    The peer is started, awaited and stopped off the loop (the heartbeats are timed on it)."""
    setter = await asyncio.to_thread(peer, "set_parameters.py", name,
                                     *(f"{key}={value}" for key, value in values.items()))
    await asyncio.to_thread(setter.wait_for_line, "done")
    await asyncio.to_thread(setter.stop)
    return setter.lines[1:-1]


@PLACEMENTS
async def test_rate_and_run_type_changes_take_effect_at_once(ros, peer, multiprocessing: bool,
                                                             record) -> None:
    tuned = Tuned()
    beats = Beats(ros, "tuned")
    launcher = Launcher()
    launcher.add_pkg([tuned], multiprocessing=multiprocessing)

    async def step_period(since: float, steps: int = 8) -> float:
        times: list[float] = []

        async def enough() -> bool:
            nonlocal times
            times = [t for t in await launcher.execute(Action(tuned.step_times), timeout=10) if t >= since]
            return len(times) > steps

        async with asyncio.timeout(20):
            while not await enough():
                await asyncio.sleep(0.05)
        return statistics.median(b - a for a, b in itertools.pairwise(times))

    async with launcher:
        assert 0.4 < await beats.period_after(time.monotonic(), beats=3) < 0.6  # 2 Hz at launch
        changed = time.monotonic()
        assert await launcher.execute(actions.update_parameter(tuned, "status_rate", 10.0)) is True
        period = await beats.period_after(changed)
        first_beat = beats.after(changed)[0] - changed
        assert 0.07 < period < 0.15, f"heartbeat period {period:.3f} s after status_rate 10 Hz"
        assert first_beat < 0.3  # not the old 0.5 s grid
        assert await set_by_peer(peer, "tuned", status_rate=4.0) == [
            "status_rate successful=True reason=", "status_rate=4.0"]
        period = await beats.mean_period_after(time.monotonic())
        assert 0.2 < period < 0.3, f"heartbeat period {period:.3f} s after status_rate 4 Hz from a peer"

        assert 0.07 < await step_period(time.monotonic()) < 0.15  # 10 Hz at launch
        changed = time.monotonic()
        assert await launcher.execute(actions.update_parameter(tuned, "loop_rate", 50.0)) is True
        assert 0.01 < await step_period(changed) < 0.03

        assert await launcher.execute(actions.update_parameter(tuned, "run_type", "event")) is True
        settled = await settings(launcher, tuned)  # in effect once the change is answered
        assert settled["run_type"] == "event" and settled["parameters"]["run_type"] == "event"
        assert not settled["stepping"]
        assert await set_by_peer(peer, "tuned", run_type="TIMED") == ["run_type successful=True reason=",
                                                                      "run_type=timed"]
        settled = await settings(launcher, tuned)
        assert settled["parameters"]["run_type"] == "timed" and settled["stepping"]
        await step_period(time.monotonic(), steps=3)  # stepping again
    record(True, first_beat)
