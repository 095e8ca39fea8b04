"""The Launcher: declares the system (components, events, actions), routes it, brings it up.

This slice runs every component in the launcher's process (``multiprocessing=False``); the
child-process mode comes next.
"""

from __future__ import annotations

import asyncio
import logging
import signal
from collections.abc import Iterable, Sequence
from typing import Any

from rclpy.logging import LoggingSeverity

from .action import Action
from .component import BaseComponent
from .engine import EngineStoppedError, EventEngine
from .events import Event
from .monitor import Monitor, bridge_event
from .outcomes import EventRun
from .ros import Bridge
from .routing import RoutingPlan, route

log = logging.getLogger("aiosugar.launcher")

_SEVERITIES = {"debug": LoggingSeverity.DEBUG, "info": LoggingSeverity.INFO, "warn": LoggingSeverity.WARN,
               "error": LoggingSeverity.ERROR, "fatal": LoggingSeverity.FATAL}


class Launcher:
    """``async with launcher:`` starts the bridge and the Monitor, attaches the components,
    configures and activates those to activate (concurrently, within ``activation_timeout``
    seconds), and on exit shuts every component down. ``bringup()`` does the same, blocking until
    SIGINT/SIGTERM (uvloop when installed)."""

    def __init__(self, namespace: str = "", activation_timeout: float = 60.0) -> None:
        self.namespace = namespace
        self.activation_timeout = activation_timeout
        self._components: list[BaseComponent] = []
        self._to_activate: list[BaseComponent] = []
        self._events_actions: dict[Event, list[Action]] = {}
        self._log_levels: dict[str, str] = {}
        self._bridge: Bridge | None = None
        self._monitor: Monitor | None = None
        #: callable event id → its events on the component side of bridges
        self._bridged: dict[str, list[Event]] = {}
        #: callable events whose only Monitor action is the bridge signal
        self._signal_only: set[str] = set()

    def add_pkg(self, components: Sequence[BaseComponent], events_actions: dict[Event, Any] | None = None,
                multiprocessing: bool = False, activate_all_components_on_start: bool = True,
                components_to_activate_on_start: Sequence[BaseComponent] | None = None,
                ros_log_level: str | None = None) -> None:
        """Add components (and events with their actions); refused at once if it cannot work."""
        if multiprocessing:
            raise NotImplementedError("multiprocessing=True (a process per component) is not implemented yet")
        if ros_log_level is not None and ros_log_level.lower() not in _SEVERITIES:
            raise ValueError(f"ros_log_level must be one of {', '.join(_SEVERITIES)}, not {ros_log_level!r}")
        known = {component.node_name for component in self._components}
        for component in components:
            if not isinstance(component, BaseComponent):
                raise TypeError(f"add_pkg: expected components, not {component!r}")
            if component.node_name in known:
                raise ValueError(f"add_pkg: two components are named '{component.node_name}'")
            known.add(component.node_name)
            if ros_log_level is not None:
                self._log_levels[component.node_name] = ros_log_level.lower()
        self._components.extend(components)
        to_activate = list(components_to_activate_on_start if components_to_activate_on_start is not None
                           else components if activate_all_components_on_start else [])
        for component in to_activate:
            if component not in components:
                name = getattr(component, "node_name", component)
                raise ValueError(f"add_pkg: '{name}' is to be activated but is not among this call's "
                                 "components")
            if component not in self._to_activate:
                self._to_activate.append(component)
        for event, actions in (events_actions or {}).items():
            self.on(event, actions)

    def on(self, event: Event, action_or_list: Action | Iterable[Action]) -> None:
        """Run the action(s) when ``event`` fires (merged with earlier ones for the same event)."""
        actions = [action_or_list] if isinstance(action_or_list, Action) else list(action_or_list)
        self._events_actions.setdefault(event, []).extend(actions)

    def routing(self) -> RoutingPlan:
        """Who watches which event and runs which action (raises for what cannot be routed)."""
        return route(self._events_actions, self._components)

    async def __aenter__(self) -> Launcher:
        plan = self.routing()  # every routing error before anything starts
        bridge = self._bridge = Bridge()
        await bridge.start()
        try:
            routed: dict[str, list[tuple[Event, list[Action]]]] = {
                name: [(r.event, list(r.actions)) for r in routes]
                for name, routes in plan.components.items()}
            self._bridged = {}
            for link in plan.bridges:
                component_event = bridge_event(link)
                self._bridged.setdefault(link.event.id, []).append(component_event)
                routed[link.component].append((component_event, list(link.actions)))
            self._signal_only = {link.event.id for link in plan.bridges} - {
                r.event.id for r in (*plan.monitor, *plan.launcher)}
            for component in self._components:
                node = await component.attach(bridge, self.namespace, routed[component.node_name])
                if component.node_name in self._log_levels:
                    node.rcl.get_logger().set_level(_SEVERITIES[self._log_levels[component.node_name]])
            self._monitor = await Monitor(bridge, plan, self.namespace).__aenter__()
            await self._activate(self._to_activate)
        except BaseException:
            await self.__aexit__(None, None, None)
            raise
        return self

    async def _activate(self, components: Sequence[BaseComponent]) -> None:
        try:
            async with asyncio.timeout(self.activation_timeout), asyncio.TaskGroup() as group:
                starts = [group.create_task(component.start()) for component in components]
            started = [start.result() for start in starts]
        except TimeoutError:
            waiting = [c.node_name for c in components if c.lifecycle_state != "active"]
            raise TimeoutError(f"components not ACTIVE within {self.activation_timeout} s: "
                               f"{', '.join(waiting)}") from None
        failed = [c.node_name for c, ok in zip(components, started, strict=True) if not ok]
        if failed:
            raise RuntimeError(f"components failed to activate: {', '.join(failed)}")

    async def __aexit__(self, *exc_info: Any) -> None:
        """Stop the Monitor first (no action may start a component being shut down), then the
        components, and close the bridge whatever failed before."""
        try:
            if self._monitor is not None:
                monitor, self._monitor = self._monitor, None
                await monitor.__aexit__(None, None, None)
        finally:
            results = await asyncio.gather(*(component.detach() for component in self._components),
                                           return_exceptions=True)
            for component, result in zip(self._components, results, strict=True):
                if isinstance(result, BaseException):
                    log.error("component '%s' did not shut down cleanly: %r", component.node_name, result)
            if self._bridge is not None:
                bridge, self._bridge = self._bridge, None
                await bridge.aclose()

    def _watchers(self, event: Event) -> list[tuple[EventEngine, Event]]:
        """Each running engine that runs actions of ``event``, with the event it knows it by (a
        callable event's component side is its bridge event; the Monitor's bridge signal alone
        is not a run of the event's actions)."""
        candidates: list[tuple[EventEngine, Event]] = []
        if self._monitor is not None and event.id not in self._signal_only:
            candidates.append((self._monitor.engine, event))
        for component in self._components:
            if component.engine is not None:
                candidates += [(component.engine, e) for e in (event, *self._bridged.get(event.id, ()))]
        return [(engine, e) for engine, e in candidates if engine.watches(e)]

    async def wait_for(self, event: Event, timeout: float | None = None) -> EventRun:
        """The next run of ``event``'s actions, from the first owner that completes one."""
        watchers = self._watchers(event)
        if not watchers:
            raise ValueError(f"event '{event.name}' is not watched by any running owner")
        waits = {asyncio.ensure_future(engine.wait_for(e, timeout)) for engine, e in watchers}
        try:
            while True:
                done, waits = await asyncio.wait(waits, return_when=asyncio.FIRST_COMPLETED)
                for wait in done:
                    if not isinstance(wait.exception(), EngineStoppedError) or not waits:
                        return wait.result()  # an owner that stopped: wait for the others
        finally:
            for wait in waits:
                wait.cancel()

    async def execute(self, action: Action) -> Any:
        """Run ``action`` now, where it belongs, and return its result (raise its error)."""
        if self._monitor is None:
            raise RuntimeError("the launcher is not running: use 'async with launcher' first")
        outcome = await self._monitor.engine.execute(action)
        if outcome.error is not None:
            raise outcome.error
        return outcome.result

    def bringup(self) -> None:
        """Run until SIGINT or SIGTERM (blocking; uvloop when installed)."""
        try:
            import uvloop

            runner = asyncio.Runner(loop_factory=uvloop.new_event_loop)
        except ImportError:
            runner = asyncio.Runner()
        with runner:
            runner.run(self._serve())

    async def _serve(self) -> None:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for signum in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(signum, stop.set)
        try:
            async with self:
                log.info("launcher up: %d component(s)", len(self._components))
                await stop.wait()
        finally:
            for signum in (signal.SIGINT, signal.SIGTERM):
                loop.remove_signal_handler(signum)
