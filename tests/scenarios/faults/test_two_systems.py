"""Two systems in one ROS domain never answer for each other.

A second launcher whose nodes have the names of a running one refuses to start, naming them;
with namespaces of their own both run, each answered by its own processes; and a forged peer
posing as a component of a running launcher (same node name, a healthy heartbeat on its status
topic, its ``execute_method`` served) neither keeps a stopped process alive nor answers the
launcher's ``execute``: liveness, ``execute`` and ``wait_for`` go over the private pipes of the
process instance the launcher spawned.
"""

import asyncio
import os
import signal
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from aiosugar import Action, BaseComponent, ComponentConfig, Event, Launcher, Topic, actions, component_action
from aiosugar._procs.supervision import SPAWN_ENV
from aiosugar.errors import NameConflictError
from tests._support.waiting import until

#: every scenario here starts two systems (a recipe process beside this one): seconds each
pytestmark = pytest.mark.slow

SPAWNS = ["fork", "exec"]
PLACEMENTS = ["in-process", "multiprocess"]
LEVEL = Topic("level", "Float32")

#: a recipe run as a process of its own: ``system.py NAMESPACE``; prints ``ready pid=P
#: answered=A`` once up (A: the pid its component's execute answered with), or ``refused ...``
RECIPE = textwrap.dedent("""
    import asyncio, signal, sys

    from aiosugar import Action, Launcher
    from aiosugar.errors import NameConflictError
    from tests.scenarios.faults.test_two_systems import Named


    async def main(namespace: str) -> int:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for signum in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(signum, stop.set)
        component = Named()
        launcher = Launcher(namespace=namespace)
        launcher.add_pkg([component], multiprocessing=True)
        try:
            async with launcher:
                answered = await launcher.execute(Action(component.pid))
                print(f"ready pid={launcher._processes['victim'].pid} answered={answered}", flush=True)
                await stop.wait()
        except NameConflictError as exc:
            print(f"refused names={','.join(exc.names)} {exc}", flush=True)
            return 3
        return 0


    if __name__ == "__main__":
        sys.exit(asyncio.run(main(sys.argv[1] if len(sys.argv) > 1 else "")))
""")


class Named(BaseComponent):
    """A component that says which process it runs in (module level: processes import it)."""

    def __init__(self, name: str = "victim", **config: object) -> None:
        super().__init__(name, config=ComponentConfig(run_type="event", **config))

    @component_action
    def pid(self) -> int:
        return os.getpid()

    @component_action
    async def on_value(self, value: float) -> int:
        return os.getpid()


@pytest.fixture(params=SPAWNS)
def spawn(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    monkeypatch.setenv(SPAWN_ENV, request.param)
    return str(request.param)


#: the repository root: the recipe imports its component classes from this module
ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture
def recipe(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    path = tmp_path / "system.py"
    path.write_text(RECIPE)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    yield path


def start_system(recipe: Path, namespace: str, expect: str = "ready") -> tuple[Any, str]:
    """The recipe's process and its ``expect`` line. The recipe imports ``Named`` from this
    module, so the harness (which claims a ROS domain when imported) is imported here only."""
    from tests.conftest import Peer

    system = Peer(str(recipe), namespace)
    try:
        return system, system.wait_for_line(expect, timeout=60)
    except (TimeoutError, RuntimeError) as exc:
        system.stop()
        raise AssertionError(f"the recipe printed no '{expect}' line ({exc}): {system.lines}") from None
    except BaseException:
        system.stop()
        raise


def pid_fields(line: str) -> dict[str, int]:
    return {key: int(value) for key, value in (field.split("=") for field in line.split()[1:])}


async def test_a_second_system_with_the_same_names_refuses_at_bringup(spawn: str, recipe: Path,
                                                                     record) -> None:
    """Both recipe processes: the second says which names are taken and how to avoid it."""
    first, line = await asyncio.to_thread(start_system, recipe, "")
    try:
        fields = pid_fields(line)
        assert fields["answered"] == fields["pid"]
        started = time.monotonic()
        second, refusal = await asyncio.to_thread(start_system, recipe, "", "refused")
        refused = time.monotonic() - started
        try:
            assert refusal.startswith("refused names=/victim,/monitor ")
            assert "Launcher(namespace=" in refusal and "/victim" in refusal
            assert await asyncio.to_thread(second.proc.wait, 30) == 3
        finally:
            second.stop()
        assert first.proc.poll() is None  # the first one serves on
    finally:
        assert await asyncio.to_thread(first.stop) == 0
    record(True, refused)


@pytest.mark.parametrize("placement", PLACEMENTS)
async def test_a_launcher_refuses_names_a_running_system_has(recipe: Path, placement: str, record) -> None:
    """In this process too, whichever placement: ``NameConflictError`` with the names before
    any component is started (no process of its own left, the first system untouched)."""
    first, _ = await asyncio.to_thread(start_system, recipe, "")
    try:
        launcher = Launcher()
        launcher.add_pkg([Named()], multiprocessing=placement == "multiprocess")
        started = time.monotonic()
        with pytest.raises(NameConflictError, match="Launcher\\(namespace=") as refused:
            async with launcher:
                pass
        refusal = time.monotonic() - started
        assert refused.value.names == ["/victim", "/monitor"]
        assert launcher.monitor is None and not list(launcher._processes)
        assert first.proc.poll() is None
    finally:
        assert await asyncio.to_thread(first.stop) == 0
    record(True, refusal)


@pytest.mark.parametrize(("spawn_mode", "placement"), [("fork", "multiprocess"), ("exec", "multiprocess"),
                                                      ("fork", "in-process")])
async def test_with_namespaces_of_their_own_each_is_answered_by_its_own_processes(
        spawn_mode: str, recipe: Path, placement: str, peer, record, monkeypatch: pytest.MonkeyPatch) -> None:
    """(The spawn mode matters to component processes only: in-process runs once.)"""
    monkeypatch.setenv(SPAWN_ENV, spawn_mode)
    other, line = await asyncio.to_thread(start_system, recipe, "b")
    try:
        fields = pid_fields(line)
        assert fields["answered"] == fields["pid"]  # the other system's own process answered it
        component = Named()
        low = Event(LEVEL.msg.data < 10.0, name="low")
        launcher = Launcher(namespace="a")
        launcher.add_pkg([component], multiprocessing=placement == "multiprocess",
                         events_actions={low: Action(component.on_value, args=(LEVEL.msg.data,))})
        started = time.monotonic()
        async with launcher:
            up = time.monotonic() - started
            own = launcher._processes["victim"].pid if placement == "multiprocess" else os.getpid()
            for _ in range(5):
                assert await launcher.execute(Action(component.pid), timeout=20) == own
            level = await asyncio.to_thread(peer, "level.py", "/a/level", "3.0")
            assert (await launcher.wait_for(low, 30, owner="victim")).results == [own]
            level.stop()
        assert other.proc.poll() is None
    finally:
        assert await asyncio.to_thread(other.stop) == 0
    record(True, up)


async def test_a_forged_peer_neither_keeps_a_stopped_process_alive_nor_answers_execute(
        spawn: str, peer, record) -> None:
    deadline = 2.0
    component = Named(status_rate=2.0)
    launcher = Launcher()
    launcher.add_pkg([component], multiprocessing=True)
    launcher.on_process_fail(max_retries=2, backoff=0.1, liveness_timeout=deadline)
    async with launcher:
        # /victim: the same name, after the bringup (started off the loop: liveness runs on it)
        forger = await asyncio.to_thread(peer, "forger.py", "victim")
        old = launcher._processes["victim"]
        for _ in range(5):  # the forger's service is matched too, and never answers for it
            assert await launcher.execute(Action(component.pid), timeout=20) == old.pid
        # a system action calling its method from the Monitor: over the pipe too (the forger's -1 not)
        assert await launcher.execute(actions.update_parameter(component, "loop_rate", 20.0)) is True
        os.kill(old.pid, signal.SIGSTOP)
        stopped = time.monotonic()
        try:
            # the forger publishes a healthy heartbeat on /victim/status all along
            await asyncio.wait_for(old.exited(), deadline + 10)
        finally:
            if old.returncode is None:
                os.kill(old.pid, signal.SIGCONT)
        detection = time.monotonic() - stopped
        await until(lambda: launcher._processes["victim"] is not old
                    and launcher._processes["victim"].lifecycle_state == "active", 20, "respawned")
        new = launcher._processes["victim"]
        assert await launcher.execute(Action(component.pid), timeout=20) == new.pid
        forger.stop()
    assert detection <= deadline + 0.5, f"liveness took {detection:.2f} s (deadline {deadline} s)"
    record(True, detection)

