"""No child can be frozen through its output: huge lines from peer input, a launcher whose
stderr is closed, full or never read."""

import asyncio
import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from aiosugar_interfaces.msg import ComponentStatus

from aiosugar import Launcher
from aiosugar._procs.output import MAX_LINE
from aiosugar._procs.supervision import SPAWN_ENV
from tests._support.processes import descendants
from tests.scenarios.faults.output_components import Echo

#: under execute_method's request cap (so the method runs and its error echoes it), far over a line
HUGE = 900_000
NOISY = Path(__file__).parents[2] / "_support" / "recipes" / "noisy_child.py"
LIVENESS_S = 2.0


async def heartbeats(ros, topic: str, count: int, timeout: float) -> float:
    """Seconds until ``count`` more heartbeats arrived on ``topic``."""
    node = ros.create_node(f"beats_{os.getpid()}_{time.monotonic_ns()}")
    beats: asyncio.Queue[None] = asyncio.Queue()
    node.subscribe(topic, ComponentStatus, 10, handler=lambda _: beats.put_nowait(None))
    start = time.monotonic()
    try:
        async with asyncio.timeout(timeout):
            for _ in range(count):
                await beats.get()
    except TimeoutError:
        raise AssertionError(f"fewer than {count} heartbeats on {topic} within {timeout} s") from None
    return time.monotonic() - start


@pytest.mark.parametrize("spawn", ["fork", "exec"])
async def test_huge_peer_input_is_logged_cut_and_the_child_keeps_its_heartbeat(
        spawn: str, ros, peer, capfd: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
        record) -> None:
    """A plain rclpy peer sends a 900 kB method name, then a 900 kB argument the method's error
    echoes: both are refused, the log lines are bounded, the heartbeat never stops (no liveness
    kill), the next call is served and the shutdown is clean (exit code 0, no signal)."""
    monkeypatch.setenv(SPAWN_ENV, spawn)
    launcher = Launcher()
    launcher.add_pkg([Echo()], multiprocessing=True)
    launcher.on_process_fail(max_retries=1, liveness_timeout=LIVENESS_S)
    async with launcher:
        process = launcher._processes["echo"]
        start = time.monotonic()
        caller = peer("method_caller.py", "/echo/execute_method", str(HUGE), "explode", "on_value")
        answers = [await asyncio.to_thread(caller.wait_for_line, "answer", 60) for _ in range(3)]
        served = time.monotonic() - start
        assert answers[0].startswith("answer False")
        assert answers[1].startswith("answer False")
        assert answers[2] == "answer True 0 2.0", answers
        await heartbeats(ros, "/echo/status", int(LIVENESS_S * 10 * 1.5), 20)  # past the liveness timeout
        assert launcher._processes["echo"] is process and process.returncode is None  # never killed
        caller.stop()
    assert process.returncode == 0, process.how_it_ended
    err = capfd.readouterr().err
    longest = max(map(len, err.splitlines()))
    assert longest < 2 * MAX_LINE, longest
    assert "raised ValueError: cannot handle xxx" in err and " characters)" in err  # bounded
    record(True, round(served, 2))


class Stderr:
    """A broken stderr for the launcher: ``closed`` (a pipe whose reader is gone), ``full`` (a
    pipe nobody reads), ``devfull`` (every write fails with ENOSPC)."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self.keep: list[int] = []
        if kind == "devfull":
            self.fd = os.open("/dev/full", os.O_WRONLY)
        else:
            read_end, self.fd = os.pipe()
            if kind == "closed":
                os.close(read_end)
            else:
                self.keep.append(read_end)

    def close(self) -> None:
        for fd in (self.fd, *self.keep):
            os.close(fd)


@pytest.mark.slow
@pytest.mark.timeout(240)
@pytest.mark.parametrize("kind", ["closed", "full", "devfull"])
@pytest.mark.parametrize("spawn", ["fork", "exec"])
def test_a_launcher_whose_stderr_fails_never_freezes_its_children(spawn: str, kind: str, record) -> None:
    """The component floods its output (Python logging, print, rcutils), the launcher cannot
    write it anywhere: the child's heartbeat goes on past twice the liveness timeout, it is never
    killed or respawned, it answers, and the system shuts down cleanly."""
    stderr = Stderr(kind)
    start = time.monotonic()
    try:
        recipe = subprocess.Popen([sys.executable, str(NOISY), "2000"], stdout=subprocess.PIPE,
                                  stderr=stderr.fd, env={**os.environ, SPAWN_ENV: spawn})
        try:
            out, _ = recipe.communicate(timeout=180)
        finally:
            if recipe.poll() is None:
                spawned = descendants(recipe.pid)
                recipe.kill()
                recipe.wait()
                for pid in spawned:
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(pid, signal.SIGKILL)
    finally:
        stderr.close()
    seconds = time.monotonic() - start
    text = out.decode(errors="replace")
    assert recipe.returncode == 0, text
    assert "result 40 True pong" in text, text
    record(True, round(seconds, 1))
