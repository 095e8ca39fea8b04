"""The entry point of a component process: ``python -m aiosugar._procs.child --control-fd N``.

The Launcher spawns it, writes its spec on stdin (``aiosugar._procs.spec``), then drives it over the
control channel (``aiosugar._procs.control``). The process builds the component, attaches it to a
bridge of its own, reports its lifecycle state, its heartbeats and the runs of its routed events,
and runs lifecycle and ``execute`` commands; its stdout and
stderr reach the launcher's output prefixed with the component's name. End of stdin (the
launcher closed it, or died however it died) or SIGTERM/SIGINT shuts the component down
cleanly (its ROS entities and shared memory released) and ends the process: exit code 0 when
the launcher asked, 128 + the signal number after a signal.

Its output never blocks it: descriptors 1 and 2 and Python logging go through a bounded
``aiosugar._procs.output.OutputRelay`` (lines longer than ``MAX_LINE`` are cut, lines the launcher's
pipe cannot take are dropped and counted, a write error drops the line), and SIGPIPE is ignored,
so a launcher that died, stopped reading or cannot write its own output never stops or kills
the component. At exit, what is still queued gets ``_FLUSH_S`` seconds.

A process whose stdin ended without the launcher's ``bye`` (the launcher died) unlinks its own
participant's segments before closing it, so that it leaves none even when closing hangs and
the shutdown deadline ends it. One started from scratch also removes, on its way out, the
segments of dead participants (``aiosugar._procs.shm.remove_zombie_segments``: the launcher's,
a killed sibling's) and the port files it used that no live process uses; a forked one leaves
that to its fork server, which outlives it.
"""

from __future__ import annotations

import argparse
import asyncio
import faulthandler
import itertools
import logging
import os
import select
import signal
import sys
import threading
import time
from typing import Any

from aiosugar._component import execute_method, introspection
from aiosugar._core.log import LOG_LEVELS
from aiosugar._core.logs import configure_process_logging
from aiosugar._procs import control as _control
from aiosugar._procs import remote_runs as traces
from aiosugar._procs import shm as _shm
from aiosugar._procs import spec
from aiosugar._procs.fork_server import close_inherited
from aiosugar._procs.output import Handler, OutputRelay, fd_sink

log = logging.getLogger("aiosugar.process")
#: seconds a shutting-down process has to end before it is ended (``_exit(1)``, its Python stacks
#: dumped to stderr): the launcher's own grace before it kills a child
SHUTDOWN_DEADLINE_S = 10.0
#: seconds the process waits, at its end, for idle worker threads to leave
_IDLE_THREADS_S = 0.2

#: seconds the output queued at exit gets to reach the launcher
_FLUSH_S = 1.0
#: seconds a process whose launcher died waits for the launcher's end before sweeping
_ORPHAN_WAIT_S = 2.0
#: set by the fork server in a forked child
FORKED = False


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m aiosugar._procs.child",
                                     description="Run one aiosugar component (spawned by a Launcher).")
    parser.add_argument("--control-fd", type=int, required=True,
                        help="pipe on which to report lifecycle states and command replies")
    args = parser.parse_args(argv)
    if not FORKED:  # the fork server did so for itself; its own descriptors stay open
        close_inherited(args.control_fd)
    signal.signal(signal.SIGPIPE, signal.SIG_IGN)  # a closed output pipe is a write error, not death
    launcher = None if FORKED else os.pidfd_open(os.getppid())
    # its segments, to remove however young they are should it die (its bridge is up by now)
    launcher_segments = set() if FORKED else _shm.own_segments(_shm.files_of(os.getppid()))
    relay = OutputRelay(fd_sink(os.dup(1)))
    relay.capture((1, 2))
    session = Session()
    try:
        return _run(args.control_fd, relay, session)
    finally:
        if launcher is not None and session.orphaned:
            # what the dead launcher or a killed sibling left: nobody else may remove it
            select.select([launcher], [], [], _ORPHAN_WAIT_S)  # its locks are released once it is gone
            _shm.remove_zombie_segments(min_age=0.0, among=launcher_segments)
            _shm.remove_zombie_segments()
            _shm.remove_orphans(session.files)  # ports whose count the dead launcher left stuck
        sys.stdout.flush()
        sys.stderr.flush()
        relay.close(_FLUSH_S)
        for fd in (1, 2):  # what is written after this (a traceback) fails rather than waits
            os.set_blocking(fd, False)


class Session:
    """How the launcher's channel ended."""

    def __init__(self) -> None:
        #: the launcher said it closes our stdin (``bye``)
        self.bye = False
        #: stdin ended without a ``bye``: the launcher died
        self.orphaned = False
        #: the shared-memory files the process used, read when it started shutting down orphaned
        self.files: set[str] = set()


def _still_running(grace: float) -> list[threading.Thread]:
    """The non-daemon threads still alive after up to ``grace`` seconds in all: idle worker
    threads are told to stop when the loop's main task ends and leave within it; a thread still
    running a sync action does not."""
    deadline = time.monotonic() + grace
    alive = []
    for thread in threading.enumerate():
        if thread is threading.main_thread() or thread.daemon:
            continue
        thread.join(max(0.0, deadline - time.monotonic()))
        if thread.is_alive():
            alive.append(thread)
    return alive


def _run(control_fd: int, relay: OutputRelay, session: Session) -> int:
    process_spec = spec.read(sys.stdin.fileno())
    # a component's own ros_log_level wins over the launcher's level, as for its ROS logger
    level = LOG_LEVELS.get(process_spec.log_level or "", process_spec.logging_level)
    configure_process_logging(level, process_spec.log_format, Handler(relay))
    try:
        import uvloop

        runner = asyncio.Runner(loop_factory=uvloop.new_event_loop)
    except ImportError:
        runner = asyncio.Runner()
    with runner:
        code = runner.run(_serve(process_spec, control_fd, session))
    faulthandler.cancel_dump_traceback_later()
    hung = [thread.name for thread in _still_running(_IDLE_THREADS_S)]
    if hung:  # sync actions still running: ROS is closed already, do not wait for them
        log.warning("exiting with %d thread(s) still running: %s", len(hung), ", ".join(hung))
        sys.stdout.flush()
        sys.stderr.flush()
        relay.close(_FLUSH_S)
        os._exit(code)
    return code


async def _serve(process_spec: spec.ProcessSpec, control_fd: int, session: Session) -> int:
    from aiosugar.ros import Bridge
    from aiosugar.ros.executors import check_executor_kind

    loop = asyncio.get_running_loop()
    stopped = asyncio.Event()
    exit_code = 0

    def on_signal(signum: int) -> None:
        nonlocal exit_code
        log.info("signal %d: shutting down", signum)
        exit_code = 128 + signum
        stopped.set()

    for signum in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(signum, on_signal, signum)
    control = await _control.writer(control_fd)
    commands = await _control.reader(sys.stdin.fileno())
    component = process_spec.component
    if process_spec.config is not None:  # a respawn: the config its predecessor last reported
        spec.restore_config(component, process_spec.config)
    component.config_listeners.append(lambda: _report_config(component, control))
    async with Bridge(executor=check_executor_kind(process_spec.executor)) as bridge:
        node = await component.attach(bridge, process_spec.namespace, process_spec.routed)
        try:
            if process_spec.log_level:
                node.set_log_level(process_spec.log_level)
            node.state_listeners.append(lambda label: control.write(_control.line({"state": label})))
            component.health_status.add_heartbeat_listener(lambda: control.write(_beat_line(component)))
            routed = {event.id for event, _ in process_spec.routed}
            reports = itertools.count(1)
            component.run_listeners.append(
                lambda run: control.write(traces.run_line(run, next(reports))) if run.event.id in routed
                else None)
            control.write(_control.line({"state": component.lifecycle_state, "pid": os.getpid()}))
            running: set[asyncio.Task[None]] = set()
            reading = asyncio.ensure_future(_read_commands(commands, component, control, running, session))
            await _first(reading, stopped)
            # From here on the process ends, whatever hangs: Fast DDS 2.14 can deadlock destroying a
            # participant while it removes a peer that vanished (a SIGKILLed launcher), spinning
            # with the GIL held, so the deadline is faulthandler's C thread (it needs no GIL).
            faulthandler.dump_traceback_later(SHUTDOWN_DEADLINE_S, exit=True)
            if session.orphaned:  # that deadlock's case: whatever happens next, leave no segment
                session.files = await _shm.snapshot(os.getpid())
                _shm.remove_own_segments(session.files)
            for task in (reading, *running):  # shutting down: commands in flight end here
                task.cancel()
            await asyncio.gather(reading, *running, return_exceptions=True)
        finally:
            await component.aclose()
    control.close()
    return exit_code


def _beat_line(component: Any) -> bytes:
    """The heartbeat line with the component's report; the bare heartbeat when the report cannot
    be made (logged): a report must never cost the process its liveness."""
    try:
        encoded = _control.line({"beat": introspection.report(component)})
    except Exception:
        log.exception("the heartbeat report could not be made; a bare heartbeat is sent")
        return _control.BEAT
    return encoded if len(encoded) <= _control.LINE_LIMIT else _control.BEAT


def _report_config(component: Any, control: asyncio.WriteTransport) -> None:
    """Tell the launcher the component's configuration (after every accepted change), so that a
    respawn restores it; one that cannot be pickled is logged, and a respawn restores the last
    one reported."""
    try:
        state = spec.config_state(component)
    except ValueError as exc:
        log.error("%s; a respawn would restore the last configuration reported", exc)
        return
    control.write(_control.line({"config": state}))


async def _first(reading: asyncio.Task[None], stopped: asyncio.Event) -> None:
    """Until stdin ends (the reader returns) or a signal arrives."""
    waiting = asyncio.ensure_future(stopped.wait())
    try:
        await asyncio.wait({reading, waiting}, return_when=asyncio.FIRST_COMPLETED)
    finally:
        waiting.cancel()


async def _read_commands(commands: asyncio.StreamReader, component: Any, control: asyncio.WriteTransport,
                         running: set[asyncio.Task[None]], session: Session) -> None:
    """Run each command in a task of its own (a long restart does not hold the next line)."""
    while raw := await _control.next_line(commands, "the launcher's commands"):
        try:
            request = _control.parse(raw)
        except ValueError as exc:
            log.error("unreadable control line %r: %s", raw[:200], exc)
            continue
        if request.get("bye"):
            session.bye = True
            continue
        task = asyncio.ensure_future(_run_command(request, component, control))
        running.add(task)
        task.add_done_callback(running.discard)
    session.orphaned = not session.bye
    log.info("stdin closed%s: shutting down", "" if session.bye else " (the launcher is gone)")


async def _run_command(request: dict[str, Any], component: Any, control: asyncio.WriteTransport) -> None:
    reply: dict[str, Any] = {"reply": request.get("id")}
    op = request.get("op")
    try:
        if op not in _control.OPS:
            raise ValueError(f"unknown command {op!r} (known: {', '.join(sorted(_control.OPS))})")
        kwargs = request.get("kwargs", {})
        if op == "execute":  # the launcher's execute(): the methods execute_method runs, results crossed
            reply["result"] = await execute_method.reply(component, str(kwargs.get("name", "")),
                                                         str(kwargs.get("kwargs_json", "")))
        else:
            reply["result"] = await getattr(component, op)(**kwargs)
        if reply["result"] is False and component.transition_error:
            reply["why"] = component.transition_error
    except Exception as exc:
        log.exception("command %r failed", op)
        reply["error"] = f"{type(exc).__name__}: {exc}"
    encoded = _control.line(reply)
    if len(encoded) > _control.LINE_LIMIT:
        log.error("the reply to command %r is %d bytes, more than the control channel takes", op,
                  len(encoded))
        too_large = (f"its reply ({len(encoded)} bytes) is larger than the control channel's limit of "
                     f"{_control.LINE_LIMIT} bytes")
        encoded = _control.line({"reply": request.get("id"), "result": {
            "error": {"type": "ResultTooLarge", "message": too_large}}} if op == "execute" else {
            "reply": request.get("id"), "error": too_large})
    control.write(encoded)


if __name__ == "__main__":
    # as a forked child does: ROS is closed and the output flushed, so the interpreter's own
    # teardown (every module's finalisers, after the loop is gone) has nothing left to do
    os._exit(main())
