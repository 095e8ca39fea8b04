"""The launcher's side of the fork server (``aiosugar._procs.fork_server``): component processes forked
from a pre-imported template instead of started from scratch.

``ForkServer.spawn`` returns a ``ForkedChild``, which offers what the supervisor uses of an
``asyncio.subprocess.Process`` (``pid``, ``stdin``, ``stdout``, ``wait``, ``returncode``,
``send_signal``, ``kill``). The template is the child's parent and reports its exit status; a
pidfd per child tells its end even if the template itself was killed (the status is then
unknown: reported as 255, logged). A template that died is started again on the next spawn.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import os
import select
import signal
import socket
import sys
from typing import Any

from aiosugar._procs import control as _control
from aiosugar._procs import shm as _shm
from aiosugar._procs.fork_server import MAX_MESSAGE, PRELOAD

log = logging.getLogger("aiosugar.launcher")

#: the exit code of a child whose template died before reporting it
UNKNOWN_EXIT = 255
#: how long the template may take to import what it preloads, and to answer a spawn request
START_TIMEOUT_S = 60.0


class ForkedChild:
    """A component process forked by the template, as the supervisor drives it."""

    def __init__(self, pid: int, stdin: asyncio.WriteTransport, stdout: asyncio.StreamReader) -> None:
        self.pid = pid
        self.stdin = stdin
        self.stdout = stdout
        self.returncode: int | None = None
        loop = asyncio.get_running_loop()
        self._exited: asyncio.Future[int] = loop.create_future()
        self._template_alive = True
        self._pidfd: int | None = None
        with contextlib.suppress(ProcessLookupError):  # reaped already: its report is on the way
            self._pidfd = os.pidfd_open(pid)
            loop.add_reader(self._pidfd, self._gone)

    async def wait(self) -> int:
        return await asyncio.shield(self._exited)

    def send_signal(self, signum: int) -> None:
        if self.returncode is not None or self._pidfd is None:
            raise ProcessLookupError(self.pid)
        signal.pidfd_send_signal(self._pidfd, signum)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)

    def reported(self, returncode: int) -> None:
        """The template reaped it."""
        self._close_pidfd()
        self.returncode = returncode
        if not self._exited.done():
            self._exited.set_result(returncode)

    def template_died(self) -> None:
        """Nobody will report its status: its pidfd tells when it ends."""
        self._template_alive = False
        if self._pidfd is not None and _exited(self._pidfd):
            self._gone()

    def _gone(self) -> None:
        if self._template_alive:
            return  # the template's report follows
        log.warning("component process %d ended after its fork server died: exit status unknown", self.pid)
        self.reported(UNKNOWN_EXIT)

    def _close_pidfd(self) -> None:
        if self._pidfd is not None:
            asyncio.get_running_loop().remove_reader(self._pidfd)
            os.close(self._pidfd)
            self._pidfd = None


class ForkServer:
    """The template process of one launcher, started on first use."""

    def __init__(self, preload: tuple[str, ...] = PRELOAD) -> None:
        """``preload``: the modules the template imports for its children."""
        self._preload = preload
        self._starting: asyncio.Future[None] | None = None
        self._proc: asyncio.subprocess.Process | None = None
        self._sock: socket.socket | None = None
        self._spawning: dict[int, asyncio.Future[int]] = {}
        self._children: dict[int, ForkedChild] = {}
        self._early_exits: dict[int, int] = {}
        self._next_id = 0
        #: this process's Fast DDS segments, for the template to remove if this process dies
        self._own_segments: list[str] | None = None

    async def spawn(self, name: str) -> tuple[ForkedChild, int]:
        """Fork the process of component ``name``: the child, and the read end of its control pipe (the
        caller's to own and close)."""
        await self._started()
        assert self._sock is not None
        loop = asyncio.get_running_loop()
        stdin_read, stdin_write = os.pipe()
        output_read, output_write = os.pipe()
        control_read, control_write = os.pipe()
        child_ends = [stdin_read, output_write, control_write]
        self._next_id += 1
        request_id = self._next_id
        answer: asyncio.Future[int] = loop.create_future()
        self._spawning[request_id] = answer
        try:
            env = {**os.environ, "PYTHONUNBUFFERED": "1"}
            if self._own_segments is None:  # the bridge is up by the first spawn; they never change
                self._own_segments = sorted(_shm.own_segments(await _shm.snapshot(os.getpid())))
            message = {"spawn": request_id, "name": name, "env": env, "cwd": os.getcwd(),
                       "launcher_segments": self._own_segments}
            try:
                await self._send(json.dumps(message).encode(), child_ends)
            except OSError as exc:  # it died under us
                raise RuntimeError(f"the fork server could not be reached: {exc}") from exc
            try:
                async with asyncio.timeout(START_TIMEOUT_S):
                    pid = await asyncio.shield(answer)
            except TimeoutError:
                # a child forked later finds its stdin closed (below) and shuts down
                raise TimeoutError(f"the fork server did not fork component '{name}' within "
                                   f"{START_TIMEOUT_S:g} s") from None
        except BaseException:
            for fd in (stdin_write, output_read, control_read):
                os.close(fd)
            raise
        finally:
            self._spawning.pop(request_id, None)
            for fd in child_ends:
                os.close(fd)
        stdin = await _control.writer(stdin_write)
        stdout = await _control.reader(output_read)
        child = ForkedChild(pid, stdin, stdout)
        self._children[pid] = child
        if pid in self._early_exits:
            child.reported(self._early_exits.pop(pid))
        return child, control_read

    async def aclose(self) -> None:
        """End the template (its children are the supervisor's to end, before this)."""
        if self._starting is not None and not self._starting.done():
            self._starting.cancel()
            await asyncio.gather(self._starting, return_exceptions=True)
        if self._sock is not None:  # a closing launcher, not a dead one: see the template's doc
            with contextlib.suppress(OSError):
                self._sock.send(json.dumps({"bye": True}).encode())
        self._disconnect()
        if self._proc is not None:
            try:
                async with asyncio.timeout(5.0):
                    await self._proc.wait()
            except TimeoutError:
                log.warning("fork server (pid %d) did not exit: killing it", self._proc.pid)
                with contextlib.suppress(ProcessLookupError):
                    self._proc.kill()
                await self._proc.wait()
            self._proc = None

    def prestart(self) -> None:
        """Begin starting the template (in the background): the first spawn waits for it."""
        if self._starting is None or (self._starting.done() and self._sock is None):
            self._starting = asyncio.ensure_future(self._start())
            self._starting.add_done_callback(_retrieved)

    async def _started(self) -> None:
        if self._sock is not None and self._proc is not None:
            if self._proc.returncode is None:
                return
            self._lost()  # it died, and its socket's end is not read yet
        self.prestart()
        assert self._starting is not None
        await asyncio.shield(self._starting)

    async def _start(self) -> None:
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        try:
            self._proc = await asyncio.create_subprocess_exec(
                sys.executable, "-m", "aiosugar._procs.fork_server", "--socket-fd", str(theirs.fileno()),
                stdin=asyncio.subprocess.DEVNULL, pass_fds=(theirs.fileno(),), start_new_session=True,
                env={**os.environ, "PYTHONUNBUFFERED": "1"})
        finally:
            theirs.close()
        ours.setblocking(False)
        loop = asyncio.get_running_loop()
        ours.send(json.dumps({"sys_path": list(sys.path), "preload": list(self._preload)}).encode())
        hello: asyncio.Future[bytes] = loop.create_future()
        loop.add_reader(ours, lambda: hello.done() or hello.set_result(ours.recv(MAX_MESSAGE)))
        try:
            async with asyncio.timeout(START_TIMEOUT_S):
                reply = json.loads(await hello or b"{}")
        except BaseException:
            loop.remove_reader(ours)
            ours.close()
            await self._reap_failed_start()
            raise
        loop.remove_reader(ours)
        if "ready" not in reply:
            ours.close()
            await self._reap_failed_start()
            raise RuntimeError(f"the fork server could not start: {reply.get('error', 'it exited')}")
        self._sock = ours
        loop.add_reader(ours, self._receive)
        log.debug("fork server ready (pid %d)", reply["ready"])

    async def _reap_failed_start(self) -> None:
        if self._proc is not None:
            with contextlib.suppress(ProcessLookupError):
                self._proc.kill()
            await self._proc.wait()
            self._proc = None

    async def _send(self, payload: bytes, fds: list[int]) -> None:
        assert self._sock is not None
        loop = asyncio.get_running_loop()
        while True:
            try:
                socket.send_fds(self._sock, [payload], fds)
                return
            except BlockingIOError:
                writable = loop.create_future()
                loop.add_writer(self._sock, writable.set_result, None)
                try:
                    await writable
                finally:
                    loop.remove_writer(self._sock)

    def _receive(self) -> None:
        assert self._sock is not None
        while True:
            try:
                raw = self._sock.recv(MAX_MESSAGE)
            except BlockingIOError:
                return
            except OSError as exc:
                log.error("fork server connection failed: %s", exc)
                raw = b""
            if not raw:
                self._lost()
                return
            self._dispatch(json.loads(raw))

    def _dispatch(self, message: dict[str, Any]) -> None:
        if "exited" in message:
            pid, code = int(message["exited"]), int(message["returncode"])
            child = self._children.pop(pid, None)
            if child is None:
                self._early_exits[pid] = code  # before its spawn answer was handled
            else:
                child.reported(code)
        elif "spawned" in message:
            _control.settle(self._spawning, message["spawned"], message, "the fork server could not spawn",
                            "pid")

    def _lost(self) -> None:
        """The template ended (killed?): fail the spawns in flight; start again on the next one."""
        log.error("the fork server exited unexpectedly; the next component process starts a new one")
        for answer in self._spawning.values():
            if not answer.done():
                answer.set_exception(RuntimeError("the fork server exited during a spawn"))
        self._disconnect()

    def _disconnect(self) -> None:
        """Close our end; children still running are watched through their pidfds from now on."""
        if self._sock is not None:
            asyncio.get_running_loop().remove_reader(self._sock)
            self._sock.close()
            self._sock = None
        for child in self._children.values():
            child.template_died()
        self._children.clear()


def _retrieved(starting: asyncio.Future[None]) -> None:
    """A failed start is raised by the spawns that wait for it; not also reported as unretrieved."""
    if not starting.cancelled():
        starting.exception()


def _exited(pidfd: int) -> bool:
    """Whether the process behind ``pidfd`` has ended (its pidfd is readable)."""
    readable, _, _ = select.select([pidfd], [], [], 0)
    return bool(readable)
