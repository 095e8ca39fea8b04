"""The Launcher: declares the system (components, events, actions), routes it, brings it up.

Components run in the launcher's process (``multiprocessing=False``) or one per child process
(``multiprocessing=True``: ``python -m aiosugar._procs.child``, see ``aiosugar._procs.handle``).
Either
way the recipe talks to them the same way: lifecycle actions, ``execute`` (through the
component's ``execute_method`` handler, over the private control channel of a child) and ``wait_for``
(through the runs a child reports on that channel).

This module is longer than most because bringup and shutdown are one ordered sequence (routing,
Monitor, processes, attach, activate, name check; the reverse on the way down) that reads best in
one place; supervision, respawn, liveness and remote runs live in ``aiosugar._procs``.
"""

from __future__ import annotations

import asyncio
import functools
import logging
import os
import time
import types
from collections.abc import AsyncIterator, Awaitable, Callable, Iterable, Mapping, Sequence
from typing import Any

from aiosugar_interfaces.srv import Describe, ExecuteMethod

from aiosugar._component import declared, execute_method, introspection, results
from aiosugar._component.component import BaseComponent
from aiosugar._component.decorators import check_exposed
from aiosugar._component.introspection import ComponentSnapshot
from aiosugar._component.system_actions import ComponentMethodAction, ShutdownAction
from aiosugar._core.checks import is_positive_finite
from aiosugar._core.exceptions import BringupError, NameConflictError, ProcessExitedError
from aiosugar._core.log import LOG_LEVELS
from aiosugar._core.logs import configure_default_logging, current_settings
from aiosugar._core.resources import AsyncResource
from aiosugar._core.signals import run
from aiosugar._engine.action import Action
from aiosugar._engine.events import Event
from aiosugar._engine.introspection import reply as introspection_reply
from aiosugar._engine.outcomes import EventRun
from aiosugar._engine.owner import Owner
from aiosugar._engine.topics import resolve_name
from aiosugar._launch.inspection import Declaration, system_view
from aiosugar._launch.monitor import Monitor, bridge_event
from aiosugar._launch.routing import MONITOR_NODE, RoutingPlan, component_of, lifecycle_target, route
from aiosugar._launch.runs import SystemRuns
from aiosugar._procs import shm as _shm
from aiosugar._procs import spec
from aiosugar._procs.remote_runs import RemoteRuns
from aiosugar._procs.respawn import RespawnPolicy
from aiosugar._procs.supervision import PROCESS_GIVEUP, ComponentProcesses
from aiosugar.ros import Bridge, ServerLostError
from aiosugar.ros.executors import DEFAULT_EXECUTOR, ExecutorKind, check_executor_kind
from aiosugar.ros.names import normalize_namespace

log = logging.getLogger("aiosugar.launcher")

#: seconds a component process gets to shut down before it is signalled
PROCESS_GRACE_S = 10.0
#: seconds a first call to a new process waits before it is sent again
_PING_TIMEOUT_S = 0.25
#: seconds the bringup listens to the ROS graph for nodes of the launcher's names before it
#: starts anything (from its bridge's start; the fork server starts meanwhile). An existing node
#: is seen within ~0.4 s on loopback, default discovery too, unless a discovery reply is lost
NAME_CHECK_S = 1.0
#: seconds a node of a conflicting name gets to answer its parameter services
NAME_PROBE_S = 1.0


class Launcher(AsyncResource):
    """``async with launcher:`` starts the bridge and the Monitor, starts the components (attached
    here, or each in a process of its own), configures and activates those to activate
    (concurrently, within ``activation_timeout`` seconds, default 60), and on exit shuts every
    component down and reaps every process. A bringup that fails shuts down what it started and
    raises one ``BringupError`` naming the component(s) and why, in one line (with
    ``on_process_fail`` a process that dies during the bringup is respawned like any other
    first, and the bringup waits for it). ``bringup()`` does the same, blocking until
    SIGINT/SIGTERM (uvloop when installed). ``config_file`` configures every component that has
    none of its own (its section, over the common ``/**`` one), wherever it runs: it becomes the
    component's ``config_file``, read again on every configure. ``namespace`` is made absolute
    (a relative one is taken from the root, as ROS takes it); an invalid one raises rclpy's
    ``InvalidNamespaceException``. The declaration is read by ``async with``: declaring more
    while the launcher runs raises ``RuntimeError``. ``executor`` is the bridge executor
    kind of the launcher and of every component process (``"waitset"``, ``"events"`` or
    ``"single"``, see ``Bridge``); any other value raises ``ValueError`` here."""

    #: a component process given up on (see ``on_process_fail``): a ``ComponentStatus`` naming it
    PROCESS_GIVEUP = PROCESS_GIVEUP

    def __init__(self, namespace: str = "", config_file: str | None = None,
                 activation_timeout: float | None = None, executor: ExecutorKind = DEFAULT_EXECUTOR) -> None:
        self._running = False
        self.namespace = namespace
        #: the executor kind of the launcher's bridge and of every component process's bridge
        self.executor: ExecutorKind = check_executor_kind(executor)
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
        #: every run of every owner, from the moment the system starts (a new one per start)
        self._runs = SystemRuns()
        #: the run listeners this launcher added to its in-process components
        self._run_listeners: list[tuple[BaseComponent, Callable[[EventRun], None]]] = []
        self._specs: dict[str, spec.ProcessSpec] = {}
        #: per component process, its spec as first sent (a respawn's is that, with a config state)
        self._encoded: dict[str, bytes] = {}
        self._execute_clients: dict[str, Any] = {}
        #: callable event id → its events on the component side of bridges
        self._bridged: dict[str, list[Event]] = {}
        #: set by the ``shutdown`` action; ``bringup()`` returns when it is
        self.shutdown_requested = asyncio.Event()
        #: the static part of ``describe_system`` (the routing view), made once at the start
        self._routing_view: dict[str, Any] = {}
        self._started_at = 0.0
        #: called on the loop with ``(component, state)`` at each state a component takes while
        #: the launcher runs (see ``_tell_state``); append before ``async with`` or at any time
        self.state_listeners: list[Callable[[str, str], None]] = []

    @property
    def namespace(self) -> str:
        """The namespace of every node of the system (absolute: ``robot`` and ``a/b`` are taken
        from the root, as ROS takes them, so ``/robot`` and ``/a/b``; ``""`` is ``/``); an invalid
        one raises rclpy's ``InvalidNamespaceException`` when it is set."""
        return self._namespace

    @namespace.setter
    def namespace(self, namespace: str) -> None:
        self._namespace = normalize_namespace(namespace)

    def __setattr__(self, name: str, value: Any) -> None:
        if not name.startswith("_"):
            self._refuse_while_running(f"set its {name}")
        super().__setattr__(name, value)

    def _refuse_while_running(self, what: str) -> None:
        """The declaration is read once, by ``async with``: a change while it runs is refused."""
        if self.__dict__.get("_running"):
            raise RuntimeError(f"the launcher is running: {what} before 'async with launcher' (or "
                               "bringup()), or in a launcher of its own")

    def add_pkg(self, components: Sequence[BaseComponent], events_actions: dict[Event, Any] | None = None,
                multiprocessing: bool = False, activate_all_components_on_start: bool = True,
                components_to_activate_on_start: Sequence[BaseComponent] | None = None,
                ros_log_level: str | None = None) -> None:
        """Add components (and events with their actions); refused at once if it cannot work,
        and while the launcher runs (``RuntimeError``: it starts what it was given by then).
        With ``multiprocessing=True`` each of these components runs in a process of its own."""
        self._refuse_while_running("add components")
        if ros_log_level is not None and ros_log_level.lower() not in LOG_LEVELS:
            raise ValueError(f"ros_log_level must be one of {', '.join(LOG_LEVELS)}, not {ros_log_level!r}")
        known = {component.node_name for component in self._components}
        for component in components:
            if not isinstance(component, BaseComponent):
                raise TypeError(f"add_pkg: expected components, not {component!r}")
            if component.node_name in known:
                raise ValueError(f"add_pkg: two components are named '{component.node_name}'")
            if component.node_name == MONITOR_NODE:
                raise ValueError(f"add_pkg: a component cannot be named '{MONITOR_NODE}': the Monitor's "
                                 "node is")
            known.add(component.node_name)
        for event, actions in (events_actions or {}).items():  # refused before anything is added
            _check_exposed(event, actions)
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
                component.config = component._config_from_file(self.config_file)
        self._components.extend(components)
        self._to_activate += [component for component in to_activate if component not in self._to_activate]
        for event, actions in (events_actions or {}).items():
            self.on(event, actions)

    def on(self, event: Event, action_or_list: Action | Iterable[Action]) -> None:
        """Run the action(s) when ``event`` fires (merged with earlier ones for the same event). A
        component's method that is not decorated with ``@component_action`` is refused here
        (``TypeError``), wherever the component is to run; ``RuntimeError`` while the launcher
        runs (its routing is made by ``async with``)."""
        self._refuse_while_running("add events")
        actions = _check_exposed(event, action_or_list)
        self._events_actions.setdefault(event, []).extend(actions)

    def routing(self) -> RoutingPlan:
        """Who watches which event and runs which action (raises for what cannot be routed)."""
        return route(self._events_actions, self._components)

    def _declaration(self) -> Declaration:
        """What this launcher declares, as it stands (copies; nothing routed or started): what
        ``aiosugar inspect`` reads with ``routing()``."""
        return Declaration(self.namespace, tuple(self._components), frozenset(self._in_child),
                           frozenset(c.node_name for c in self._to_activate),
                           {event: tuple(actions) for event, actions in self._events_actions.items()})

    def on_process_fail(self, max_retries: int = 3, backoff: float = 0.5, stable_period: float = 30.0,
                        liveness_timeout: float | None = 5.0) -> None:
        """Respawn component processes that exit non-zero or are killed by a signal: after
        ``backoff``, then twice as long each time, at most ``max_retries`` times in a row (the
        budget comes back after ``stable_period`` s of running); configured and activated again
        if they were active, with their routed events. A process whose heartbeat stops for
        ``liveness_timeout`` s (hung, stopped) is killed and respawned the same way. A process
        given up on is reported on ``Launcher.PROCESS_GIVEUP`` (write an event on it).
        ``RuntimeError`` while the launcher runs."""
        self._refuse_while_running("set its respawn policy")
        if liveness_timeout is not None and not is_positive_finite(liveness_timeout):
            raise ValueError(f"liveness_timeout must be a positive number of seconds or None, "
                             f"not {liveness_timeout!r}")
        self._respawn_policy = RespawnPolicy(max_retries, backoff, stable_period)
        self._liveness_timeout = liveness_timeout

    @property
    def monitor(self) -> Monitor | None:
        """The Monitor while the launcher runs (its ``node`` is the recipe's node in the main process)."""
        return self._monitor

    async def start(self) -> None:
        """Bring the system up (what entering ``async with`` does; see the class docstring)."""
        if spec.importing_main():
            raise RuntimeError("a component process is importing the recipe to find its classes, and the "
                               "recipe starts a launcher at import: put that under "
                               "'if __name__ == \"__main__\":'")
        if self._running:
            raise RuntimeError("the launcher is running already")
        plan = self.routing()  # every routing error before anything starts
        self._running = True
        try:
            return await self._start(plan)
        except BaseException:
            for component in self._components:
                component._runs_elsewhere(False)
            self._running = False
            raise

    async def _start(self, plan: RoutingPlan) -> Launcher:
        routed = self._component_routes(plan)
        in_child = [component for component in self._components if component.node_name in self._in_child]
        logging_level, log_format = current_settings()
        self._specs = {component.node_name: spec.ProcessSpec(
                           component, routed[component.node_name], self.namespace,
                           self._log_levels.get(component.node_name), executor=self.executor,
                           logging_level=logging_level, log_format=log_format)
                       for component in in_child}
        specs = {name: spec.encode(process_spec) for name, process_spec in self._specs.items()}
        self._encoded = specs
        for component in in_child:  # from now on its declaration: what is set on it is refused
            component._runs_elsewhere(True, functools.partial(self._process_state, component.node_name))
        # a module loaded from a file under a name of its own is loaded by each child from its file
        modules = {type(component).__module__ for component in in_child} - {"__main__", *spec.file_modules()}
        self._processes = ComponentProcesses(specs, self._respawn_policy, self._liveness_timeout,
                                             self.activation_timeout, ready=self._answering,
                                             preload=tuple(sorted(modules)), respec=self._respec,
                                             on_change=self._process_changed, on_state=self._tell_state)
        self._processes.prepare()  # the fork server imports while the launcher starts its bridge
        zombies = asyncio.ensure_future(_shm.sweep_zombies())  # what killed participants left
        bridge = Bridge(executor=self.executor)
        try:
            await bridge.start()
            discovering_since = asyncio.get_running_loop().time()
            removed = await zombies
            if removed:
                log.info("removed %d shared-memory file(s) of dead participants", len(removed))
        except BaseException:
            zombies.cancel()
            self._processes, processes = ComponentProcesses({}), self._processes
            await processes.aclose(PROCESS_GRACE_S)
            raise
        self._bridge = bridge
        log.info("bringing up %d component(s), %d in processes of their own", len(self._components),
                 len(in_child))
        try:
            await self._check_names(bridge, discovering_since)
            self._monitor = Monitor(bridge, plan, self.namespace, rebind=self._bound_here,
                                    on_run=functools.partial(self._runs.ran, MONITOR_NODE))
            self._routing_view = system_view(self._declaration(), plan)
            self._started_at = time.monotonic()
            self._monitor.node.serve(Describe, f"{MONITOR_NODE}/describe_system", self._describe_system)
            self._watch_remote_runs(routed)
            self._processes.supervise(self._monitor.node, self.namespace)
            attaching = [(name, self._processes.spawn_first(name)) for name in self._processes]
            attaching += [(c.node_name, self._attach(c, routed[c.node_name])) for c in self._components
                          if c.node_name not in self._in_child]
            await self._each(attaching, "not started")
            await self._monitor.start()
            await self._each([*((c.node_name, self._activated(c)) for c in self._to_activate),
                              *((name, self._answering(name)) for name in self._processes)], "not ACTIVE")
        except BaseException:
            await self.aclose()
            raise
        states = [f"{c.node_name} ({self._state_of(c.node_name)})" for c in self._components]
        log.info("up: %s", ", ".join(states) or "no components")

    def _respec(self, name: str, config: str) -> bytes:
        """``name``'s spec carrying configuration state ``config`` (for its respawn): the
        component as it was first sent, with the configuration its process last reported."""
        return spec.with_config(self._encoded[name], config)

    async def _each(self, work: list[tuple[str, Awaitable[Any]]], late: str) -> None:
        """Run each component's bringup ``work`` concurrently, within ``activation_timeout`` s.
        The first that fails cancels the others and raises a ``BringupError`` naming its
        component and the first line of its error; at the deadline, one naming those still
        busy (``late``: what they are, e.g. "not ACTIVE"), with their lifecycle states."""
        tasks = [(name, asyncio.ensure_future(job)) for name, job in work]
        try:
            async with asyncio.timeout(self.activation_timeout):
                pending = {task for _, task in tasks}
                while pending:
                    done, pending = await asyncio.wait(pending, return_when=asyncio.FIRST_EXCEPTION)
                    for name, task in tasks:
                        if task in done and task.exception() is not None:
                            error = task.exception()
                            raise BringupError((name,), _one_line(name, error)) from error
        except TimeoutError:
            busy = tuple(dict.fromkeys(name for name, task in tasks if not task.done()))
            states = ", ".join(f"'{name}' {self._state_of(name)}" for name in busy)
            raise BringupError(busy, f"{late} within {self.activation_timeout} s ({states})") from None
        finally:
            for _, task in tasks:
                task.cancel()
            await asyncio.gather(*(task for _, task in tasks), return_exceptions=True)

    def _process_state(self, name: str) -> str:
        """The lifecycle state ``name``'s current process last reported (``detached`` when the
        launcher runs none of it)."""
        process = self._processes.get(name)
        return "detached" if process is None else process.lifecycle_state

    @property
    def components(self) -> Mapping[str, ComponentSnapshot]:
        """Every declared component by name, as it stands now, wherever it runs: a new mapping
        of ``ComponentSnapshot`` (frozen) at every read, in declaration order; readable whether
        the launcher runs or not (``detached`` when not). Reading it changes nothing."""
        return types.MappingProxyType({c.node_name: self._snapshot(c) for c in self._components})

    def _snapshot(self, component: BaseComponent) -> ComponentSnapshot:
        name = component.node_name
        if name not in self._in_child:
            return introspection.snapshot_here(component, os.getpid())
        process = self._processes.get(name)
        if process is None:
            return introspection.snapshot_from_report(name, "detached", None, None, None, None,
                                                      restarts=0, budget=None, respawns=0)
        running = process.returncode is None
        return introspection.snapshot_from_report(
            name, process.lifecycle_state, process.pid if running else None, process.report,
            process.last_beat, process.attached_at if running else None,
            restarts=self._processes.attempts(name), budget=self._processes.budget,
            respawns=self._processes.respawned.get(name, 0))

    def describe_system(self) -> dict[str, Any]:
        """The ``<monitor node>/describe_system`` document (schema version 1, without
        ``version``): the launcher (pid, namespace, uptime), every component's snapshot
        (``components``, as ``ComponentSnapshot.to_dict``) and the static routing view
        (``aiosugar inspect --json``'s document: events, actions, bridge topics, flows).
        ``RuntimeError`` when the launcher is not running."""
        if self._monitor is None:
            raise RuntimeError("the launcher is not running")
        return {"kind": "system",
                "launcher": {"pid": os.getpid(), "namespace": self.namespace,
                             "monitor": self._monitor.node.fully_qualified_name, "executor": self.executor,
                             "uptime": time.monotonic() - self._started_at, "run_gaps": self.run_gaps},
                "components": [snapshot.to_dict() for snapshot in self.components.values()],
                "routing": self._routing_view}

    async def _describe_system(self, request: Describe.Request) -> Describe.Response:
        return introspection_reply(request, self.describe_system, f"the launcher of '{self.namespace}'")

    def _state_of(self, name: str) -> str:
        host = self._processes.get(name) or next(c for c in self._components if c.node_name == name)
        return host.lifecycle_state

    async def _activated(self, component: BaseComponent) -> None:
        """Configure and activate ``component`` (its process through ``ComponentProcesses.start``:
        one that dies meanwhile is respawned by the policy); raises saying why it is not ACTIVE."""
        name = component.node_name
        if name in self._processes:
            if not await self._processes.start(name):
                why = self._processes[name].transition_error
                raise RuntimeError(f"failed to activate ({why or 'its transition failed'}; it is "
                                   f"{self._processes[name].lifecycle_state})")
        elif not await component.start():
            why = component.transition_error
            raise RuntimeError(f"failed to activate ({why or 'its transition failed'}; it is "
                               f"{component.lifecycle_state})")

    def _node_names(self) -> list[str]:
        """The fully qualified names of the nodes this launcher creates: its components' and
        its Monitor's."""
        prefix = f"/{self.namespace.strip('/')}" if self.namespace.strip("/") else ""
        return [f"{prefix}/{name}" for name in (*(c.node_name for c in self._components), MONITOR_NODE)]

    async def _check_names(self, bridge: Bridge, since: float) -> None:
        """Refuse (``NameConflictError``) to start when nodes of this launcher's names already
        run in the domain: listens to the graph until ``NAME_CHECK_S`` s after the bridge
        started (loop time ``since``: its participant discovers from then on), then asks each node of
        such a name to answer on its parameter services within ``NAME_PROBE_S`` s. Not
        guaranteed: a system starting at the same moment, or one whose discovery takes longer,
        may not be seen (its processes still never answer for this launcher's: see
        ``aiosugar._procs.control``); a listed node that does not answer, or serves no parameter
        services, is taken for the leftover of a process that ended without leaving the graph."""
        ours = self._node_names()
        probe = bridge.create_node(f"_aiosugar_name_check_{os.getpid()}")
        try:
            # discovery of the participants already running (no graph event tells it is complete)
            await asyncio.sleep(max(0.0, since + NAME_CHECK_S - asyncio.get_running_loop().time()))
            seen = set(probe.node_names())
            taken = [name for name in ours if name in seen]
            answers = await asyncio.gather(*(probe.node_answers(name, NAME_PROBE_S) for name in taken))
            if any(answers):  # another system runs: the names not discovered yet may be its too
                rest = [name for name in ours if name not in taken]
                taken += rest
                answers += await asyncio.gather(*(probe.node_answers(name, NAME_PROBE_S, discover=True)
                                                  for name in rest))
        finally:
            probe.close()
        live = [name for name in ours if name in taken and answers[taken.index(name)]]
        gone = [name for name, answer in zip(taken, answers, strict=True) if answer is False]
        if gone:
            log.info("nodes %s are listed in the ROS graph but do not answer: taken for processes that "
                     "ended (they leave the graph when their discovery lease ends)", ", ".join(gone))
        if live:
            domain = os.environ.get("ROS_DOMAIN_ID", "0")
            raise NameConflictError(
                f"nodes named {', '.join(live)} already run in ROS domain {domain}: another system with "
                f"the same names would answer for this one's; give this launcher a namespace of its own "
                f"(Launcher(namespace='...')) or run it in another ROS domain", live)

    def _process_changed(self, name: str, what: str) -> None:
        """A component process died (``down``), is back after a respawn, or is ``gone``: the
        Monitor's bridges to it hold, resend or drop their triggers (see ``aiosugar._component.relay``)."""
        if what == "down":
            component = next(c for c in self._components if c.node_name == name)
            if changed := declared.moved(component):
                log.warning("component '%s': %s changed in place on the launcher's object while it runs in "
                            "a process of its own: not sent (its respawn runs as it was first sent, with "
                            "the configuration it last reported)", name, ", ".join(changed))
        monitor = self._monitor
        if monitor is not None:
            getattr(monitor, f"component_{what}")(name)

    def _tell_state(self, name: str, state: str) -> None:
        """Tell every ``state_listeners`` entry that component ``name`` is in ``state``: a
        component in this process from its attachment (``unconfigured``) on, each lifecycle
        label as its node takes it (transition states such as ``configuring`` included) until it
        is ``finalized`` at shutdown; a component process ``spawning`` when it is being started
        (again, for a respawn), each state its process reports, ``exited`` once it ended. Told in
        the order they happen; a listener that raises is logged and the others are still told."""
        for listener in list(self.state_listeners):
            try:
                listener(name, state)
            except Exception:
                log.exception("a state listener failed on component '%s' %s", name, state)

    def _pid_of(self, name: str) -> int | None:
        """The pid of ``name``'s current process (None: it runs here, or has no process yet)."""
        process = self._processes.get(name)
        return None if process is None else process.pid

    def _component_routes(self, plan: RoutingPlan) -> dict[str, list[tuple[Event, list[Action]]]]:
        """Per component, the events it watches: its topic events and its side of each bridge."""
        routed = {name: [(r.event, list(r.actions)) for r in routes]
                  for name, routes in plan.components.items()}
        self._bridged = {}
        for link in plan.bridges:
            component_event = bridge_event(link)
            self._bridged.setdefault(link.event.id, []).append(component_event)
            self._runs.alias(component_event.id, link.event.id)
            routed[link.component].append((component_event, list(link.actions)))
        return routed

    def _bound_here(self, action: Action) -> Action:
        """``action`` bound to what runs it here: ``shutdown`` to this launcher, a lifecycle
        action of a component process to that process, a call of a component's method
        (``update_parameter``, ``reconfigure`` ...) to that process's control channel, or, for a
        component in this process, to the same handling run here (``execute_method.reply``): its
        result and errors are the same in both placements."""
        if isinstance(action, ShutdownAction):
            return Action(self.request_shutdown, name=action.name)
        if isinstance(action, ComponentMethodAction) and action.component in self._processes:
            return Action(functools.partial(self._execute_request, action.component, action.request,
                                            action.call_timeout, action.name),
                          timeout=action.timeout, name=action.name)
        local = next((c for c in self._components if isinstance(action, ComponentMethodAction)
                      and c.node_name == action.component and c.node_name not in self._in_child), None)
        if local is not None:
            assert isinstance(action, ComponentMethodAction)
            return Action(functools.partial(_execute_here, local, action.request, action.call_timeout),
                          timeout=action.timeout, name=action.name)
        target = lifecycle_target(action)
        if target is None or target[0] not in self._processes:
            return action
        name, transition = target
        return Action(functools.partial(self._processes.lifecycle, name, transition), args=action.args,
                      kwargs=action.kwargs, timeout=action.timeout, name=action.name)

    def _watch_remote_runs(self, routed: dict[str, list[tuple[Event, list[Action]]]]) -> None:
        """Per process: where its run reports go (they come over its control pipe), and the
        ``execute_method`` client of the readiness ping, made before it starts (Fast DDS drops a
        response to a client the server has not discovered yet)."""
        assert self._monitor is not None
        for name in self._processes:
            service = resolve_name(f"{name}/execute_method", self.namespace or "/", name)
            self._execute_clients[name] = self._monitor.node.client(ExecuteMethod, service)
            if routed[name]:
                events = {event.id: (event, len(actions)) for event, actions in routed[name]}
                self._remote_runs[name] = runs = RemoteRuns(events, functools.partial(self._runs.ran, name))
                self._runs.count_gaps(lambda runs=runs: runs.gaps)
                self._processes.on_runs(name, runs.feed)

    async def _answering(self, name: str) -> None:
        """Until the new process answers on ``execute_method``: Fast DDS drops a response to a
        client whose reader the (new) server has not matched yet, so a first call made at once
        could wait forever. An empty name is refused at once, so this is a harmless ping."""
        assert self._monitor is not None
        # what it pings with and whom, taken now: a shutdown clears them while a respawn waits here
        node, client, process = self._monitor.node, self._execute_clients[name], self._processes[name]
        while True:
            try:
                await node.call(client, ExecuteMethod.Request(), timeout=_PING_TIMEOUT_S)
                process.answering.set()
                return
            except (TimeoutError, ServerLostError):  # not matched yet, or that server is gone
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
        ids = {event.id for event, _ in routed}
        system_runs = self._runs

        def ran(run: EventRun) -> None:
            if run.event.id in ids:
                system_runs.ran(component.node_name, run)

        component.run_listeners.append(ran)
        self._run_listeners.append((component, ran))
        node.state_listeners.append(functools.partial(self._tell_state, component.node_name))
        self._tell_state(component.node_name, node.state.label)
        if component.node_name in self._log_levels:
            node.set_log_level(self._log_levels[component.node_name])

    async def aclose(self) -> None:
        """Shut the system down (what leaving ``async with`` does): stop the Monitor first (no
        action may start a component being shut down), then the components and their
        processes, and close the bridge whatever failed before. Closing twice does nothing more."""
        if self._bridge is not None:
            log.info("shutting down %d component(s)", len(self._components))
        try:
            await self._shut_down()
        finally:
            for component in self._components:
                component._runs_elsewhere(False)
            self._running = False

    async def _shut_down(self) -> None:
        try:
            if self._monitor is not None:
                monitor, self._monitor = self._monitor, None
                await monitor.aclose()
        finally:
            for runs in self._remote_runs.values():
                runs.close()
            self._remote_runs.clear()
            for component, listener in self._run_listeners:
                component.run_listeners.remove(listener)
            self._run_listeners.clear()
            self._runs.close()
            self._runs = SystemRuns()
            self._execute_clients.clear()
            local = [c for c in self._components if c.node_name not in self._processes]
            detached, closed = await asyncio.gather(
                asyncio.gather(*(c.aclose() for c in local), return_exceptions=True),
                self._processes.aclose(PROCESS_GRACE_S))
            results = {**dict(zip((c.node_name for c in local), detached, strict=True)), **closed}
            for name, result in results.items():
                if isinstance(result, BaseException):
                    log.error("component '%s' did not shut down cleanly: %r", name, result)
            leftovers, self._processes = self._processes.leftovers, ComponentProcesses({})
            closing = self._bridge is not None
            if closing:
                # Fast DDS counts a port file's users and its last user removes it, but a
                # participant killed anywhere on the host (a child, a peer, an earlier run) never
                # gives its count back, so nobody does: once closed, sweep what this process and
                # its children used that no live process uses
                leftovers |= await _shm.snapshot(os.getpid())
            if self._bridge is not None:
                bridge, self._bridge = self._bridge, None
                await bridge.aclose()
            if leftovers:
                removed = await _shm.sweep(leftovers)
                if removed:
                    log.info("removed %d shared-memory file(s) no process uses any more", len(removed))
            if closing:
                log.info("shut down")

    def _owners(self, owner: str | None) -> list[Owner]:
        """The running owners of events (or just the one named ``owner``): the Monitor (named
        ``monitor``), the components in this process and the component processes."""
        named: list[tuple[str, Owner]] = [] if self._monitor is None else [(MONITOR_NODE, self._monitor)]
        named += [(c.node_name, c) for c in self._components if c.node_name not in self._processes]
        named += self._remote_runs.items()
        return [found for name, found in named if owner in (None, name)]

    async def wait_for(self, event: Event, timeout: float | None = None,
                       owner: str | None = None) -> EventRun:
        """The next run of ``event``'s actions to complete, at any owner or at ``owner`` (a
        component's name, or ``"monitor"`` for the Monitor and the Launcher's actions), wherever
        it runs. A task that calls it again for the same event and owner gets the run that
        completed right after the one it got last, even one that completed between its two
        calls, so a ``wait_for`` loop sees every run (up to
        ``aiosugar._engine.waiters.BACKLOG`` behind; see ``runs()`` for a stream).
        ``ValueError`` when no owner (or not ``owner``) watches ``event``; ``TimeoutError`` when
        none completes within ``timeout`` seconds; ``EngineStoppedError`` when the system stops."""
        known = (event, *self._bridged.get(event.id, ()))
        if not any(found.watches(e) for found in self._owners(owner) for e in known):
            where = "any running owner" if owner is None else f"'{owner}'"
            raise ValueError(f"event '{event.name}' is not watched by {where}")
        where = "" if owner is None else f" at '{owner}'"
        return await self._runs.wait(event.id, owner, timeout,
                                     lambda: f"event '{event.name}' did not run{where} within {timeout} s")

    def runs(self) -> AsyncIterator[EventRun]:
        """Every run any owner of the system completes from now on (the Monitor, components
        here and in their own processes), each once, in the order each owner completed them;
        the iterator ends when the system shuts down. Runs of a component process carry their
        trigger's messages and their results as in the launcher's process (``owner`` and
        ``seq`` are its engine's). An iterator more than 10,000 runs behind loses the oldest
        (logged)."""
        return self._runs.runs()

    @property
    def run_gaps(self) -> int:
        """Run reports of component processes known lost on their way here (always logged)."""
        return self._runs.gaps

    def request_shutdown(self) -> bool:
        """Ask for the system to shut down (what ``actions.shutdown()`` runs): ``bringup()``
        returns; ``async with`` users await ``shutdown_requested``."""
        log.info("shutdown requested")
        self.shutdown_requested.set()
        return True

    async def execute(self, action: Action, timeout: float | None = None) -> Any:
        """Run ``action`` now, where it belongs, and return its result (raise its error): a
        component action of a component process through its ``execute_method`` handler (the
        action's static arguments as JSON), anything else here. A component action's result is
        converted by one rule in every placement (``aiosugar._component.results``: a tuple is a
        list, a ROS message a message, a value that cannot cross a process raises
        ``ResultNotSendableError``); what it raised is raised as it was in the launcher's process
        and as a ``RemoteActionError`` of that type's name from a component process. ``timeout``
        (or the action's own) bounds a call to another process. A component's method that is not
        decorated with ``@component_action`` is refused (``TypeError``) in every placement."""
        check_exposed(action.method, "execute")
        if self._monitor is None:
            raise RuntimeError("the launcher is not running: use 'async with launcher' first")
        name = component_of(action)
        if name in self._processes and lifecycle_target(action) is None:
            return await self._execute_remote(name, action, timeout or action.timeout)
        outcome = await self._monitor.engine.execute(action)  # bound there (see ``_bound_here``)
        if name is not None:  # a component's result is what it would be from its own process
            results.cross(outcome, name, action.method.__name__)
        if outcome.error is not None:
            raise outcome.error
        return outcome.result

    async def _execute_remote(self, name: str, action: Action, timeout: float | None) -> Any:
        return await self._execute_request(name, execute_method.request_for(action), timeout, action.name)

    async def _execute_request(self, name: str, request: ExecuteMethod.Request, timeout: float | None,
                               what: str) -> Any:
        """Run ``request`` in ``name``'s current process (``what``: the action, for errors)."""
        process = self._processes[name]
        call = asyncio.ensure_future(self._call_when_attached(process, request, timeout))
        exited = asyncio.ensure_future(process.exited())
        try:
            await asyncio.wait({call, exited}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            exited.cancel()
        if not call.done():
            call.cancel()
            raise ProcessExitedError(f"component '{name}' exited while running '{what}'")
        return execute_method.result_of_reply(call.result(), name, request.name)

    async def _call_when_attached(self, process: Any, request: ExecuteMethod.Request,
                                  timeout: float | None) -> Any:
        """Run ``request`` in ``process`` over its control channel, once its component is
        attached: only the process instance this launcher spawned can answer it (another node of
        the same name on the ROS graph never does)."""
        await process.attached()  # raced with the process's exit by the caller
        try:
            async with asyncio.timeout(timeout):
                return await process.execute(request.name, request.kwargs_json)
        except TimeoutError:
            raise TimeoutError(f"component '{process.name}' did not answer '{request.name}' within "
                               f"{timeout} s") from None

    def bringup(self) -> None:
        """Run until SIGINT or SIGTERM (blocking; uvloop when installed); a signal during the
        bringup itself shuts down what was started and returns (``aiosugar.run``)."""
        configure_default_logging()
        run(self._serve())

    async def _serve(self) -> None:
        async with self:
            await self.shutdown_requested.wait()  # or a signal cancels this task


async def _execute_here(component: BaseComponent, request: ExecuteMethod.Request,
                        timeout: float | None) -> Any:
    """Run ``request`` in ``component`` (in this process) as its process would, within ``timeout`` s."""
    try:
        async with asyncio.timeout(timeout):
            reply = await execute_method.reply(component, request.name, request.kwargs_json)
    except TimeoutError:
        raise TimeoutError(f"component '{component.node_name}' did not answer '{request.name}' within "
                           f"{timeout} s") from None
    return execute_method.result_of_reply(reply, component.node_name, request.name)


def _check_exposed(event: Event, action_or_list: Action | Iterable[Action]) -> list[Action]:
    """The actions of ``event``; ``TypeError`` for a component's undecorated method among them."""
    actions = [action_or_list] if isinstance(action_or_list, Action) else list(action_or_list)
    for action in actions:
        if isinstance(action, Action):
            check_exposed(action.method, f"event '{getattr(event, 'name', event)}'")
    return actions


def _one_line(name: str, error: BaseException) -> str:
    """Why ``name`` failed, in one line: the first line of ``error``'s message without a leading
    "component '<name>'" (the caller names it) nor the "its last output:" that introduces the
    process's output (logged when it died), prefixed with the error's type unless it is a plain
    ``RuntimeError`` or ``ProcessExitedError``."""
    text = str(error).strip()
    first = text.splitlines()[0] if text else ""
    first = first.removeprefix(f"component '{name}' ").removesuffix("; its last output:")
    if type(error) in (RuntimeError, ProcessExitedError) and first:
        return first
    return f"{type(error).__name__}: {first}" if first else type(error).__name__
