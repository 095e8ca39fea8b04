"""The Launcher: declares the system (components, events, actions), routes it, brings it up.

Components run in the launcher's process (``multiprocessing=False``) or one per child process
(``multiprocessing=True``: ``python -m aiosugar.process``, see ``aiosugar.supervisor``). Either
way the recipe talks to them the same way: lifecycle actions, ``execute`` (through the
component's ``execute_method`` service for a child) and ``wait_for`` (through its action traces).
"""

from __future__ import annotations

import asyncio
import dataclasses
import functools
import logging
import os
import signal
from collections.abc import Awaitable, Iterable, Sequence
from typing import Any

from aiosugar_interfaces.srv import ExecuteMethod

from . import _shm, execute_method, spec
from ._log import LOG_LEVELS, set_node_log_level
from ._numbers import is_positive_finite
from .action import Action
from .actions import ShutdownAction
from .component import BaseComponent
from .errors import EngineStoppedError, ProcessExitedError
from .events import Event
from .monitor import Monitor, bridge_event
from .outcomes import EventRun
from .processes import PROCESS_GIVEUP, ComponentProcesses
from .respawn import RespawnPolicy
from .ros import Bridge
from .routing import MONITOR_NODE, Route, RoutingPlan, component_of, lifecycle_target, route
from .topics import resolve_name
from .traces import RemoteRuns

log = logging.getLogger("aiosugar.launcher")

#: seconds a component process gets to shut down before it is signalled
PROCESS_GRACE_S = 10.0
#: seconds a first call to a new process waits before it is sent again
_PING_TIMEOUT_S = 0.25


class Launcher:
    """``async with launcher:`` starts the bridge and the Monitor, starts the components (attached
    here, or each in a process of its own), configures and activates those to activate
    (concurrently, within ``activation_timeout`` seconds, default 60), and on exit shuts every
    component down and reaps every process. ``bringup()`` does the same, blocking until
    SIGINT/SIGTERM (uvloop when installed). ``config_file`` configures every component that has
    none of its own (its section, over the common ``/**`` one)."""

    #: a component process given up on (see ``on_process_fail``): a ``ComponentStatus`` naming it
    PROCESS_GIVEUP = PROCESS_GIVEUP

    def __init__(self, namespace: str = "", config_file: str | None = None,
                 activation_timeout: float | None = None) -> None:
        self.namespace = namespace
        self.config_file = config_file
        if activation_timeout is not None and not is_positive_finite(activation_timeout):
            raise ValueError(f"activation_timeout must be a positive number of seconds, "
                             f"not {activation_timeout!r}")
        self.activation_timeout = 60.0 if activation_timeout is None else activation_timeout
        self._components: list[BaseComponent] = []
        self._to_activate: list[BaseComponent] = []
        self._in_child: set[str] = set()
        self._events_actions: dict[Event, list[Action]] = {}
        self._log_levels: dict[str, str] = {}
        self._bridge: Bridge | None = None
        self._monitor: Monitor | None = None
        self._processes = ComponentProcesses({})
        self._respawn_policy: RespawnPolicy | None = None
        self._liveness_timeout: float | None = None
        self._remote_runs: dict[str, RemoteRuns] = {}
        self._execute_clients: dict[str, Any] = {}
        #: callable event id → its events on the component side of bridges
        self._bridged: dict[str, list[Event]] = {}
        #: callable events whose only Monitor action is the bridge signal
        self._signal_only: set[str] = set()
        #: set by the ``shutdown`` action; ``bringup()`` returns when it is
        self.shutdown_requested = asyncio.Event()

    def add_pkg(self, components: Sequence[BaseComponent], events_actions: dict[Event, Any] | None = None,
                multiprocessing: bool = False, activate_all_components_on_start: bool = True,
                components_to_activate_on_start: Sequence[BaseComponent] | None = None,
                ros_log_level: str | None = None) -> None:
        """Add components (and events with their actions); refused at once if it cannot work.
        With ``multiprocessing=True`` each of these components runs in a process of its own."""
        if ros_log_level is not None and ros_log_level.lower() not in LOG_LEVELS:
            raise ValueError(f"ros_log_level must be one of {', '.join(LOG_LEVELS)}, not {ros_log_level!r}")
        known = {component.node_name for component in self._components}
        for component in components:
            if not isinstance(component, BaseComponent):
                raise TypeError(f"add_pkg: expected components, not {component!r}")
            if component.node_name in known:
                raise ValueError(f"add_pkg: two components are named '{component.node_name}'")
            known.add(component.node_name)
        to_activate = list(components_to_activate_on_start if components_to_activate_on_start is not None
                           else components if activate_all_components_on_start else [])
        for component in to_activate:
            if component not in components:
                name = getattr(component, "node_name", component)
                raise ValueError(f"add_pkg: '{name}' is to be activated but is not among this call's "
                                 "components")
        for component in components:
            if ros_log_level is not None:
                self._log_levels[component.node_name] = ros_log_level.lower()
            if multiprocessing:
                self._in_child.add(component.node_name)
            if self.config_file is not None and component.config_file is None:
                component.config_file = self.config_file
                component.config = component.config.updated_from_file(self.config_file, component.node_name)
        self._components.extend(components)
        self._to_activate += [component for component in to_activate if component not in self._to_activate]
        for event, actions in (events_actions or {}).items():
            self.on(event, actions)

    def on(self, event: Event, action_or_list: Action | Iterable[Action]) -> None:
        """Run the action(s) when ``event`` fires (merged with earlier ones for the same event)."""
        actions = [action_or_list] if isinstance(action_or_list, Action) else list(action_or_list)
        self._events_actions.setdefault(event, []).extend(actions)

    def routing(self) -> RoutingPlan:
        """Who watches which event and runs which action (raises for what cannot be routed)."""
        return route(self._events_actions, self._components)

    def on_process_fail(self, max_retries: int = 3, backoff: float = 0.5, stable_period: float = 30.0,
                        liveness_timeout: float | None = 5.0) -> None:
        """Respawn component processes that exit non-zero or are killed by a signal: after
        ``backoff``, then twice as long each time, at most ``max_retries`` times in a row (the
        budget comes back after ``stable_period`` s of running); configured and activated again
        if they were active, with their routed events. A process whose heartbeat stops for
        ``liveness_timeout`` s (hung, stopped) is killed and respawned the same way. A process
        given up on is reported on ``Launcher.PROCESS_GIVEUP`` (write an event on it)."""
        if liveness_timeout is not None and not is_positive_finite(liveness_timeout):
            raise ValueError(f"liveness_timeout must be a positive number of seconds or None, "
                             f"not {liveness_timeout!r}")
        self._respawn_policy = RespawnPolicy(max_retries, backoff, stable_period)
        self._liveness_timeout = liveness_timeout

    @property
    def monitor(self) -> Monitor | None:
        """The Monitor while the launcher runs (its ``node`` is the recipe's node in the main process)."""
        return self._monitor

    async def __aenter__(self) -> Launcher:
        if spec.importing_main():
            raise RuntimeError("a component process is importing the recipe to find its classes, and the "
                               "recipe starts a launcher at import: put that under "
                               "'if __name__ == \"__main__\":'")
        plan = self.routing()  # every routing error before anything starts
        routed = self._component_routes(plan)
        in_child = [component for component in self._components if component.node_name in self._in_child]
        specs = {component.node_name: spec.encode(spec.ProcessSpec(
                     component, routed[component.node_name], self.namespace,
                     self._log_levels.get(component.node_name)))
                 for component in in_child}
        modules = {type(component).__module__ for component in in_child} - {"__main__"}
        self._processes = ComponentProcesses(specs, self._respawn_policy, self._liveness_timeout,
                                             self.activation_timeout, ready=self._answering,
                                             preload=tuple(sorted(modules)),
                                             on_change=self._process_changed)
        self._processes.prepare()  # the fork server imports while the launcher starts its bridge
        bridge = Bridge()
        try:
            await bridge.start()
        except BaseException:
            self._processes, processes = ComponentProcesses({}), self._processes
            await processes.aclose(PROCESS_GRACE_S)
            raise
        self._bridge = bridge
        try:
            self._monitor = Monitor(bridge, self._bound(plan), self.namespace)
            self._watch_remote_runs(routed)
            self._processes.supervise(self._monitor.node, self.namespace)
            try:
                async with asyncio.timeout(self.activation_timeout), asyncio.TaskGroup() as group:
                    for name in self._processes:
                        group.create_task(self._processes.spawn(name))
                    for component in self._components:
                        if component.node_name not in self._in_child:
                            group.create_task(self._attach(component, routed[component.node_name]))
            except TimeoutError:
                late = [name for name in self._processes
                        if self._processes[name].lifecycle_state == "spawning"]
                raise TimeoutError(f"component processes not started within {self.activation_timeout} s: "
                                   f"{', '.join(late)}") from None
            await self._monitor.__aenter__()
            await asyncio.gather(self._activate(self._to_activate), self._all_answering())
        except BaseException:
            await self.__aexit__(None, None, None)
            raise
        return self

    def _process_changed(self, name: str, what: str) -> None:
        """A component process died (``down``), is back after a respawn, or is ``gone``: the
        Monitor's bridges to it hold, resend or drop their triggers (see ``aiosugar.delivery``)."""
        monitor = self._monitor
        if monitor is not None:
            getattr(monitor, f"component_{what}")(name)

    def _component_routes(self, plan: RoutingPlan) -> dict[str, list[tuple[Event, list[Action]]]]:
        """Per component, the events it watches: its topic events and its side of each bridge."""
        routed = {name: [(r.event, list(r.actions)) for r in routes]
                  for name, routes in plan.components.items()}
        self._bridged = {}
        for link in plan.bridges:
            component_event = bridge_event(link)
            self._bridged.setdefault(link.event.id, []).append(component_event)
            routed[link.component].append((component_event, list(link.actions)))
        self._signal_only = {link.event.id for link in plan.bridges} - {
            r.event.id for r in (*plan.monitor, *plan.launcher)}
        return routed

    def _bound(self, plan: RoutingPlan) -> RoutingPlan:
        """The plan with the Launcher's actions bound (see ``_bound_here``)."""
        routes = [Route(r.event, tuple(map(self._bound_here, r.actions))) for r in plan.launcher]
        return dataclasses.replace(plan, launcher=routes)

    def _bound_here(self, action: Action) -> Action:
        """``action`` bound to what runs it here: ``shutdown`` to this launcher, a lifecycle
        action of a component process to that process."""
        if isinstance(action, ShutdownAction):
            return Action(self.request_shutdown, name=action.name)
        target = lifecycle_target(action)
        if target is None or target[0] not in self._processes:
            return action
        name, transition = target
        return Action(functools.partial(self._processes.lifecycle, name, transition), args=action.args,
                      kwargs=action.kwargs, timeout=action.timeout, name=action.name)

    def _watch_remote_runs(self, routed: dict[str, list[tuple[Event, list[Action]]]]) -> None:
        """Trace subscriptions and ``execute_method`` clients for each process, made before it
        starts: Fast DDS drops a response to a client the server has not discovered yet."""
        assert self._monitor is not None
        for name in self._processes:
            service = resolve_name(f"{name}/execute_method", self.namespace or "/", name)
            self._execute_clients[name] = self._monitor.node.client(ExecuteMethod, service)
            if routed[name]:
                topic = resolve_name("~/action_trace", self.namespace or "/", name)
                events = {event.id: (event, len(actions)) for event, actions in routed[name]}
                self._remote_runs[name] = RemoteRuns(self._monitor.node, topic, events)

    async def _all_answering(self) -> None:
        try:
            async with asyncio.timeout(self.activation_timeout):
                await asyncio.gather(*(self._answering(name) for name in self._processes))
        except TimeoutError:
            raise TimeoutError(f"component processes not answering execute_method within "
                               f"{self.activation_timeout} s") from None

    async def _answering(self, name: str) -> None:
        """Until the new process answers on ``execute_method``: Fast DDS drops a response to a
        client whose reader the (new) server has not matched yet, so a first call made at once
        could wait forever. An empty name is refused at once, so this is a harmless ping."""
        assert self._monitor is not None
        while True:
            try:
                await self._monitor.node.call(self._execute_clients[name], ExecuteMethod.Request(),
                                              timeout=_PING_TIMEOUT_S)
                self._processes[name].answering.set()
                return
            except TimeoutError:
                process = self._processes[name]
                if process.returncode is not None:
                    if self._processes.respawns:  # its respawn waits for the new process to answer
                        log.info("component '%s' %s before it answered; it is respawned", name,
                                 process.how_it_ended)
                        return
                    raise ProcessExitedError(f"component '{name}' {process.how_it_ended} "
                                             "before it answered") from None
                log.debug("component '%s' not answering execute_method yet", name)

    async def _attach(self, component: BaseComponent, routed: list[tuple[Event, list[Action]]]) -> None:
        assert self._bridge is not None
        node = await component.attach(self._bridge, self.namespace, routed)
        if component.node_name in self._log_levels:
            set_node_log_level(node, self._log_levels[component.node_name])

    def _host(self, component: BaseComponent) -> Any:
        """What runs ``component``'s lifecycle: its process, or the component itself."""
        return self._processes.get(component.node_name, component)

    async def _activate(self, components: Sequence[BaseComponent]) -> None:
        hosts = [self._host(component) for component in components]
        try:
            async with asyncio.timeout(self.activation_timeout), asyncio.TaskGroup() as group:
                starts = [group.create_task(host.start()) for host in hosts]
            started = [start.result() for start in starts]
        except TimeoutError:
            waiting = [component.node_name for component, host in zip(components, hosts, strict=True)
                       if host.lifecycle_state != "active"]
            raise TimeoutError(f"components not ACTIVE within {self.activation_timeout} s: "
                               f"{', '.join(waiting)}") from None
        failed = [c.node_name for c, ok in zip(components, started, strict=True) if not ok]
        if failed:
            raise RuntimeError(f"components failed to activate: {', '.join(failed)}")

    async def __aexit__(self, *exc_info: Any) -> None:
        """Stop the Monitor first (no action may start a component being shut down), then the
        components and their processes, and close the bridge whatever failed before."""
        try:
            if self._monitor is not None:
                monitor, self._monitor = self._monitor, None
                await monitor.__aexit__(None, None, None)
        finally:
            for runs in self._remote_runs.values():
                runs.close()
            self._remote_runs.clear()
            self._execute_clients.clear()
            local = [c for c in self._components if c.node_name not in self._processes]
            detached, closed = await asyncio.gather(
                asyncio.gather(*(c.detach() for c in local), return_exceptions=True),
                self._processes.aclose(PROCESS_GRACE_S))
            results = {**dict(zip((c.node_name for c in local), detached, strict=True)), **closed}
            for name, result in results.items():
                if isinstance(result, BaseException):
                    log.error("component '%s' did not shut down cleanly: %r", name, result)
            leftovers, self._processes = self._processes.leftovers, ComponentProcesses({})
            if leftovers:
                # a killed child never released the ports it used, so their owners (this process
                # among them) cannot delete them on close: sweep what we mapped once we are closed
                leftovers |= await _shm.snapshot(os.getpid())
            if self._bridge is not None:
                bridge, self._bridge = self._bridge, None
                await bridge.aclose()
            if leftovers:
                removed = await _shm.sweep(leftovers)
                log.info("removed %d shared-memory file(s) left by killed component processes", len(removed))

    def _waits(self, event: Event, timeout: float | None, owner: str | None) -> list[Awaitable[EventRun]]:
        """A wait for the next run of ``event``'s actions at each running owner (or just ``owner``),
        by the event it knows it by (a callable event's component side is its bridge event; the
        Monitor's bridge signal alone is not a run of the event's actions)."""
        known = (event, *self._bridged.get(event.id, ()))
        waits: list[Awaitable[EventRun]] = []
        monitor = self._monitor
        if (monitor is not None and owner in (None, MONITOR_NODE) and event.id not in self._signal_only
                and monitor.engine.watches(event)):
            waits.append(monitor.engine.wait_for(event, timeout))
        for component in self._components:
            if component.node_name not in self._processes and owner in (None, component.node_name):
                waits += [component.wait_for(e, timeout) for e in known if component.watches(e)]
        for name, runs in self._remote_runs.items():
            if owner in (None, name):
                waits += [runs.wait_for(e.id, timeout) for e in known if runs.watches(e.id)]
        return waits

    async def wait_for(self, event: Event, timeout: float | None = None,
                       owner: str | None = None) -> EventRun:
        """The next run of ``event``'s actions, from the first owner that completes one, or from
        ``owner`` (a component's name, or ``"monitor"`` for the Monitor and the Launcher's
        actions). An owner in a child process reports its runs through its action traces."""
        watchers = self._waits(event, timeout, owner)
        if not watchers:
            where = "any running owner" if owner is None else f"'{owner}'"
            raise ValueError(f"event '{event.name}' is not watched by {where}")
        waits = {asyncio.ensure_future(wait) for wait in watchers}
        try:
            while True:
                done, waits = await asyncio.wait(waits, return_when=asyncio.FIRST_COMPLETED)
                for wait in done:
                    if not isinstance(wait.exception(), EngineStoppedError) or not waits:
                        return wait.result()  # an owner that stopped: wait for the others
        finally:
            for wait in waits:
                wait.cancel()

    def request_shutdown(self) -> bool:
        """Ask for the system to shut down (what ``actions.shutdown()`` runs): ``bringup()``
        returns; ``async with`` users await ``shutdown_requested``."""
        log.info("shutdown requested")
        self.shutdown_requested.set()
        return True

    async def execute(self, action: Action, timeout: float | None = None) -> Any:
        """Run ``action`` now, where it belongs, and return its result (raise its error): a
        component action of a component process through its ``execute_method`` service (the
        action's static arguments as JSON), anything else here. ``timeout`` (or the action's own)
        bounds a call to another process."""
        if self._monitor is None:
            raise RuntimeError("the launcher is not running: use 'async with launcher' first")
        action = self._bound_here(action)
        name = component_of(action)
        if name in self._processes:
            return await self._execute_remote(name, action, timeout or action.timeout)
        outcome = await self._monitor.engine.execute(action)
        if outcome.error is not None:
            raise outcome.error
        return outcome.result

    async def _execute_remote(self, name: str, action: Action, timeout: float | None) -> Any:
        assert self._monitor is not None
        request = execute_method.request_for(action)
        process = self._processes[name]
        call = asyncio.ensure_future(self._call_when_answering(process, request, timeout))
        exited = asyncio.ensure_future(process.exited())
        try:
            await asyncio.wait({call, exited}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            exited.cancel()
        if not call.done():
            call.cancel()
            raise ProcessExitedError(f"component '{name}' exited while running '{action.name}'")
        return execute_method.result_of(call.result(), name, request.name)

    async def _call_when_answering(self, process: Any, request: ExecuteMethod.Request,
                                   timeout: float | None) -> ExecuteMethod.Response:
        """Send ``request`` once the process has answered a ping (see ``_answering``)."""
        assert self._monitor is not None
        await process.answering.wait()  # raced with the process's exit by the caller
        return await self._monitor.node.call(self._execute_clients[process.name], request, timeout=timeout)

    def bringup(self) -> None:
        """Run until SIGINT or SIGTERM (blocking; uvloop when installed); a signal during the
        bringup itself shuts down what was started and returns."""
        try:
            import uvloop

            runner = asyncio.Runner(loop_factory=uvloop.new_event_loop)
        except ImportError:
            runner = asyncio.Runner()
        with runner:
            runner.run(self._serve())

    async def _serve(self) -> None:
        task = asyncio.current_task()
        assert task is not None
        loop = asyncio.get_running_loop()
        signalled: list[int] = []

        def on_signal(signum: int) -> None:
            if not signalled:
                log.info("%s: shutting down", signal.Signals(signum).name)
                task.cancel()
            signalled.append(signum)

        for signum in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(signum, on_signal, signum)
        try:
            async with self:
                log.info("launcher up: %d component(s)", len(self._components))
                await self.shutdown_requested.wait()  # or a signal cancels this task
        except asyncio.CancelledError:
            if not signalled:
                raise
            task.uncancel()
        finally:
            for signum in (signal.SIGINT, signal.SIGTERM):
                loop.remove_signal_handler(signum)
