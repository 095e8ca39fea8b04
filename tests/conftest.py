"""Test harness: one claimed ROS domain per run, loopback only, fast discovery, real processes."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time
from collections.abc import AsyncIterator, Callable, Iterator
from pathlib import Path

import pytest

from aiosugar._procs import shm as _shm
from aiosugar.testing import claim_domain

# Set before anything initialises ROS, so every node and child process of this run inherits it.
_CLAIM = claim_domain()
os.environ.update(_CLAIM.env())

PEERS = Path(__file__).parent / "_support" / "peers"
_READY_TIMEOUT_S = 30.0
_STOP_TIMEOUT_S = 5.0


#: tests that start ROS processes besides this one (peers, component processes, recipes run as
#: scripts): ``pytest -m "not processes"`` is the fast subset that starts none
_PROCESS_DIRS = ("procs", "scenarios")
_PROCESS_FIXTURES = {"peer", "servers"}


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark ``processes`` every test that starts another ROS process: those under
    ``tests/procs/`` and ``tests/scenarios/``, those using the ``peer``/``servers`` fixtures, those
    run with ``multiprocessing`` on, and those marked ``slow`` (multi-process scenarios)."""
    root = Path(__file__).parent
    for item in items:
        parts = Path(str(item.path)).relative_to(root).parts
        params = getattr(getattr(item, "callspec", None), "params", {})
        if (parts[0] in _PROCESS_DIRS or _PROCESS_FIXTURES & set(getattr(item, "fixturenames", ()))
                or params.get("multiprocessing") in (True, "multiprocess")
                or item.get_closest_marker("slow") is not None):
            item.add_marker(pytest.mark.processes)


def pytest_report_header() -> str:
    return f"ROS_DOMAIN_ID={_CLAIM.domain_id} (claimed), discovery LOCALHOST, fast-discovery profile"


@pytest.fixture
async def ros() -> AsyncIterator[object]:
    from aiosugar.ros import Bridge

    async with Bridge() as bridge:
        yield bridge


class Peer:
    """A real ROS process of the tests (``tests/_support/peers/<script>``), ended by PID."""

    def __init__(self, script: str, *args: str) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, str(PEERS / script), *args],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, bufsize=0)
        self.lines: list[str] = []
        self._unread = b""

    def wait_for_line(self, prefix: str, timeout: float = _READY_TIMEOUT_S) -> str:
        """Block until the peer prints a line starting with ``prefix`` (its readiness signal).

        Reads the pipe unbuffered: a buffered reader would hold lines that ``select`` cannot see.
        """
        deadline = time.monotonic() + timeout
        assert self.proc.stdout is not None
        fd = self.proc.stdout.fileno()
        while True:
            while b"\n" in self._unread:
                raw, self._unread = self._unread.split(b"\n", 1)
                line = raw.decode()
                self.lines.append(line)
                if line.startswith(prefix):
                    return line
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not select.select([fd], [], [], remaining)[0]:
                raise TimeoutError(f"peer printed no '{prefix}' line within {timeout} s")
            chunk = os.read(fd, 65536)
            if not chunk:
                raise RuntimeError(f"peer exited ({self.proc.wait()}): {self.proc.stderr.read().decode()}")
            self._unread += chunk

    def stop(self) -> int:
        """SIGINT, then SIGKILL after a grace period; returns the exit code. Its Fast DDS files
        that nobody uses afterwards are removed (a component process killed by a fault test
        never releases the ports it used, so their owners cannot delete them)."""
        files = _shm.files_of(self.proc.pid)
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(_STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        for stream in (self.proc.stdout, self.proc.stderr):
            if stream is not None:
                stream.close()
        _shm.remove_orphans(files)
        return self.proc.returncode


@pytest.fixture
def peer() -> Iterator[Callable[..., Peer]]:
    """Start peers with ``peer("script.py", *args)``; each is ended when the test ends."""
    started: list[Peer] = []

    def start(script: str, *args: str) -> Peer:
        p = Peer(script, *args)
        started.append(p)
        p.wait_for_line("ready")
        return p

    yield start
    for p in started:
        p.stop()


@pytest.fixture(scope="module")
def servers() -> Iterator[Peer]:
    """One ``servers.py`` peer per module: Trigger services and a Fibonacci action server."""
    p = Peer("servers.py")
    try:
        p.wait_for_line("ready")
        yield p
    finally:
        p.stop()
