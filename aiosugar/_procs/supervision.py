"""The component processes of a launcher: spawning, supervision (respawn, liveness), shutdown.

Without a ``RespawnPolicy`` a process that dies stays dead (logged; its commands fail with
``ProcessExitedError``). With one (``Launcher.on_process_fail``), a process that exits non-zero
or is killed is spawned again, configured and activated again if it was active, with its routed
events (they travel in its spec); a process whose heartbeat stops for ``liveness_timeout``
seconds (hung, SIGSTOPped) is killed and handled the same way; heartbeats and run reports come
over each process's private control pipe, from the current process instance only. A process
given up on is reported on ``PROCESS_GIVEUP``.
"""

from __future__ import annotations

import asyncio
import functools
import logging
import os
from collections.abc import Awaitable, Callable, Coroutine
from typing import Any

from aiosugar_interfaces.msg import ComponentStatus

from aiosugar._core.exceptions import ProcessExitedError
from aiosugar._engine.topics import Topic
from aiosugar._procs import shm as _shm
from aiosugar._procs.fork_client import ForkServer
from aiosugar._procs.fork_server import PRELOAD
from aiosugar._procs.handle import ComponentProcess
from aiosugar._procs.liveness import Liveness
from aiosugar._procs.respawn import Respawner, RespawnPolicy
from aiosugar.ros.abc import RosNode

log = logging.getLogger("aiosugar.launcher")

#: ``exec`` starts every component process from scratch instead of forking it from the
#: launcher's template process (``fork``, the default; see ``aiosugar._procs.fork_server``)
SPAWN_ENV = "AIOSUGAR_SPAWN"

#: where a launcher reports a component process it gave up on: a component failure naming it in
#: ``src_components``, the reason in ``msg`` (relative: it resolves in the launcher's namespace)
PROCESS_GIVEUP = Topic("launcher/process_giveup", ComponentStatus)


class ComponentProcesses:
    """One ``ComponentProcess`` per multiprocess component, by name, and their supervision."""

    def __init__(self, specs: dict[str, bytes], policy: RespawnPolicy | None = None,
                 liveness_timeout: float | None = None, start_timeout: float = 60.0,
                 ready: Callable[[str], Awaitable[None]] | None = None,
                 preload: tuple[str, ...] = (),
                 respec: Callable[[str, str], bytes] | None = None,
                 on_change: Callable[[str, str], None] | None = None,
                 on_state: Callable[[str, str], None] | None = None) -> None:
        """``ready(name)`` is awaited, beside the activation, before a respawned process counts as
        back (the launcher's own bringup awaits it beside its activation phase). ``preload``: the
        modules of the component classes, which the fork server imports once for every child.
        ``respec(name, config)``: ``name``'s spec carrying configuration state ``config`` (what
        its process last reported), for its respawn; without it a respawn gets the first spec.
        ``on_change(name, what)`` is told, on the loop, when a process died unexpectedly and is
        to be respawned (``down``), when its new process is attached (``back``; configured and
        activated next, if it was active), or when it will not come back (``gone``: no respawn
        policy, exit code 0, or given up on). ``on_state(name, state)`` is told, on the loop, every
        ``lifecycle_state`` of ``name``'s current process (``ComponentProcess``'s ``on_state``;
        a replaced process's are not told)."""
        forking = specs and os.environ.get(SPAWN_ENV, "fork") == "fork"
        self._forkserver = ForkServer((*PRELOAD, *preload)) if forking else None
        self._start_timeout = start_timeout
        self._processes = {name: self._process(name, spec) for name, spec in specs.items()}
        self._policy = policy
        self._liveness_timeout = liveness_timeout
        self._ready = ready
        self._respec = respec
        #: names being started by ``start``: a respawn of theirs is started too
        self._starting: set[str] = set()
        #: per name with a respawn under way: settled when it is back or given up on
        self._comebacks: dict[str, asyncio.Future[None]] = {}
        self._on_change = on_change
        self._on_state = on_state
        self._respawner: Respawner | None = None
        self._liveness: Liveness | None = None
        self._giveup: Any = None
        self._run_sinks: dict[str, Callable[[dict[str, Any]], None]] = {}
        #: heartbeats and run reports that came from a replaced process, ignored
        self.stale_reports = 0
        #: per name, the respawns that came back
        self.respawned: dict[str, int] = {}
        #: kills, reaps and port snapshots under way (awaited on close)
        self._background: set[asyncio.Task[None]] = set()
        #: shared-memory files the processes used that were still there when they ended (the
        #: launcher sweeps those nobody uses once it is closed: see ``ComponentProcess.leftovers``)
        self.leftovers: set[str] = set()

    def prepare(self) -> None:
        """Start the fork server now, in the background (the first spawn waits for it)."""
        if self._forkserver is not None:
            self._forkserver.prestart()

    def _process(self, name: str, spec: bytes, config: str | None = None) -> ComponentProcess:
        launch = None if self._forkserver is None else functools.partial(self._forkserver.spawn, name)
        return ComponentProcess(name, spec, on_exit=self._exited, launch=launch,
                                command_timeout=self._start_timeout, config=config, on_beat=self._beat,
                                on_run=self._run, on_state=self._state_changed)

    def _state_changed(self, process: ComponentProcess, state: str) -> None:
        if self._on_state is not None and self._processes.get(process.name, process) is process:
            self._on_state(process.name, state)

    def on_runs(self, name: str, sink: Callable[[dict[str, Any], int], None]) -> None:
        """Hand the run reports of ``name``'s processes (current and respawned) to ``sink``, with
        the pid of the process that sent each."""
        self._run_sinks[name] = sink

    def _current(self, process: ComponentProcess) -> bool:
        """Whether ``process`` is its component's current process (a replaced one's last
        reports are ignored, counted in ``stale_reports``)."""
        if self._processes.get(process.name) is process:
            return True
        self.stale_reports += 1
        log.debug("component '%s': a report of its replaced process (pid %s) ignored", process.name,
                  process.pid)
        return False

    def _beat(self, process: ComponentProcess) -> None:
        if self._liveness is not None and self._current(process):
            self._liveness.beat(process.name)

    def _run(self, process: ComponentProcess, report: dict[str, Any]) -> None:
        sink = self._run_sinks.get(process.name)
        if sink is not None and self._current(process):
            sink(report, process.pid or 0)

    @property
    def respawns(self) -> bool:
        """Whether a process that dies is respawned (a ``RespawnPolicy`` was given)."""
        return self._policy is not None

    def __contains__(self, name: object) -> bool:
        return name in self._processes

    def __iter__(self) -> Any:
        return iter(self._processes)

    def __getitem__(self, name: str) -> ComponentProcess:
        """The current process of ``name`` (a respawn replaces it)."""
        return self._processes[name]

    def get(self, name: str, default: Any = None) -> Any:
        return self._processes.get(name, default)

    def supervise(self, node: RosNode, namespace: str) -> None:
        """Start supervising (respawn, liveness) from ``node``, the Monitor's."""
        if self._policy is not None:
            self._respawner = Respawner(self._policy, self._respawn, self._give_up)
            self._giveup = node.publisher(PROCESS_GIVEUP.name, PROCESS_GIVEUP.ros_msg_type, 10)
        if self._liveness_timeout is not None:
            self._liveness = Liveness(self._liveness_timeout, self._silent)

    async def spawn(self, name: str) -> None:
        """Start ``name``'s process; return once its component is attached."""
        await self._processes[name].spawn()
        if self._liveness is not None:
            self._liveness.watch(name)
        if self._respawner is not None:
            self._respawner.started(name)

    async def spawn_first(self, name: str) -> None:
        """``spawn`` for the bringup: with a respawn policy, a process that dies before it is
        attached is respawned like any other, and this returns once one is attached (or raises
        ``ProcessExitedError`` saying why it was given up on)."""
        process = self._processes[name]
        try:
            await self.spawn(name)
        except ProcessExitedError:
            if self._respawner is None:
                raise
            await self.until_back(name, process)

    async def start(self, name: str) -> bool:
        """Configure and activate ``name``'s process; True when ACTIVE, False when its component
        refused. With a respawn policy, a process that dies meanwhile (a crash in its first
        configure or activate) is respawned like any other and started again, until one is
        ACTIVE or it is given up on (``ProcessExitedError`` saying why). Unbounded: the caller
        bounds it (the launcher by ``activation_timeout``)."""
        self._starting.add(name)
        try:
            while True:
                process = self._processes[name]
                try:
                    return await process.start()
                except ProcessExitedError:
                    if self._respawner is None:
                        raise
                await self.until_back(name, process)
                if self._processes[name].lifecycle_state == "active":
                    return True
        finally:
            self._starting.discard(name)

    async def until_back(self, name: str, process: ComponentProcess) -> None:
        """Once ``process`` (``name``'s, which died) is replaced by a respawn that came back;
        ``ProcessExitedError`` when it is not respawned or is given up on."""
        comeback = self._comebacks.get(name)
        if comeback is not None:
            await asyncio.shield(comeback)
        elif self._processes[name] is process:
            raise ProcessExitedError(f"component '{name}' {process.how_it_ended}; it is not respawned")

    async def lifecycle(self, name: str, transition: str, *args: Any, **kwargs: Any) -> Any:
        """``start`` / ``stop`` / ``restart`` of ``name``'s current process."""
        return await getattr(self._processes[name], transition)(*args, **kwargs)

    def attempts(self, name: str) -> int:
        """Respawns of ``name`` in a row (0 without a respawn policy)."""
        return 0 if self._respawner is None else self._respawner.attempts(name)

    @property
    def budget(self) -> int | None:
        """The respawns in a row a process gets (``max_retries``); None without a respawn policy."""
        return None if self._policy is None else self._policy.max_retries

    def _exited(self, process: ComponentProcess) -> None:
        if self._liveness is not None:
            self._liveness.unwatch(process.name)
        if process.returncode != 0:
            self._track(self._note_ports())
        if self._respawner is None:
            self._tell(process.name, "gone")
            return
        if process.returncode == 0:
            log.error("component '%s' exited with code 0 without being asked: not respawned", process.name)
            self._tell(process.name, "gone")
            return
        comeback = self._comebacks.get(process.name)
        if comeback is None or comeback.done():
            self._comebacks[process.name] = asyncio.get_running_loop().create_future()
        self._tell(process.name, "down")
        self._respawner.failed(process.name, process.how_it_ended)

    def _tell(self, name: str, what: str) -> None:
        if self._on_change is not None:
            self._on_change(name, what)

    async def _note_ports(self) -> None:
        """A child that died uncleanly held the ports of every participant it talked to; this
        process talks to the same ones, so what it maps now is what to sweep at the end."""
        self.leftovers |= await _shm.snapshot(os.getpid())

    def _track(self, work: Coroutine[Any, Any, None]) -> None:
        task = asyncio.get_running_loop().create_task(work)
        self._background.add(task)
        task.add_done_callback(self._background.discard)

    def _silent(self, name: str) -> None:
        assert self._liveness is not None
        log.error("component '%s' sent no heartbeat for %g s: unresponsive, killing its process", name,
                  self._liveness.deadline)
        self._track(self._processes[name].kill())

    async def _respawn(self, name: str) -> None:
        old = self._processes[name]
        spec = old.spec if old.config is None or self._respec is None else self._respec(name, old.config)
        new = self._process(name, spec, old.config)  # the configuration its predecessor last had
        self._processes[name] = new
        self._track(self._reap(old))  # beside the new one: its shared-memory sweep takes a while
        activate = old.last_state == "active" or name in self._starting
        self._tell(name, "down")  # an earlier attempt's process (it failed to start) is going too
        try:
            async with asyncio.timeout(self._start_timeout):
                await self.spawn(name)
                self._tell(name, "back")  # a process again: what it is sent waits until it is active
                waits = [new.start()] if activate else []
                if self._ready is not None:
                    waits.append(self._ready(name))
                results = await asyncio.gather(*waits)
                if activate and not results[0]:
                    raise RuntimeError("it did not become ACTIVE again")
        except TimeoutError:
            raise TimeoutError(f"not {'ACTIVE' if activate else 'answering'} within {self._start_timeout} s "
                               f"(it is {new.lifecycle_state})") from None
        except ProcessExitedError:
            # the new process died while starting: its exit was reported like any other, so
            # this failure is already counted (counting it again ran two respawns at once)
            log.debug("component '%s' died while being respawned", name)
            return
        log.info("component '%s' respawned (pid %s), %s", name, new.pid, new.lifecycle_state)
        self.respawned[name] = self.respawned.get(name, 0) + 1
        comeback = self._comebacks.pop(name, None)
        if comeback is not None and not comeback.done():
            comeback.set_result(None)

    async def _reap(self, old: ComponentProcess) -> None:
        await old.aclose(0.0)  # it has exited: its last output, and its shared memory if it was killed
        self.leftovers |= old.leftovers

    def _give_up(self, name: str, why: str) -> None:
        comeback = self._comebacks.pop(name, None)
        if comeback is not None and not comeback.done():
            comeback.set_exception(ProcessExitedError(
                f"component '{name}' {why}; given up after {self.attempts(name)} respawn(s)"))
            comeback.exception()  # retrieved: nobody may be waiting for it
        self._tell(name, "gone")
        self._giveup.publish(ComponentStatus(status=ComponentStatus.STATUS_FAILURE_COMPONENT_LEVEL,
                                             msg=f"component '{name}' {why}; not respawned again",
                                             src_components=[name]))

    async def aclose(self, grace: float) -> dict[str, BaseException | int]:
        """Stop supervising, then shut every process down; per name, its exit code or error."""
        if self._respawner is not None:
            await self._respawner.aclose()
        for name, comeback in self._comebacks.items():
            if not comeback.done():
                comeback.set_exception(ProcessExitedError(f"component '{name}': the launcher is "
                                                          "shutting down (no more respawns)"))
                comeback.exception()
        self._comebacks.clear()
        if self._liveness is not None:
            self._liveness.close()
        await asyncio.gather(*self._background, return_exceptions=True)
        for process in self._processes.values():  # the ports a killed peer left stuck, if any
            if process.pid is not None and process.returncode is None:
                self.leftovers |= await _shm.snapshot(process.pid)
        names = list(self._processes)
        results = await asyncio.gather(*(self._processes[name].aclose(grace) for name in names),
                                       return_exceptions=True)
        for process in self._processes.values():
            self.leftovers |= process.leftovers
        if self._forkserver is not None:
            await self._forkserver.aclose()
        return dict(zip(names, results, strict=True))
