"""Processes as ``/proc`` shows them (descendants, CPU time, resident memory), and plain processes
started here and ended here by PID.

``Spawned`` is a child that prints a line starting with ``ready`` once it is up; ``stop`` ends it
with SIGINT, then SIGKILL after a grace (and removes the shared-memory files a killed Fast DDS
participant leaves behind). Nothing here signals a process it did not start.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import sys
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from aiosugar._procs import shm as _shm
from aiosugar._procs.fork_server import TEMPLATE_NAME
from benchmarks.rosenv import REPO

CLOCK_TICKS = os.sysconf("SC_CLK_TCK")
#: a child that has not printed ``ready`` within this long counts as failed
READY_TIMEOUT_S = 60.0
STOP_GRACE_S = 10.0


def children(pid: int) -> list[int]:
    """The child processes of ``pid`` (of all its threads)."""
    found: list[int] = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        with contextlib.suppress(OSError):
            found += [int(child) for child in (task / "children").read_text().split()]
    return found


def descendants(pid: int) -> list[int]:
    """Every process below ``pid``, parents before their children."""
    found = children(pid)
    for child in list(found):
        found += descendants(child)
    return found


def name(pid: int) -> str | None:
    """``/proc/PID/comm`` (None if gone)."""
    try:
        return Path(f"/proc/{pid}/comm").read_text().strip()
    except OSError:
        return None


def component_processes(pid: int) -> tuple[list[int], list[int]]:
    """The processes below a launcher ``pid``: its component processes, and its fork server
    (none when components are started from scratch, ``AIOSUGAR_SPAWN=exec``)."""
    below = descendants(pid)
    servers = [child for child in below if name(child) == TEMPLATE_NAME]
    return [child for child in below if child not in servers], servers


def cpu_ticks(pid: int) -> int | None:
    """utime + stime of ``pid`` (every thread, exited ones included) in clock ticks; None if gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return int(fields[11]) + int(fields[12])  # fields 14 and 15 of stat(5); fields[0] is field 3


def start_time(pid: int) -> int | None:
    """When ``pid`` started, in clock ticks after boot (tells a process from a later one given
    the same pid); None if gone."""
    try:
        return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19])  # field 22
    except OSError:
        return None


def rss_kib(pid: int) -> int | None:
    """VmRSS of ``pid`` in KiB (None if gone)."""
    return _kib_field(f"/proc/{pid}/status", "VmRSS:")


def pss_kib(pid: int) -> int | None:
    """Proportional set size of ``pid`` in KiB (None if gone): resident pages shared with other
    processes (a fork server's imports, libraries) counted as a share, not whole as in RSS."""
    return _kib_field(f"/proc/{pid}/smaps_rollup", "Pss:")


def _kib_field(path: str, field: str) -> int | None:
    try:
        for line in Path(path).read_text().splitlines():
            if line.startswith(field):
                return int(line.split()[1])
    except OSError:
        return None
    return None


async def cpu_percent(pids: Sequence[int], seconds: float) -> dict[int, float]:
    """CPU % of one core of each of ``pids`` over the next ``seconds`` (a process that ended in
    between is left out)."""
    before = {pid: cpu_ticks(pid) for pid in pids}
    wall = time.monotonic()
    await asyncio.sleep(seconds)
    after = {pid: cpu_ticks(pid) for pid in pids}
    wall = time.monotonic() - wall
    return {pid: round(100 * (end - start) / CLOCK_TICKS / wall, 3) for pid in pids
            if (start := before[pid]) is not None and (end := after[pid]) is not None}


class Spawned:
    """A child process started here (stdout a pipe, stderr inherited), ended here by its PID."""

    def __init__(self, proc: asyncio.subprocess.Process) -> None:
        self.proc = proc
        self.ready_line = ""

    @classmethod
    async def start(cls, argv: Sequence[str], env: dict[str, str] | None = None) -> Spawned:
        proc = await asyncio.create_subprocess_exec(*argv, cwd=REPO, stdin=asyncio.subprocess.DEVNULL,
                                                    stdout=asyncio.subprocess.PIPE, env=env)
        return cls(proc)

    @classmethod
    async def python(cls, code: str, *args: str) -> Spawned:
        """``python -c code args...``."""
        return await cls.start([sys.executable, "-c", code, *args])

    @property
    def pid(self) -> int:
        return self.proc.pid

    async def ready(self, timeout: float = READY_TIMEOUT_S) -> str:
        """Wait for the child's ``ready`` line (what follows the word); raise if it exits first
        or ``timeout`` s pass."""
        assert self.proc.stdout is not None
        async with asyncio.timeout(timeout):
            while raw := await self.proc.stdout.readline():
                line = raw.decode(errors="replace").strip()
                if line.startswith("ready"):
                    self.ready_line = line.removeprefix("ready").strip()
                    return self.ready_line
        code = await self.proc.wait()
        raise RuntimeError(f"process {self.pid} exited with code {code} before it was ready")

    async def stop(self, grace: float = STOP_GRACE_S) -> int:
        """SIGINT; SIGKILL after ``grace`` s (its shared-memory leftovers removed). The exit code."""
        if self.proc.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                self.proc.send_signal(signal.SIGINT)
            try:
                async with asyncio.timeout(grace):
                    await self.proc.wait()
            except TimeoutError:
                files = _shm.files_of(self.pid)
                with contextlib.suppress(ProcessLookupError):
                    self.proc.kill()
                await self.proc.wait()
                _shm.remove_orphans(files)
        assert self.proc.stdout is not None
        await self.proc.stdout.read()  # what is left, so the pipe closes
        return await self.proc.wait()


async def end_leftovers(started: dict[int, int], grace: float = STOP_GRACE_S) -> list[int]:
    """Wait up to ``grace`` s for the processes ``started`` (pid → ``start_time``, recorded while
    they ran: processes our children started) to end; SIGINT those still there, SIGKILL them
    ``grace`` s later (their shared-memory leftovers removed). The pids that had to be signalled."""

    def running() -> list[int]:
        return [pid for pid, ticks in started.items() if start_time(pid) == ticks]

    async def gone_within(seconds: float) -> bool:
        deadline = time.monotonic() + seconds
        while running() and time.monotonic() < deadline:
            await asyncio.sleep(0.05)
        return not running()

    if await gone_within(grace):
        return []
    signalled = running()
    files = set().union(*(_shm.files_of(pid) for pid in signalled))
    for signum in (signal.SIGINT, signal.SIGKILL):
        for pid in running():
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signum)
        if await gone_within(grace):
            break
    _shm.remove_orphans(files)  # only files no live process uses
    return signalled


async def start_all(count: int, code: str, name: str) -> list[Spawned]:
    """``count`` ``python -c code NAME_i`` processes, started concurrently."""
    return list(await asyncio.gather(*(Spawned.python(code, f"{name}_{i}") for i in range(count))))


async def stop_all(spawned: Iterable[Spawned]) -> list[int]:
    return list(await asyncio.gather(*(child.stop() for child in spawned)))


def values(pids: Iterable[int], read: Any) -> list[Any]:
    """``read(pid)`` of every pid still there."""
    return [value for pid in pids if (value := read(pid)) is not None]
