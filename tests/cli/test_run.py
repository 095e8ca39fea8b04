"""``aiosugar run RECIPE``, run as a subprocess on recipe files written here whose component
classes are defined in the recipe itself, one component in the launcher's process and one in a
process of its own, in both spawn modes (``AIOSUGAR_SPAWN``): the progress lines, SIGINT and
SIGTERM (exit 0, no process left, checked by PID), ``--log-level`` in both processes, a failing
bringup (exit 1 and its reason in one line) in either placement, a signal during the bringup, a
recipe that fails to import (its traceback, exit 1), a bad log level (exit 2)."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from aiosugar._procs import shm
from tests._support.processes import descendants

ROOT = Path(__file__).resolve().parents[2]
TIMEOUT_S = 90.0

RECIPE = '''
import asyncio
import logging

import attrs

from aiosugar import BaseComponent, ComponentConfig, Launcher, component_action

log = logging.getLogger("aiosugar.component")


@attrs.define(kw_only=True)
class SpeakerConfig(ComponentConfig):
    greeting: str = "hello"
    fail: bool = False
    hang: bool = False


class Speaker(BaseComponent):
    """Logs one line at every level when it activates; fails or hangs its configure if told."""

    def __init__(self, name: str, **config) -> None:
        super().__init__(name, config=SpeakerConfig(run_type="event", **config))

    async def custom_on_configure(self) -> None:
        if self.config.fail:
            raise RuntimeError(f"{self.node_name} refuses to configure")
        if self.config.hang:
            await asyncio.sleep(3600)

    def custom_on_activate(self) -> None:
        for level in ("debug", "info", "warning"):
            log.log(logging.getLevelName(level.upper()), "%s says %s", self.node_name, level)

    @component_action
    def greet(self) -> str:
        return self.config.greeting


launcher = Launcher(namespace="runcli", activation_timeout=30)
launcher.add_pkg([Speaker("here", **HERE)])
launcher.add_pkg([Speaker("there", **THERE)], multiprocessing=True)

if __name__ == "__main__":
    raise SystemExit("the __main__ block must not run under aiosugar run")
'''

pytestmark = [pytest.mark.processes, pytest.mark.slow]


def write_recipe(directory: Path, here: dict | None = None, there: dict | None = None) -> Path:
    path = directory / "speakers.py"
    path.write_text(RECIPE.replace("**HERE", f"**{here or {}!r}").replace("**THERE", f"**{there or {}!r}"))
    return path


class Run:
    """``python -m aiosugar run`` in a process of its own, read line by line, ended by PID."""

    def __init__(self, recipe: Path, *args: str, spawn: str = "fork") -> None:
        env = {**os.environ, "PYTHONPATH": str(ROOT), "AIOSUGAR_SPAWN": spawn, "COLUMNS": "200"}
        env.pop("AIOSUGAR_LOG_LEVEL", None)
        self.proc = subprocess.Popen([sys.executable, "-m", "aiosugar", "run", recipe.name, *args],
                                     cwd=recipe.parent, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, bufsize=0)
        self.out = b""
        self.files: set[str] = set()

    def wait_for(self, text: str, timeout: float = TIMEOUT_S) -> None:
        """Block until stdout shows ``text`` (the deadline raises, with what came)."""
        assert self.proc.stdout is not None
        fd = self.proc.stdout.fileno()
        deadline = time.monotonic() + timeout
        while text.encode() not in self.out:
            self.files |= shm.files_of(self.proc.pid)
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not select.select([fd], [], [], remaining)[0]:
                raise TimeoutError(f"no {text!r} within {timeout} s:\n{self.out.decode()}")
            chunk = os.read(fd, 65536)
            if not chunk:
                raise RuntimeError(f"exited ({self.proc.wait()}) before {text!r}:\n{self.out.decode()}\n"
                                   f"{self.proc.stderr.read().decode()}")
            self.out += chunk

    def finish(self) -> tuple[int, str, str]:
        """Its exit code, stdout and stderr once it ends (within the deadline)."""
        out, err = self.proc.communicate(timeout=TIMEOUT_S)
        return self.proc.returncode, (self.out + out).decode(), err.decode()

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        for stream in (self.proc.stdout, self.proc.stderr):
            if stream is not None:
                stream.close()
        shm.remove_orphans(self.files)


def gone(pids: set[int], timeout: float = 10.0) -> set[int]:
    """Those of ``pids`` still running after ``timeout`` s (a zombie counts as ended)."""
    deadline = time.monotonic() + timeout
    while True:
        alive = {pid for pid in pids if _state(pid) not in ("", "Z")}
        if not alive or time.monotonic() > deadline:
            return alive
        time.sleep(0.1)


def _state(pid: int) -> str:
    """``pid``'s state letter in ``/proc/PID/stat`` ("" when it is not there)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, IndexError):
        return ""


def states_of(out: str, name: str) -> list[str]:
    """The states the progress lines show for component ``name``, in order."""
    found = []
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 4 and parts[1] == "s" and parts[2] == name:
            found.append(parts[3])
    return found


@pytest.mark.parametrize(("spawn", "signum"), [("fork", signal.SIGINT), ("exec", signal.SIGTERM),
                                               ("fork", signal.SIGTERM), ("exec", signal.SIGINT)])
def test_run_shows_progress_and_a_signal_ends_every_process(tmp_path: Path, spawn: str, signum: int) -> None:
    level = "warn" if signum == signal.SIGINT else "debug"
    run = Run(write_recipe(tmp_path), "--log-level", level, spawn=spawn)
    try:
        run.wait_for("Ctrl-C or SIGTERM stops it\n")
        below = descendants(run.proc.pid)
        assert below, "no component process"
        run.files |= shm.files_of(run.proc.pid)
        run.proc.send_signal(signum)
        code, out, err = run.finish()
        assert code == 0, f"{code}\n{out}\n{err}"
        assert not gone(below), f"left running: {gone(below, 0)}"
    finally:
        run.close()
    lines = out.splitlines()
    assert lines[0] == "bringing up speakers.py:launcher: 2 component(s), 1 in processes of their own"
    for name in ("here", "there"):  # the placements: this process, one of its own
        states = states_of(out, name)
        up = states[:states.index("active") + 1]
        expected = ["unconfigured", "configuring", "inactive", "activating", "active"]
        assert up == (["spawning", *expected] if name == "there" else expected), out
        assert states[-1] == ("exited" if name == "there" else "finalized"), out
    assert "there  unconfigured    spawned, pid " in out
    assert "here   unconfigured    created in the launcher's process" in out
    assert "here   inactive        configured" in out
    up_line = next(line for line in lines if line.startswith("up in "))
    assert up_line.endswith("2 component(s) (here active, there active); Ctrl-C or SIGTERM stops it")
    assert lines[-1].startswith("down after ")
    # the level, in the launcher's process and in the component's
    assert "here says warning" in err and "[there] WARNING aiosugar.component: there says warning" in err
    if level == "debug":
        assert "here says debug" in err and "[there] DEBUG aiosugar.component: there says debug" in err
        assert f"INFO aiosugar.launcher: {signal.Signals(signum).name}: shutting down" in err
    else:
        assert "says info" not in err and "INFO" not in err, err


@pytest.mark.parametrize("placement", ["here", "there"])
def test_a_failing_bringup_exits_1_with_its_reason(tmp_path: Path, placement: str) -> None:
    config = {placement: {"fail": True}}
    run = Run(write_recipe(tmp_path, config.get("here"), config.get("there")))
    try:
        code, out, err = run.finish()
    finally:
        run.close()
    assert code == 1, f"{out}\n{err}"
    last = err.strip().splitlines()[-1]
    assert last == (f"aiosugar: bringup failed: component '{placement}': failed to activate (configure "
                    f"raised RuntimeError: {placement} refuses to configure; it is unconfigured)"), err
    assert "Traceback" not in err.split("\naiosugar: ")[-1]
    assert "up in " not in out


@pytest.mark.parametrize("placement", ["here", "there"])
def test_a_signal_during_the_bringup_ends_it_cleanly(tmp_path: Path, placement: str) -> None:
    config = {placement: {"hang": True}}
    run = Run(write_recipe(tmp_path, config.get("here"), config.get("there")))
    try:
        run.wait_for(f"{placement}   configuring" if placement == "here" else f"{placement}  configuring")
        below = descendants(run.proc.pid)
        run.proc.send_signal(signal.SIGINT)
        code, out, err = run.finish()
        assert code == 0, f"{code}\n{out}\n{err}"
        assert not gone(below), f"left running: {gone(below, 0)}"
    finally:
        run.close()
    assert "up in " not in out and "SIGINT: shutting down" in err


def test_a_recipe_that_fails_to_import_shows_its_traceback(tmp_path: Path) -> None:
    recipe = tmp_path / "broken.py"
    recipe.write_text(textwrap.dedent('''
        from aiosugar import Launcher

        def build():
            return 1 / 0

        launcher = build()
    '''))
    done = subprocess.run([sys.executable, "-m", "aiosugar", "run", recipe.name], cwd=tmp_path,
                          capture_output=True, text=True, timeout=TIMEOUT_S,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert done.returncode == 1, done.stderr
    assert done.stderr.startswith("Traceback (most recent call last):\n")
    assert 'broken.py", line 7, in <module>' in done.stderr and "return 1 / 0" in done.stderr
    assert done.stderr.strip().splitlines()[-1] == (
        "aiosugar: recipe 'broken.py' failed to import: ZeroDivisionError: division by zero")
    assert done.stdout == ""


def test_bad_input_exits_2_in_one_line(tmp_path: Path) -> None:
    recipe = write_recipe(tmp_path)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for args, line in [
        (["--log-level", "wrn"], "aiosugar: unknown log level 'wrn' (close matches: warn, warning)"),
        (["--timeout", "0"], "aiosugar: --timeout must be a positive number of seconds, not 0"),
    ]:
        done = subprocess.run([sys.executable, "-m", "aiosugar", "run", recipe.name, *args], cwd=tmp_path,
                              capture_output=True, text=True, timeout=TIMEOUT_S, env=env)
        assert (done.returncode, done.stderr.strip()) == (2, line)
    done = subprocess.run([sys.executable, "-m", "aiosugar", "run", "nowhere.py"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=TIMEOUT_S, env=env)
    assert (done.returncode, done.stderr.strip()) == (2, "aiosugar: recipe file 'nowhere.py' does not exist")
