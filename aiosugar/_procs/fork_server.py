"""The template process component processes are forked from: ``python -m aiosugar._procs.fork_server``.

Starting a component process from scratch spends most of its CPU on the interpreter and on
imports (rclpy, asyncio, uvloop, attrs, anyio, message packages, aiosugar): paid by every child,
at once, on the few cores of a robot computer, it made bringup CPU-bound. A launcher with
component processes starts this template once instead. It imports what every component process
needs (``PRELOAD``), never initialises ROS (no participant, no DDS thread) and runs no event
loop; then for each request it forks a child that runs ``aiosugar._procs.child`` as if started by
``python -m``. The imports are then shared copy-on-write, and a child starts in a fraction of
the time. The only threads importing rclpy starts are LTTng-UST's (ROS 2 tracing: two listener
threads that wait for a tracing session daemon); children have none, so an LTTng session does
not trace forked component processes unless ``liblttng-ust-fork.so`` is preloaded (or
``AIOSUGAR_SPAWN=exec`` is set).

Protocol, over a ``SOCK_SEQPACKET`` socket pair (one datagram per JSON message):

- launcher → template, first: ``{"sys_path": [...], "preload": [...]}``; the template answers
  ``{"ready": pid}`` or ``{"error": text}`` (and exits);
- launcher → template: ``{"spawn": id, "name": component, "env": {...}, "cwd": path,
  "launcher_segments": [...]}`` (the launcher's own Fast DDS segments) with three file descriptors
  (the child's stdin, its stdout+stderr, its control pipe); answer ``{"spawned": id,
  "pid": pid}`` or ``{"spawned": id, "error": text}``;
- template → launcher, whenever a child ends: ``{"exited": pid, "returncode": code}``
  (``subprocess`` convention: ``-N`` for signal N);
- launcher → template, last, when it closes (not when it dies): ``{"bye": true}``.

End of the socket (the launcher closed it or died) ends the template; its children each have
their own stdin from the launcher, so they end with it too. When the launcher died (the socket
ended without a ``bye``), the template first waits for the launcher's end (its locks are
released then), then waits for its children to shut down
(``ORPHAN_GRACE_S``, then SIGTERM, then SIGKILL 2 s later), then removes the shared-memory
segments of participants that died (the launcher's, and those of any child that had to be
killed: ``aiosugar._procs.shm.remove_zombie_segments``), so a killed launcher leaves neither a
process nor a segment behind. Each child starts a session of its
own (a Ctrl-C in the launcher's terminal reaches the launcher only), gets the launcher's current
environment and working directory, the signal dispositions ``python`` starts with (SIGPIPE
ignored, SIGINT raising ``KeyboardInterrupt``, the others default), and ends with ``os._exit``: it
never returns into the template's loop. Forked processes keep the template's command line, so
``ps`` and ``top`` tell them by their name (``/proc/PID/comm``): ``aiosugar-fork`` for the
template, the component's name (its first 15 characters) for each child.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import gc
import importlib
import json
import os
import select
import selectors
import signal
import socket
import sys
import time
import traceback
from typing import Any, NoReturn

#: what a component process loads whatever its component: importing it here once saves that
#: much CPU in every child (numpy comes with the service type-description messages every node has)
PRELOAD = ("uvloop", "aiosugar._procs.child", "aiosugar._component.component",
           "aiosugar._component.system_actions", "aiosugar._component.fallbacks",
           "rclpy.lifecycle", "service_msgs.msg", "lifecycle_msgs.srv", "rcl_interfaces.srv",
           "type_description_interfaces.srv")
#: the control pipe's descriptor number in a child
CONTROL_FD = 3
#: file descriptors a spawn request carries: stdin, stdout (and stderr), control
SPAWN_FDS = 3
#: largest message either side sends (a spawn request carries the whole environment)
MAX_MESSAGE = 1 << 20
#: the template's process name
TEMPLATE_NAME = "aiosugar-fork"
#: seconds children of a dead launcher get to shut down before they are signalled
ORPHAN_GRACE_S = 10.0
#: seconds between SIGTERM and SIGKILL for them
_TERM_GRACE_S = 2.0
_PR_SET_NAME = 15


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m aiosugar._procs.fork_server",
                                     description="Fork aiosugar component processes (started by a Launcher).")
    parser.add_argument("--socket-fd", type=int, required=True,
                        help="the SOCK_SEQPACKET socket to the launcher")
    args = parser.parse_args(argv)
    close_inherited(args.socket_fd)
    sock = socket.socket(fileno=args.socket_fd)
    _name_process(TEMPLATE_NAME)
    hello = sock.recv(MAX_MESSAGE)
    if not hello:
        return 0
    try:
        setup = json.loads(hello)
        sys.path[:] = setup["sys_path"]
        for module in setup["preload"]:
            importlib.import_module(module)
    except Exception as exc:
        _send(sock, {"error": f"{type(exc).__name__}: {exc}"})
        return 1
    # what is imported now lives as long as every child: keep the collector off it, so a child
    # neither scans it at each full collection nor copies its pages (a collection writes into
    # every object it scans)
    gc.collect()
    gc.freeze()
    _send(sock, {"ready": os.getpid()})
    return _serve(sock)


def _serve(sock: socket.socket) -> int:
    """Fork on each request, report each child's end; until the launcher's end closes."""
    launcher = os.pidfd_open(os.getppid())
    children: set[int] = set()
    launcher_segments: set[str] = set()
    closing = False
    wake_read, wake_write = os.pipe()
    os.set_blocking(wake_read, False)
    os.set_blocking(wake_write, False)
    signal.set_wakeup_fd(wake_write)
    signal.signal(signal.SIGCHLD, lambda *_: None)  # a handler, so SIGCHLD writes the wake-up byte
    selector = selectors.DefaultSelector()
    selector.register(sock, selectors.EVENT_READ)
    selector.register(wake_read, selectors.EVENT_READ)
    while True:
        for key, _ in selector.select():
            if key.fileobj == wake_read:
                while _drain(wake_read):
                    pass
                children -= _reap(sock)
                continue
            try:
                message, fds, _, _ = socket.recv_fds(sock, MAX_MESSAGE, SPAWN_FDS)
            except ConnectionResetError:  # the launcher died with our reports unread: its end too
                message, fds = b"", []
            if not message:
                if not closing:
                    _outlive_launcher(launcher, children, selector, wake_read, launcher_segments)
                return 0
            request = json.loads(message)
            if request.get("bye"):
                closing = True
                continue
            launcher_segments.update(map(str, request.get("launcher_segments", ())))
            if len(fds) != SPAWN_FDS:
                _close(fds)
                _send(sock, {"spawned": request.get("spawn"), "error": f"expected {SPAWN_FDS} descriptors, "
                                                                       f"got {len(fds)}"})
                continue
            try:
                pid = os.fork()
            except OSError as exc:
                _close(fds)
                _send(sock, {"spawned": request["spawn"], "error": f"fork failed: {exc}"})
                continue
            if pid == 0:
                _child(request, fds, closing=(sock.detach(), selector, wake_read, wake_write, launcher))
            children.add(pid)
            _close(fds)
            _send(sock, {"spawned": request["spawn"], "pid": pid})


def _outlive_launcher(launcher: int, children: set[int], selector: selectors.BaseSelector,
                      wake_read: int, launcher_segments: set[str]) -> None:
    """The launcher died: wait for its end (pidfd ``launcher``) and for ``children`` to end
    (their stdin ended with it), signalling those that outstay their grace, then remove the
    segments of dead participants."""
    selector.close()  # the launcher's socket is at its end: always readable
    select.select([launcher], [], [], _TERM_GRACE_S)  # its socket closes a moment before it is gone
    waiting = selectors.DefaultSelector()
    waiting.register(wake_read, selectors.EVENT_READ)
    for signum, grace in ((None, ORPHAN_GRACE_S), (signal.SIGTERM, _TERM_GRACE_S), (signal.SIGKILL, None)):
        children -= _reap(None)
        if not children:
            break
        if signum is not None:
            for pid in children:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signum)  # our own unreaped child: its pid cannot be reused yet
        deadline = None if grace is None else time.monotonic() + grace
        while children and (deadline is None or (left := deadline - time.monotonic()) > 0):
            waiting.select(None if deadline is None else left)
            while _drain(wake_read):
                pass
            children -= _reap(None)
    waiting.close()
    from aiosugar._procs import shm as _shm

    _shm.remove_zombie_segments(min_age=0.0, among=launcher_segments)  # known dead: however young
    _shm.remove_zombie_segments()


def _child(request: dict[str, Any], fds: list[int], closing: tuple[Any, ...]) -> NoReturn:
    """In the forked child: become a component process as ``python -m aiosugar._procs.child`` would."""
    code = 1
    try:
        signal.set_wakeup_fd(-1)
        for signum in (signal.SIGCHLD, signal.SIGTERM):
            signal.signal(signum, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGPIPE, signal.SIG_IGN)  # as Python sets it at startup
        socket_fd, selector, *pipe = closing
        selector.close()
        _close([socket_fd, *pipe])
        os.setsid()
        _name_process(str(request.get("name") or "aiosugar-comp"))
        stdin, output, control = fds
        for fd, target in ((stdin, 0), (output, 1), (output, 2), (control, CONTROL_FD)):
            os.dup2(fd, target)
        _close([fd for fd in fds if fd > CONTROL_FD])
        os.environ.clear()
        os.environ.update(request["env"])
        os.chdir(request["cwd"])
        sys.argv = [sys.executable, "-m", "aiosugar._procs.child", "--control-fd", str(CONTROL_FD)]
        from aiosugar._procs import child as process

        process.FORKED = True
        code = process.main(sys.argv[3:])
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    except BaseException:
        traceback.print_exc()
    finally:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):  # a closed pipe: nothing more can be said anyway
                stream.flush()
        os._exit(code)


def close_inherited(keep: int) -> None:
    """Close every descriptor above 2 but ``keep``: what the spawning process had open without
    close-on-exec (uvloop's subprocesses do not close them; Fast DDS opens its lock files so) must
    not live on here, or its locks, and other children's pipe ends, would outlive their owner."""
    os.closerange(3, keep)
    os.closerange(keep + 1, os.sysconf("SC_OPEN_MAX"))


def _name_process(name: str) -> None:
    """Set ``/proc/self/comm`` (what ps and top show; 15 bytes at most)."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(_PR_SET_NAME, ctypes.c_char_p(name.encode()[:15]), 0, 0, 0)


def _reap(sock: socket.socket | None) -> set[int]:
    """Reap every ended child, reporting each on ``sock`` (if any); their pids."""
    reaped: set[int] = set()
    while True:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return reaped
        if pid == 0:
            return reaped
        reaped.add(pid)
        if sock is not None:
            _send(sock, {"exited": pid, "returncode": os.waitstatus_to_exitcode(status)})


def _drain(fd: int) -> bool:
    try:
        return bool(os.read(fd, 4096))
    except BlockingIOError:
        return False


def _send(sock: socket.socket, message: dict[str, Any]) -> None:
    with contextlib.suppress(BrokenPipeError, ConnectionResetError):  # the launcher is gone: recv sees it
        sock.send(json.dumps(message).encode())


def _close(fds: list[int]) -> None:
    for fd in fds:
        with contextlib.suppress(OSError):
            os.close(fd)


if __name__ == "__main__":
    sys.exit(main())
