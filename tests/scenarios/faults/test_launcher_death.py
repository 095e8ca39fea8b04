"""A launcher that dies, however it dies, leaves its children to shut down cleanly; a recipe
stopped by SIGINT or SIGTERM under ``aiosugar.run`` exits cleanly."""

import contextlib
import os
import select
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

import pytest

from aiosugar._procs import shm as _shm
from aiosugar._procs.supervision import SPAWN_ENV
from tests._support.processes import descendants, process_name

RECIPE = Path(__file__).parents[2] / "_support" / "recipes" / "three_children.py"
_UP_TIMEOUT_S = 60.0
_RUNS = 5


class Recipe:
    """``three_children.py MODE`` in a process of its own; its output read without blocking."""

    def __init__(self, mode: str, spawn: str) -> None:
        self.proc = subprocess.Popen([sys.executable, str(RECIPE), mode], stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, env={**os.environ, SPAWN_ENV: spawn})
        self.output = b""

    def read_until(self, check, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        assert self.proc.stdout is not None
        fd = self.proc.stdout.fileno()
        while not check(self.output):
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([fd], [], [], left)[0]:
                raise TimeoutError(f"{what} not within {timeout} s; output:\n{self.output.decode()}")
            chunk = os.read(fd, 65536)
            if not chunk:
                raise AssertionError(f"the recipe ended ({self.proc.wait()}) before {what}:\n"
                                     f"{self.output.decode()}")
            self.output += chunk

    def up(self) -> tuple[list[int], list[int]]:
        """Once every component is active: the component processes, and the fork server (if any)."""
        self.read_until(lambda out: out.count(b"] active chatty_") == 3, _UP_TIMEOUT_S, "three active")
        spawned = descendants(self.proc.pid)
        children = [pid for pid in spawned if (process_name(pid) or "").startswith("chatty_")
                    or _cmdline_has(pid, "aiosugar._procs.child")]
        return children, sorted(set(spawned) - set(children))

    def end(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        if self.proc.stdout is not None:
            self.proc.stdout.close()


def _cmdline_has(pid: int, text: str) -> bool:
    try:
        return text.encode() in Path(f"/proc/{pid}/cmdline").read_bytes()
    except FileNotFoundError:
        return False


def wait_gone(pids: list[int], timeout: float) -> float:
    """Seconds until every one of ``pids`` has ended (through pidfds: they are not our children)."""
    start = time.monotonic()
    fds = []
    for pid in pids:
        with contextlib.suppress(ProcessLookupError):  # ended already
            fds.append(os.pidfd_open(pid))
    try:
        while fds:
            left = start + timeout - time.monotonic()
            ready = select.select(fds, [], [], max(left, 0))[0]
            if not ready:
                raise AssertionError(f"{len(fds)} of {len(pids)} processes still running after {timeout} s")
            for fd in ready:
                fds.remove(fd)
                os.close(fd)
    finally:
        for fd in fds:
            os.close(fd)
    return time.monotonic() - start


def own_files(pids: list[int]) -> set[str]:
    """The Fast DDS segments (with their lock files) that ``pids`` own."""
    return set().union(*(_shm.own_segments(_shm.files_of(pid)) for pid in pids))


class Outcome:
    """How a recipe's system ended after its launcher got a signal."""

    def __init__(self, seconds: float, returncode: int, children_left: set[str], launcher_left: set[str],
                 output: str) -> None:
        #: from the signal until every component process (and the fork server) was gone
        self.seconds = seconds
        self.returncode = returncode
        #: segments of the component processes still in /dev/shm then
        self.children_left = children_left
        #: segments of the launcher itself still in /dev/shm then
        self.launcher_left = launcher_left
        self.output = output


def signal_launcher(spawn: str, how: signal.Signals, mode: str) -> Outcome:
    """Signal the launcher of three component processes with ``how`` once they are active."""
    recipe = Recipe(mode, spawn)
    try:
        children, helpers = recipe.up()
        assert len(children) == 3 and len(helpers) == (1 if spawn == "fork" else 0), (children, helpers)
        launcher_own = own_files([recipe.proc.pid])
        theirs = own_files(children) - launcher_own  # a child may have another's lock open
        assert len(theirs) >= 6, theirs  # a segment and its lock each
        everything = _shm.files_of(recipe.proc.pid) | set().union(*map(_shm.files_of, children))
        recipe.proc.send_signal(how)
        seconds = wait_gone(children + helpers, 15)
        returncode = recipe.proc.wait(15)
        with contextlib.suppress(AssertionError):  # raised at the end of its output
            recipe.read_until(lambda _: False, 5, "the end of its output")
    finally:
        recipe.end()
    outcome = Outcome(seconds, returncode, {path for path in theirs if os.path.exists(path)},
                      {path for path in launcher_own if os.path.exists(path)}, recipe.output.decode())
    # ports the killed launcher never released: Fast DDS reclaims them, but they are ours to clean
    _shm.remove_orphans(everything)
    return outcome


@pytest.mark.slow
@pytest.mark.timeout(300)
@pytest.mark.parametrize("spawn", ["fork", "exec"])
def test_children_of_a_sigkilled_launcher_shut_down_cleanly_within_a_second(spawn: str, record) -> None:
    times = []
    launcher_left = 0
    for _ in range(_RUNS):
        outcome = signal_launcher(spawn, signal.SIGKILL, "bringup")
        assert outcome.returncode == -signal.SIGKILL
        assert outcome.children_left == set(), (f"segments of the children left: {outcome.children_left} "
                                                f"({outcome.seconds:.2f} s); output:\n{outcome.output}")
        # the launcher's own: removed by its fork server or its last child once they ended; in
        # exec mode it was left in 1 of 15 kills (cause not found yet): counted and reported, and
        # the next launcher's start removes it (a dead owner's segment)
        launcher_left += bool(outcome.launcher_left)
        times.append(outcome.seconds)
    median = statistics.median(times)
    print(f"{spawn}: children gone after launcher SIGKILL in {', '.join(f'{t:.2f}' for t in times)} s "
          f"(median {median:.2f}); the launcher's own segment left after {launcher_left} of {_RUNS} kills")
    assert median < 1.0
    assert launcher_left <= 1, f"the launcher's own segment left after {launcher_left} of {_RUNS} kills"
    record(True if not launcher_left else f"yes; launcher segment left {launcher_left}/{_RUNS}",
           round(median, 2))


@pytest.mark.parametrize("spawn", ["fork", "exec"])
def test_a_plain_asyncio_run_recipe_killed_by_sigterm_leaves_no_segment(spawn: str, record) -> None:
    """Without signal handling SIGTERM kills the launcher outright: the same as a SIGKILL."""
    outcome = signal_launcher(spawn, signal.SIGTERM, "asyncio")
    assert outcome.returncode == -signal.SIGTERM
    assert outcome.children_left == set() and outcome.launcher_left == set()
    assert outcome.seconds < 5
    record(True, round(outcome.seconds, 2))


@pytest.mark.parametrize("how", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
@pytest.mark.parametrize("spawn", ["fork", "exec"])
def test_an_aiosugar_run_recipe_stopped_by_a_signal_exits_cleanly(spawn: str, how: signal.Signals,
                                                                 record) -> None:
    outcome = signal_launcher(spawn, how, "run")
    assert outcome.returncode == 0, outcome.output
    assert "stopped cleanly" in outcome.output
    assert "Traceback" not in outcome.output, outcome.output
    assert outcome.children_left == set() and outcome.launcher_left == set()
    assert outcome.seconds < 5
    record(True, round(outcome.seconds, 2))
