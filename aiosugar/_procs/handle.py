"""A component in a child process, as the launcher sees it: spawn, state, commands, output, reaping.

The child runs ``aiosugar._procs.child`` in a session of its own (a Ctrl-C in the launcher's
terminal reaches the launcher only, which then shuts the children down in order), forked from the
launcher's template process (``aiosugar._procs.fork_client``) or started from scratch
(``exec_process``). Its lifecycle state is pushed by the child over the control pipe, so
``lifecycle_state`` is always current without a ROS round trip; ``start``/``stop``/``restart``
and ``execute`` are commands on that channel, and its heartbeats and run reports arrive on it:
the pipes belong to this process instance alone, so no other process on the ROS graph can answer
for it or keep it alive. Closing its stdin asks it to shut down; the launcher dying closes it
too, so no child outlives it.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import logging
import os
import signal
import sys
import time
from collections.abc import Awaitable, Callable
from typing import Any, TextIO

from aiosugar._core.checks import is_positive_finite
from aiosugar._core.exceptions import ProcessExitedError, RemoteActionError
from aiosugar._procs import control as _control
from aiosugar._procs import output as _output
from aiosugar._procs import shm as _shm
from aiosugar._procs.fork_client import ForkedChild

log = logging.getLogger("aiosugar.launcher")

#: the lifecycle states that are not transitions (``last_state`` is one of them, or ``spawning``)
_PRIMARY_STATES = frozenset({"unconfigured", "inactive", "active", "finalized"})
#: lines of a child's output kept for the error message when it dies
_TAIL_LINES = 30

#: an OS process running ``aiosugar._procs.child``, however it was started
Child = asyncio.subprocess.Process | ForkedChild
#: starts one: the process and the read end of its control pipe (the caller's to close)
Launch = Callable[[], Awaitable[tuple[Child, int]]]


async def exec_process() -> tuple[asyncio.subprocess.Process, int]:
    """``python -m aiosugar._procs.child`` from scratch, in a session of its own."""
    control_read, control_write = os.pipe()
    try:
        proc = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "aiosugar._procs.child", "--control-fd", str(control_write),
            stdin=asyncio.subprocess.PIPE, stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.STDOUT,
            pass_fds=(control_write,), start_new_session=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    except BaseException:
        os.close(control_read)
        raise
    finally:
        os.close(control_write)
    return proc, control_read


class ComponentProcess:
    """One component process (``name``), started from an encoded spec (``aiosugar._procs.spec``)."""

    def __init__(self, name: str, spec: bytes, output: TextIO | None = None,
                 on_exit: Callable[[ComponentProcess], None] | None = None,
                 launch: Launch | None = None, command_timeout: float = 60.0,
                 config: str | None = None,
                 on_beat: Callable[[ComponentProcess], None] | None = None,
                 on_run: Callable[[ComponentProcess, dict[str, Any]], None] | None = None,
                 on_state: Callable[[ComponentProcess, str], None] | None = None) -> None:
        """``launch`` starts the OS process (``exec_process`` by default; a ``ForkServer``'s
        ``spawn`` forks it from a template). A lifecycle command not answered within
        ``command_timeout`` s (plus a restart's ``wait_time``) raises ``TimeoutError``.
        ``config``: the configuration state ``spec`` carries, if it is not the declared one.
        ``on_beat`` and ``on_run`` are called (on the loop) with each heartbeat and each run
        report of this process's control pipe; ``on_state`` with each ``lifecycle_state`` it
        takes: ``spawning`` when ``spawn`` starts, every state the child reports (transition
        states included), ``exited`` once it ended."""
        self.name = name
        self.command_timeout = command_timeout
        self.spec = spec
        #: the component's configuration as its process last reported it (``spec.config_state``),
        #: or the one its spec carries; None: the declared one
        self.config = config
        #: why its last start failed, as the child reported it (None when it did not say)
        self.transition_error: str | None = None
        self._launch = launch or exec_process
        self._output = output
        #: called (on the loop) when the process ends without having been asked to
        self.on_exit = on_exit
        self._on_beat = on_beat
        self._on_run = on_run
        self._on_state = on_state
        #: the last primary lifecycle state (not a transition) the child reported before it ended
        self.last_state = "spawning"
        #: set once it answered on execute_method (the launcher's ping): calls wait for it
        self.answering = asyncio.Event()
        self._proc: Child | None = None
        self._state = "spawning"
        self._attached = asyncio.Event()
        self._pending: dict[int, asyncio.Future[Any]] = {}
        self._next_id = 0
        self._tasks: list[asyncio.Task[None]] = []
        self._tail: collections.deque[str] = collections.deque(maxlen=_TAIL_LINES)
        self._shm: set[str] = set()
        #: shared-memory files this process used that were still there when it was reaped: port
        #: files are removed by their last user only while no participant that used them was
        #: killed (Fast DDS counts their users), so whoever outlives it sweeps them at its end
        self.leftovers: set[str] = set()
        self._closing = False
        self.returncode: int | None = None
        #: lines of its output the launcher's output could not take (counted when its output ends)
        self.output_dropped = 0
        #: the report of its last heartbeat (``aiosugar._component.introspection.report``: its
        #: health, fallbacks and event counters), None before the first
        self.report: dict[str, Any] | None = None
        #: when its last heartbeat arrived here (``time.monotonic()``), None before the first
        self.last_beat: float | None = None
        #: when its component was attached (``time.monotonic()``), None before
        self.attached_at: float | None = None

    @property
    def pid(self) -> int | None:
        return None if self._proc is None else self._proc.pid

    @property
    def lifecycle_state(self) -> str:
        """The child's last reported state (``spawning`` before it attached, ``exited`` after)."""
        return self._state

    async def spawn(self) -> None:
        """Start the child and return once its component is attached (unconfigured)."""
        self._set_state("spawning")
        launching = asyncio.ensure_future(self._launch())
        try:
            self._proc, control_read = await asyncio.shield(launching)
        except asyncio.CancelledError:
            with contextlib.suppress(Exception):
                self._proc, control_read = await launching  # it exists: keep it, so close() reaps it
                os.close(control_read)
            raise
        assert self._proc.stdin is not None
        self._proc.stdin.write(self.spec)
        reader = await _control.reader(control_read)
        exited = asyncio.ensure_future(self._watch_exit())
        self._tasks = [asyncio.ensure_future(self._pump_output()),
                       asyncio.ensure_future(self._read_control(reader)), exited]
        attached = asyncio.ensure_future(self._attached.wait())
        try:
            await asyncio.wait({attached, exited}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            attached.cancel()
        if not self._attached.is_set():
            raise ProcessExitedError(self._exit_text("before its component was attached"))
        self._shm = await _shm.snapshot(self._proc.pid)

    async def exited(self) -> int:
        """Wait for the process to end; its exit code."""
        if self._proc is None:
            raise ProcessExitedError(f"component '{self.name}' was never spawned")
        return await self._proc.wait()

    async def start(self) -> bool:
        return bool(await self._command("start"))

    async def stop(self) -> bool:
        return bool(await self._command("stop"))

    async def restart(self, wait_time: float | None = None) -> bool:
        return bool(await self._command("restart", wait_time=wait_time))

    async def attached(self) -> None:
        """Until its component is attached (its process reported it on the control pipe)."""
        await self._attached.wait()

    async def execute(self, name: str, kwargs_json: str) -> dict[str, Any]:
        """Run the component's method ``name`` with ``kwargs_json`` (what an ``execute_method``
        request carries) in this process, over its control channel (only this process can answer
        it): its reply, read by ``execute_method.result_of_reply``. ``ValueError`` when the request
        is larger than the channel takes."""
        reply = await self._command("execute", name=name, kwargs_json=kwargs_json)
        if not isinstance(reply, dict):
            raise RemoteActionError("MalformedReply",
                                    f"component '{self.name}': execute reply {str(reply)[:200]!r}")
        return reply

    async def _command(self, op: str, **kwargs: Any) -> Any:
        """Send ``op`` and await its reply; ``TimeoutError`` naming the component when none comes
        within the deadline of a lifecycle command (a late reply is then ignored; an ``execute``
        is bounded by its caller), ``ProcessExitedError`` if it ends."""
        if self._proc is None or self.returncode is not None or self._closing:
            raise ProcessExitedError(f"component '{self.name}' has no running process ({op} refused)")
        encoded = _control.line({"id": self._next_id + 1, "op": op, "kwargs": kwargs})
        if len(encoded) > _control.LINE_LIMIT:
            raise ValueError(f"component '{self.name}': the {op} command is {len(encoded)} bytes, more than "
                             f"the control channel's limit of {_control.LINE_LIMIT} bytes")
        self._next_id += 1
        command_id = self._next_id
        future: asyncio.Future[Any] = asyncio.get_running_loop().create_future()
        self._pending[command_id] = future
        assert self._proc.stdin is not None
        self._proc.stdin.write(encoded)
        wait_time = kwargs.get("wait_time")
        deadline = None if op == "execute" else (  # an execute is bounded by its caller
            self.command_timeout + (wait_time if is_positive_finite(wait_time, zero=True) else 0.0))
        try:
            async with asyncio.timeout(deadline):
                return await future
        except TimeoutError:
            raise TimeoutError(f"component '{self.name}' (pid {self.pid}, {self._state}) did not answer "
                               f"the '{op}' command within {deadline} s") from None
        finally:
            self._pending.pop(command_id, None)

    async def aclose(self, grace: float = 10.0) -> int:
        """Ask the child to shut down (end of stdin); SIGTERM after ``grace`` s, SIGKILL 2 s later.
        Returns its exit code; the shared-memory files of a child that did not exit cleanly are
        removed once nobody uses them."""
        self._closing = True
        proc = self._proc
        if proc is None:
            return 0
        if proc.stdin is not None and not proc.stdin.is_closing():
            proc.stdin.write(_control.line({"bye": True}))  # asked, not orphaned: see aiosugar._procs.child
            proc.stdin.close()
        exited = asyncio.ensure_future(proc.wait())
        for signum, wait in ((None, grace), (signal.SIGTERM, 2.0), (signal.SIGKILL, None)):
            if signum is not None and proc.returncode is None:
                if signum == signal.SIGKILL:
                    self._shm |= await _shm.snapshot(proc.pid)
                log.warning("component '%s' (pid %d) still running: sending %s", self.name, proc.pid,
                            signal.Signals(signum).name)
                with contextlib.suppress(ProcessLookupError):
                    proc.send_signal(signum)
            done, _ = await asyncio.wait({exited}, timeout=wait)
            if done:
                break
        await asyncio.gather(*self._tasks, return_exceptions=True)  # its last output and replies
        code = exited.result()
        if code != 0 and self._shm:  # killed, or crashed without closing its participant
            removed = _shm.remove_segments_of_dead(self._shm) + await _shm.sweep(self._shm)
            if removed:
                log.info("component '%s' %s: removed %d shared-memory file(s)", self.name, self.how_it_ended,
                         len(removed))
            self._shm -= set(removed)
        self.leftovers = {path for path in self._shm if os.path.exists(path)}
        return code

    async def _pump_output(self) -> None:
        """Copy the child's output, line by line, prefixed with the component's name, until it
        ends: whatever it writes, this keeps reading, so the child never waits on its pipe. Lines
        longer than ``_output.MAX_LINE`` are cut; the lines go out through an ``OutputRelay``, so
        an output that blocks or fails (a full disk, a closed pipe) drops lines (counted, and
        reported on the output once it works again) and never stops the reading or the loop."""
        assert self._proc is not None and self._proc.stdout is not None
        relay = _output.OutputRelay(_output.sink_for(self._output or sys.stderr),
                                    name=f"aiosugar-output-{self.name}")
        prefix = f"[{self.name}] ".encode()
        lines = _output.Lines()
        try:
            while chunk := await self._proc.stdout.read(_output.READ_CHUNK):
                for line in lines.feed(chunk):
                    self._relay_line(relay, prefix, line)
            for line in lines.end():
                self._relay_line(relay, prefix, line)
        finally:
            relay.stop()
            self.output_dropped = relay.dropped
            if relay.dropped:  # at INFO: a launcher output that fails is often where this goes too
                log.info("component '%s': %d line(s) of its output could not be written and were dropped",
                         self.name, relay.dropped)

    def _relay_line(self, relay: _output.OutputRelay, prefix: bytes, line: bytes) -> None:
        line = _output.cut(line)
        self._tail.append(line.decode(errors="replace"))
        relay.put(prefix + line)

    async def _read_control(self, reader: asyncio.StreamReader) -> None:
        while raw := await _control.next_line(reader, f"component '{self.name}' control"):
            try:
                message = _control.parse(raw)
            except ValueError as exc:
                log.error("component '%s': unreadable control line %r: %s", self.name, raw[:200], exc)
                continue
            if "beat" in message or "run" in message:
                if "beat" in message:
                    self.last_beat = time.monotonic()
                    if isinstance(message["beat"], dict):
                        self.report = message["beat"]
                try:
                    if "beat" in message and self._on_beat is not None:
                        self._on_beat(self)
                    elif "run" in message and self._on_run is not None:
                        self._on_run(self, message["run"])
                except Exception:  # the reader must outlive any report
                    log.exception("component '%s': handling its control report failed", self.name)
            elif "state" in message:
                self._set_state(str(message["state"]))
                if self._state in _PRIMARY_STATES:
                    self.last_state = self._state
                if self.attached_at is None:
                    self.attached_at = time.monotonic()
                self._attached.set()
            elif "config" in message:
                self.config = str(message["config"])
            elif "reply" in message:
                if "why" in message:
                    self.transition_error = str(message["why"])
                _control.settle(self._pending, message["reply"], message, f"component '{self.name}'",
                                "result")

    async def _watch_exit(self) -> None:
        assert self._proc is not None
        self.returncode = await self._proc.wait()
        await asyncio.gather(*self._tasks[:2], return_exceptions=True)  # its last output and replies
        self._set_state("exited")
        error = ProcessExitedError(self._exit_text("during the command"))
        for future in self._pending.values():
            if not future.done():
                future.set_exception(error)
        if not self._closing:
            log.error("%s", self._exit_text("unexpectedly"))
            if self.on_exit is not None:
                self.on_exit(self)

    def _set_state(self, state: str) -> None:
        self._state = state
        if self._on_state is not None:
            try:
                self._on_state(self, state)
            except Exception:  # the control reader and the exit watch must outlive any listener
                log.exception("component '%s': a state listener failed", self.name)

    @property
    def how_it_ended(self) -> str:
        """``exited with code N`` or ``was killed by SIGNAME`` (or ``is running``)."""
        code = self.returncode
        if code is None:
            return "is running"
        return f"was killed by {signal.Signals(-code).name}" if code < 0 else f"exited with code {code}"

    async def kill(self) -> None:
        """SIGKILL it now (a hung process): its end is then handled as any unexpected exit."""
        if self._proc is None or self._proc.returncode is not None:
            return
        self._shm |= await _shm.snapshot(self._proc.pid)
        with contextlib.suppress(ProcessLookupError):
            self._proc.kill()

    def _exit_text(self, when: str) -> str:
        how = self.how_it_ended
        tail = "\n".join(self._tail)
        return f"component '{self.name}' (pid {self.pid}) {how} {when}" + (f"; its last output:\n{tail}"
                                                                             if tail else "")
