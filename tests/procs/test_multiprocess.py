"""Component processes: refusals before anything is spawned, ExecuteMethod bad input, Ctrl-C."""

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from aiosugar import Action, BaseComponent, Event, Launcher, Topic, component_action
from aiosugar._procs import shm as _shm
from aiosugar._procs.fork_client import ForkServer
from aiosugar._procs.fork_server import TEMPLATE_NAME
from aiosugar._procs.supervision import SPAWN_ENV
from tests._support.processes import descendants, process_name
from tests.scenarios.flows.test_flows import Worker

RECIPES = Path(__file__).parents[1] / "_support" / "recipes"
LEVEL = Topic("level", "Float32")


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


class Probe(BaseComponent):
    """Tells what its process sees."""

    @component_action
    def surroundings(self) -> dict[str, object]:
        return {"mark": os.environ.get("AIOSUGAR_TEST_MARK"), "cwd": os.getcwd(), "pid": os.getpid(),
                "parent": os.getppid()}


class Holder(BaseComponent):
    def __init__(self, name: str, lock: object) -> None:
        super().__init__(name)
        self.lock = lock


async def test_unserialisable_input_is_refused_before_anything_is_spawned() -> None:
    before = descendants(os.getpid())
    worker = Worker()
    launcher = Launcher()
    low = Event(LEVEL.msg.data < 1.0, name="low")
    launcher.add_pkg([worker], multiprocessing=True,
                     events_actions={low: Action(worker.on_value, args=(threading.Lock(),))})
    with pytest.raises(ValueError, match=r"event 'low': action '.*on_value' runs in the process of "
                                         r"component 'worker', but its argument .* is not serialisable"):
        async with launcher:
            pass
    held = Launcher()
    held.add_pkg([Holder("holder", threading.Lock())], multiprocessing=True)
    with pytest.raises(ValueError, match="component 'holder' cannot be sent to its process"):
        async with held:
            pass
    stranger = Worker("stranger")
    unknown = Launcher()
    unknown.add_pkg([worker], multiprocessing=True,
                    events_actions={low: Action(stranger.on_value, args=(1.0,))})
    with pytest.raises(ValueError, match="belongs to component 'stranger', which is not in the recipe"):
        async with unknown:
            pass
    with pytest.raises(ValueError, match="two components are named 'worker'"):
        Launcher().add_pkg([worker, Worker()], multiprocessing=True)
    with pytest.raises(TypeError, match="is a component action; it cannot be a condition"):
        Event(worker.seen)
    assert descendants(os.getpid()) == before


@pytest.mark.parametrize("spawn", ["fork", "exec"])
async def test_a_component_process_gets_the_launchers_environment_and_directory_at_spawn(
        spawn: str, monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv(SPAWN_ENV, spawn)
    probe = Probe("probe")
    launcher = Launcher()
    launcher.add_pkg([probe], multiprocessing=True)
    monkeypatch.setenv("AIOSUGAR_TEST_MARK", "set after the recipe was written")
    monkeypatch.chdir(tmp_path)
    async with launcher:
        seen = await launcher.execute(Action(probe.surroundings))
        parent = process_name(seen["parent"])
        below = descendants(os.getpid())
    assert seen["mark"] == "set after the recipe was written" and seen["cwd"] == str(tmp_path)
    if spawn == "exec":
        assert seen["parent"] == os.getpid()
    else:  # forked by the fork server, the launcher's child, which ends with the launcher
        assert parent == TEMPLATE_NAME and {seen["parent"], seen["pid"]} <= below
        assert not descendants(os.getpid())


async def test_forked_processes_are_named_after_their_component() -> None:
    probe = Probe("a_long_component_name")
    launcher = Launcher()
    launcher.add_pkg([probe], multiprocessing=True)
    async with launcher:
        pid = (await launcher.execute(Action(probe.surroundings)))["pid"]
        assert process_name(pid) == "a_long_componen"  # the kernel keeps 15 characters


async def test_a_fork_server_that_cannot_import_its_preload_fails_spawns_clearly() -> None:
    server = ForkServer(("aiosugar_no_such_module",))
    try:
        with pytest.raises(RuntimeError, match="fork server could not start: ModuleNotFoundError"):
            await server.spawn("x")
    finally:
        await server.aclose()
    assert not descendants(os.getpid())


def interrupt_bringup(spawn: str, meanwhile: Callable[[set[str]], None] | None = None) -> set[str]:
    """Run ``hanging_bringup.py 3``, SIGINT it once its three component processes hang in
    configure (after ``meanwhile(their files)``, if given), check that it and they end cleanly;
    the Fast DDS files they used."""
    recipe = subprocess.Popen([sys.executable, str(RECIPES / "hanging_bringup.py"), "3"],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                              env={**os.environ, SPAWN_ENV: spawn})
    try:
        seen: list[str] = []
        deadline = time.monotonic() + 60
        assert recipe.stdout is not None
        while sum(line.startswith("[hang_") and "configuring" in line for line in seen) < 3:
            assert time.monotonic() < deadline, f"components did not start configuring: {seen}"
            line = recipe.stdout.readline()
            assert line, f"the recipe exited early ({recipe.wait()}): {seen}"
            seen.append(line)
        spawned = descendants(recipe.pid)
        assert len(spawned) == (4 if spawn == "fork" else 3)  # the fork server, if any, and three
        ours = set().union(*(_shm.files_of(pid) for pid in (recipe.pid, *spawned)))
        assert ours  # Fast DDS segments and ports
        if meanwhile is not None:
            meanwhile(ours)
        recipe.send_signal(signal.SIGINT)
        assert recipe.wait(30) == 0
        rest = recipe.stdout.read()
    finally:
        if recipe.poll() is None:
            recipe.kill()
            recipe.wait()
    assert "[hang_0] configuring hang_0\n" in seen or "[hang_0] configuring hang_0\n" in rest
    deadline = time.monotonic() + 10
    while any(alive(pid) for pid in spawned) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(alive(pid) for pid in spawned)
    return ours


@pytest.mark.parametrize("spawn", ["fork", "exec"])
def test_ctrl_c_during_bringup_leaves_no_process_and_no_shared_memory(spawn: str) -> None:
    ours = interrupt_bringup(spawn)
    assert _shm.orphans(ours) == set()  # gone, or port files other live participants still use


@pytest.mark.parametrize("spawn", ["fork", "exec"])
def test_ports_a_killed_peer_left_counted_are_removed_when_the_launcher_ends(spawn: str, peer) -> None:
    """Fast DDS counts a port file's users and only its last user removes it: a participant
    SIGKILLed while it used the launcher's ports never gives its count back, so the launcher
    sweeps, once closed, what it and its children used that nobody uses."""
    def kill_a_peer_that_talked_to_them(ours: set[str]) -> None:
        intruder = peer("level.py", "stuck_ports_level", "1.0")
        ports = {path for path in ours if "fastrtps_port" in path}
        deadline = time.monotonic() + 30
        while not (shared := _shm.files_of(intruder.proc.pid) & ports):
            assert time.monotonic() < deadline, "the peer never opened a port of the launcher's"
            time.sleep(0.05)
        files = _shm.files_of(intruder.proc.pid)
        intruder.proc.kill()
        intruder.proc.wait()
        _shm.remove_segments_of_dead(files)  # its own segment: ours to remove, it was ours to kill
        assert shared

    ours = interrupt_bringup(spawn, kill_a_peer_that_talked_to_them)
    assert _shm.orphans(ours) == set()
