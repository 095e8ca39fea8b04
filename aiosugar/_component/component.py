"""Components: lifecycle nodes that own actions, inputs and outputs (Sugarcoat's ``BaseComponent``).

A component is declared in a recipe and gets its ROS node only when it is attached to a bridge
(``await component.attach(bridge)``), so the same declaration can run in this process or, later,
in a child process. Its lifecycle runs on the loop: the hooks below are the lifecycle node's
transition callbacks, and subclasses extend them through ``custom_on_*`` (``def`` or ``async def``).
User code follows the rule for work (``aiosugar._core.callables.call_work``): ``async def`` is
awaited on the loop; ``def`` (the ``custom_on_*`` hooks, the ``timed`` step, ``_execute_once``,
the main service and action callbacks, ``execute_method`` calls) runs in a worker thread, so a
slow sync hook (loading a model) never stops the loop, the health heartbeat included.

This module is longer than most because it is one class whose public surface is Sugarcoat's
``BaseComponent`` (lifecycle hooks, run types, lifecycle actions, config changes): the parts that
are not that object's own state live in modules of their own (parameters, status, fallbacks,
execute_method, relay, typed config).
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import logging
import re
import time
from collections.abc import AsyncIterator, Callable, Iterable
from typing import Any

import anyio
import attrs
from aiosugar_interfaces.srv import Describe, ExecuteMethod

from aiosugar._component import declared, execute_method, introspection, results
from aiosugar._component.config import ComponentConfig
from aiosugar._component.decorators import check_exposed, component_action
from aiosugar._component.fallbacks import ComponentFallbacks, FallbackRunner, FallbacksState
from aiosugar._component.parameters import ConfigParameters
from aiosugar._component.relay import BridgeInbox, is_bridge_event
from aiosugar._component.status import Status, StatusPublisher
from aiosugar._core.callables import call_work
from aiosugar._core.checks import is_positive_finite
from aiosugar._core.exceptions import EngineStoppedError
from aiosugar._core.log import bounded
from aiosugar._engine.action import Action
from aiosugar._engine.engine import EventEngine
from aiosugar._engine.events import Event
from aiosugar._engine.introspection import reply as introspection_reply
from aiosugar._engine.outcomes import ActionOutcome, EventRun, Trigger
from aiosugar._engine.owner import Owner
from aiosugar._engine.topics import Topic
from aiosugar._engine.waiters import RunWaiters
from aiosugar.ros.abc import RosBridge, Subscription
from aiosugar.ros.names import check_node_name
from aiosugar.ros.timers import LoopTimer
from aiosugar.ros.types import resolve_type

log = logging.getLogger("aiosugar.component")

class BaseComponent(Owner):
    """A lifecycle node with inputs (subscribed on activation), outputs (``publishers_dict``),
    events routed to it, a ``timed`` step and the ``execute_method`` service.

    - configure: the configuration re-read from ``config_file`` (if given), ``custom_on_configure()``.
    - activate: output publishers, input subscriptions (latest message in ``inputs_msgs``), the
      events routed with ``add_event`` (an engine on the component's node), the ``timed`` step
      (``_execution_step``, ``def`` or ``async def``, every ``1/config.loop_rate`` s), a healthy
      status on ``<name>/status``, then ``custom_on_activate()``.
    - deactivate: all of that stopped and destroyed, then ``custom_on_deactivate()``.
    - ``<name>/execute_method`` (``aiosugar_interfaces/srv/ExecuteMethod``) calls a method decorated
      with ``@component_action`` / ``@component_fallback`` with JSON keyword arguments; only
      such methods are its actions, on every path (``add_event`` refuses any other).
    - every outcome of its actions has its result converted by ``aiosugar._component.results``
      (what it is from a component process), in whichever process the component runs.
      A request is refused when its ``kwargs_json`` is longer than ``max_request_bytes`` or nests
      deeper than ``max_json_depth`` (class attributes: override them in a subclass).
    - ``fallbacks`` (a ``ComponentFallbacks``) run while the component is attached (in any state
      but finalized) and its ``health_status`` reports a failure: see ``aiosugar._component.fallbacks``;
      ``fallbacks_state`` shows where they are.
    """

    __aiosugar_component__ = True
    _init_args: tuple[tuple[Any, ...], dict[str, Any]]
    #: longest ``kwargs_json`` an ``execute_method`` request may carry (characters)
    max_request_bytes: int = execute_method.MAX_REQUEST_BYTES
    #: deepest nesting of arrays and objects in an ``execute_method`` request's JSON
    max_json_depth: int = execute_method.MAX_JSON_DEPTH
    #: longest ``wait_time`` ``restart`` accepts (s): the component is down that long
    max_restart_wait: float = 60.0

    def __new__(cls, *args: Any, **kwargs: Any) -> BaseComponent:
        instance = super().__new__(cls)
        instance._init_args = (args, kwargs)  # how to construct it again in a child process
        return instance

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "__init__" in cls.__dict__:  # what it sets is part of what construction leaves
            cls.__init__ = declared.wrap_init(cls.__dict__["__init__"])  # type: ignore[method-assign]

    def __setattr__(self, name: str, value: Any) -> None:
        declared.note_assignment(self, name)
        super().__setattr__(name, value)

    def _runs_elsewhere(self, elsewhere: bool, state: Callable[[], str] | None = None) -> None:
        """While a launcher runs this component in a process of its own, this object is its
        declaration only: a public attribute set on it is refused (``declared.refuse_elsewhere``),
        and its ``lifecycle_state`` is ``state()``, the state its process last reported."""
        declared.mark_elsewhere(self, elsewhere)
        self._state_elsewhere = state if elsewhere else None

    def __reduce__(self) -> tuple[Any, ...]:
        """A component travels to its process as its class, its constructor arguments, its
        current config, fallbacks, the events added to it, and every public attribute that
        differs from what its constructor left (``aiosugar._component.declared``: set or changed
        by the recipe or the launcher since, ``config_file``, ``inputs``, ``main_srv_name`` ...
        included): the child constructs it again (so its ``__init__`` runs there), then sets
        those, and bound methods in the same pickle resolve to that instance. Fallbacks travel in
        the state, not as constructor arguments (a constructor argument that is a
        ``ComponentFallbacks`` is sent as None), because their actions are usually the
        component's own methods: the instance must exist before they are read."""
        args, kwargs = self._init_args
        args = tuple(_without_fallbacks(value) for value in args)
        kwargs = {key: _without_fallbacks(value) for key, value in kwargs.items()}
        state = {"config": self.config, "events": self._events, "fallbacks": self._fallbacks,
                 "warned": self._config_warnings}
        if not self.__dict__.get(declared.DIGESTING):  # not a digest of one of its own attributes
            state["declared"] = declared.changed(self, _TRAVELS_APART, self.node_name)
        return (_construct, (type(self), args, kwargs), state)

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.config = state["config"]
        for name, value in state.get("declared", {}).items():
            object.__setattr__(self, name, value)
        self._config_warnings |= state.get("warned", set())
        self._events = state["events"]
        self.fallbacks = state["fallbacks"]

    @declared.wrap_init
    def __init__(self, component_name: str, inputs: Iterable[Topic] | None = None,
                 outputs: Iterable[Topic] | None = None, config: ComponentConfig | None = None,
                 config_file: str | None = None, fallbacks: Any = None, main_action_type: Any = None,
                 main_srv_type: Any = None) -> None:
        check_node_name(component_name)
        self.node: Any = None
        #: while it runs in a process of its own: its process's lifecycle state (``_runs_elsewhere``)
        self._state_elsewhere: Callable[[], str] | None = None
        self._attached_at: float | None = None
        self._fallback_runner: FallbackRunner | None = None
        self.fallbacks = fallbacks
        self.main_srv_type = None if main_srv_type is None else resolve_type(main_srv_type, "srv")
        self.main_action_type = None if main_action_type is None else resolve_type(main_action_type, "action")
        #: the main service (``server``) and action (``action_server``): ``<name>/<snake_case of the type>``
        self.main_srv_name = _main_name(component_name, self.main_srv_type)
        self.main_action_name = _main_name(component_name, self.main_action_type)
        self.node_name = component_name
        self.inputs = _topics(inputs, "inputs")
        self.outputs = _topics(outputs, "outputs")
        self.config = config or ComponentConfig()
        self.config_file = config_file
        #: (file, key) pairs of unknown keys already warned about (each is warned about once)
        self._config_warnings: set[tuple[str, str]] = set()
        if config_file is not None:
            self.config = self._config_from_file(config_file)
        self.publishers_dict: dict[str, Any] = {}
        self.inputs_msgs: dict[str, Any] = {}
        self._events: list[tuple[Event, list[Action]]] = []
        self._routed: list[tuple[Event, list[Action]]] = []
        self._engine: EventEngine | None = None
        #: event id → the inbox of a bridge routed here (while active)
        self._inboxes: dict[str, BridgeInbox] = {}
        self._runs = RunWaiters()  # outlives the engine: wait_for works while inactive too
        #: called with every completed run of its events, on the loop (its process reports them)
        self.run_listeners: list[Callable[[EventRun], None]] = []
        self._subscriptions: list[Subscription] = []
        self._timer: LoopTimer | None = None
        self._executed_once = False
        self._main_service: Any = None
        self._main_action: Any = None
        self._parameters: ConfigParameters | None = None
        self.health_status = Status(component_name)
        self._health: StatusPublisher | None = None
        self._transitions: set[asyncio.Task[bool]] = set()
        self._lifecycle_lock = asyncio.Lock()
        #: called (on the loop, no arguments) after every accepted configuration change: see
        #: ``_use_config``; a component process reports its config to the launcher this way
        self.config_listeners: list[Callable[[], None]] = []
        #: why the last configure or activate failed, in one line (None when it did not)
        self.transition_error: str | None = None

    # -- declaration and attachment ----------------------------------------------------------

    def add_event(self, event: Event, actions: Action | Iterable[Action]) -> None:
        """Watch ``event`` in this component (while active) and run ``actions`` here; a
        component's method among them must be decorated with ``@component_action``
        (``TypeError`` otherwise)."""
        actions = [actions] if isinstance(actions, Action) else list(actions)
        for action in actions:
            if isinstance(action, Action):
                check_exposed(action.method, f"component '{self.node_name}': event '{event.name}'")
        self._events.append((event, actions))

    async def attach(self, bridge: RosBridge, namespace: str = "",
                     routed: Iterable[tuple[Event, list[Action]]] = ()) -> Any:
        """Create the component's lifecycle node on ``bridge`` (unconfigured); ``routed`` are the
        events a launcher routed here (watched, with ``add_event``'s, while active)."""
        if self.node is not None:
            raise RuntimeError(f"component '{self.node_name}' is already attached")
        self._routed = list(routed)
        self.node = bridge.create_lifecycle_node(self.node_name, namespace, hooks=self)
        self._health = StatusPublisher(self.node, self.health_status, self.config.status_rate)
        self.node.serve(ExecuteMethod, f"{self.node_name}/execute_method", self._execute_method)
        self.node.serve(Describe, f"{self.node_name}/describe", self._describe)
        self._attached_at = time.monotonic()
        self._parameters = ConfigParameters(self, self.node)
        if self._fallbacks is not None:
            self._fallback_runner = FallbackRunner(
                self._fallbacks, self.health_status, self.node, self.node_name,
                alive=lambda: self.lifecycle_state not in _NO_FALLBACKS)
        return self.node

    async def aclose(self) -> None:
        """Shut the component down (if it still runs) and destroy its node; it may be attached
        again. Closing a component that is not attached does nothing."""
        if self.node is None:
            return
        if self._fallback_runner is not None:
            await self._fallback_runner.aclose()
        for transition in list(self._transitions):  # a hung configure must not hold the shutdown
            transition.cancel()
        await asyncio.gather(*self._transitions, return_exceptions=True)
        if self.lifecycle_state not in ("finalized", "unconfigured"):
            await self.node.shutdown()
        if self._health is not None:
            self._health.close()
        self.node.close()
        self.node = self._health = self._parameters = None
        self._attached_at = None
        self._runs.fail_all(EngineStoppedError(f"component '{self.node_name}' was shut down"))
        self._runs = RunWaiters()

    async def detach(self) -> None:
        """Alias of ``aclose``: the same shutdown, under the name callers of ``attach`` know."""
        await self.aclose()

    def watches(self, event: Event) -> bool:
        """True when ``event`` is added or routed to this component (active or not)."""
        return any(e.id == event.id for e, _ in (*self._events, *self._routed))

    async def wait_for(self, event: Event, timeout: float | None = None) -> EventRun:
        """The next run of ``event``'s actions here, whenever the component is active; a task
        calling it again gets the run right after the one it got last (a loop sees every run:
        see ``aiosugar._engine.waiters``)."""
        if not self.watches(event):
            raise ValueError(f"event '{event.name}' is not watched by component '{self.node_name}'")
        return await self._runs.wait(event.id, timeout, lambda: (
            f"event '{event.name}' did not run in component '{self.node_name}' within {timeout} s"))

    @property
    def fallbacks(self) -> ComponentFallbacks | None:
        """The component's fallbacks (set it before ``attach``)."""
        return self._fallbacks

    @fallbacks.setter
    def fallbacks(self, fallbacks: ComponentFallbacks | None) -> None:
        if fallbacks is not None and not isinstance(fallbacks, ComponentFallbacks):
            raise TypeError(f"fallbacks must be a ComponentFallbacks (or None), not {fallbacks!r}")
        if self.node is not None:
            raise RuntimeError(f"component '{self.node_name}': set its fallbacks before attaching it")
        self._fallbacks = fallbacks

    @property
    def fallbacks_state(self) -> FallbacksState:
        """Where the fallbacks are: given up or not, running or not, the recent attempts (those of
        the last attachment after ``aclose``)."""
        if self._fallback_runner is None:
            return FallbacksState(gave_up=False, running=False, attempts=())
        return self._fallback_runner.state

    @property
    def attached_at(self) -> float | None:
        """When it was attached (``time.monotonic()``), None while it is not."""
        return self._attached_at

    @property
    def engine(self) -> EventEngine | None:
        """The engine of its events while active (None otherwise)."""
        return self._engine

    @property
    def lifecycle_state(self) -> str:
        """``unconfigured``, ``inactive``, ``active``, ``finalized``, a transition, or ``detached``.
        While a launcher runs the component in a process of its own, this object (its declaration,
        in the launcher's process) answers with the state that process last reported over its
        control pipe (current: it reports every transition), ``spawning`` before it attached and
        ``exited`` once it ended (a respawn's process then answers in its turn)."""
        elsewhere = self.__dict__.get("_state_elsewhere")
        if elsewhere is not None:
            return elsewhere()
        return "detached" if self.node is None else self.node.state.label

    # -- lifecycle hooks (called by the lifecycle node, on the loop) -------------------------

    async def on_configure(self, _previous: Any) -> bool | None:
        self.transition_error = None
        try:
            result = await self._configure()
        except Exception as exc:
            self.transition_error = f"configure raised {_one_line(exc)}"
            raise
        if result is False:
            self.transition_error = "custom_on_configure returned False"
        return result

    async def _configure(self) -> bool | None:
        if self.config_file is not None:  # re-read on every configure, as Sugarcoat does
            self._use_config(await anyio.to_thread.run_sync(self._config_from_file, self.config_file))
        result = await self._user("custom_on_configure")
        self.health_status.set_healthy()
        return result

    async def on_activate(self, previous: Any) -> bool | None:
        """Bring everything up; a failure (raised or returned) takes it all down again."""
        self.transition_error = None
        try:
            result = await self._activate()
        except BaseException as exc:
            if isinstance(exc, Exception):
                self.transition_error = f"activate raised {_one_line(exc)}"
            await self._stop_running()
            raise
        if result is False:
            self.transition_error = "custom_on_activate returned False"
            await self._stop_running()
        return result

    async def on_error(self, _previous: Any) -> bool | None:
        await self._stop_running()
        self.health_status.set_fail_component(msg="lifecycle transition failed")
        return True

    async def _activate(self) -> bool | None:
        node = self.node
        for topic in self.outputs:
            self.publishers_dict[topic.name] = node.publisher(topic.name, topic.ros_msg_type,
                                                              topic.qos_profile)
        for topic in self.inputs:
            self._subscriptions.append(node.subscribe(topic.name, topic.ros_msg_type, topic.qos_profile,
                                                      handler=functools.partial(self._on_input, topic.name)))
        if self._events or self._routed:
            events = [*self._events, *self._routed]
            bridges = [event for event, _ in events if is_bridge_event(event)]
            self._engine = EventEngine(node, on_outcome=self._crossed, on_run=self._on_run,
                                       on_discard=self._on_discard,
                                       unsubscribed=[event.topic.name for event in bridges])  # type: ignore[union-attr]
            for event, actions in events:
                self._engine.add(event, actions)
            await self._engine.start()
            for event in bridges:  # subscribed once the engine runs: each trigger is fed to it
                self._inboxes[event.id] = BridgeInbox(node, event.topic, self._engine.feed)  # type: ignore[arg-type]
        self._start_run_type()
        self.health_status.set_healthy()
        return await self._user("custom_on_activate")

    def _start_run_type(self) -> None:
        """The machinery of ``config.run_type``: the step timer, the main service or action."""
        node = self.node
        if self.config.run_type == "timed" and self._has_steps():
            self._timer = node.timer(1.0 / self.config.loop_rate, self._step)
        elif self.config.run_type == "server":
            if self.main_srv_type is None:
                raise TypeError(f"component '{self.node_name}' has run_type 'server' but no main_srv_type")
            self._main_service = node.serve(self.main_srv_type, self.main_srv_name, self._on_main_request)
        elif self.config.run_type == "action_server":
            if self.main_action_type is None:
                raise TypeError(f"component '{self.node_name}' has run_type 'action_server' but no "
                                "main_action_type")
            self._main_action = node.action_server(self.main_action_type, self.main_action_name,
                                                   self.main_action_callback)

    async def _stop_run_type(self) -> None:
        if self._timer is not None:
            self._timer.stop()  # a step in progress finishes (it may be the one stopping us)
            self._timer = None
        if self._main_service is not None:
            self.node.unserve(self._main_service)
            self._main_service = None
        if self._main_action is not None:
            action_server, self._main_action = self._main_action, None
            await action_server.aclose()

    async def on_deactivate(self, _previous: Any) -> bool | None:
        await self._stop_running()
        return await self._user("custom_on_deactivate")

    async def on_cleanup(self, _previous: Any) -> bool | None:
        return await self._user("custom_on_cleanup")

    async def on_shutdown(self, _previous: Any) -> bool | None:
        await self._stop_running()
        return await self._user("custom_on_shutdown")

    async def _user(self, name: str) -> Any:
        """Run the user method ``name`` (no arguments) by the rule for work (``call_work``:
        ``async def`` on the loop, ``def`` in a worker thread). A method not overridden costs
        nothing."""
        method = getattr(self, name)
        if getattr(type(self), name) is getattr(BaseComponent, name):
            return None
        return await call_work(method)

    async def _stop_running(self) -> None:
        await self._stop_run_type()
        for inbox in self._inboxes.values():
            inbox.stop()  # nothing more is fed; runs the engine cuts short are still acknowledged
        if self._engine is not None:
            engine, self._engine = self._engine, None
            await engine.aclose()
        inboxes, self._inboxes = self._inboxes, {}
        for inbox in inboxes.values():
            inbox.close()
        for subscription in self._subscriptions:
            subscription.close()
        self._subscriptions.clear()
        for publisher in self.publishers_dict.values():
            self.node.unpublish(publisher)
        self.publishers_dict.clear()
        self.inputs_msgs.clear()

    def _on_input(self, name: str, msg: Any) -> None:
        self.inputs_msgs[name] = msg

    def _crossed(self, outcome: ActionOutcome) -> None:
        """Every result of its actions is what it would be from a component process, wherever
        this component runs (``aiosugar._component.results``)."""
        results.cross(outcome, self.node_name)

    def _on_run(self, run: EventRun) -> None:
        """A run of one of its events: waiters get it; an action that failed is an algorithm
        failure of this component, named after the action (its fallbacks can take over)."""
        self._runs.resolve(run)
        inbox = self._inboxes.get(run.event.id)
        if inbox is not None:
            inbox.finished(run.trigger)
        for listener in self.run_listeners:
            try:
                listener(run)
            except Exception:  # a listener must not keep the run from the others
                log.exception("%s: a run listener failed", self.node_name)
        failed = next((outcome for outcome in run.outcomes if outcome.error is not None), None)
        if failed is not None:
            error = failed.error
            self.health_status.set_fail_algorithm(
                [failed.action], msg=f"action '{failed.action}' failed: {type(error).__name__}: {error}")

    def _on_discard(self, trigger: Trigger) -> None:
        """A trigger its event's busy policy dropped or replaced: a forwarded one is done with."""
        inbox = self._inboxes.get(trigger.event.id)
        if inbox is not None:
            inbox.finished(trigger)

    def _has_steps(self) -> bool:
        """A ``timed`` component without its own step runs no timer (100 Hz of nothing costs ~1 % CPU)."""
        cls = type(self)
        return (cls._execution_step is not BaseComponent._execution_step
                or cls._execute_once is not BaseComponent._execute_once)

    async def _step(self) -> None:
        await self._user("_execution_step")
        if not self._executed_once:  # after the first step, as in Sugarcoat
            self._executed_once = True
            await self._user("_execute_once")

    async def _on_main_request(self, request: Any) -> Any:
        """The main service: ``main_service_callback`` by the rule for work (``call_work``)."""
        response = self.main_srv_type.Response()
        result = await call_work(self.main_service_callback, (request, response))
        return response if result is None else result

    # -- what subclasses override --------------------------------------------------------------

    def custom_on_configure(self) -> Any:
        """Extra configuration (``def`` or ``async def``); a False result fails the transition."""

    def custom_on_activate(self) -> Any:
        """Extra activation work."""

    def custom_on_deactivate(self) -> Any:
        """Extra deactivation work."""

    def custom_on_cleanup(self) -> Any:
        """Extra cleanup work."""

    def custom_on_shutdown(self) -> Any:
        """Extra shutdown work."""

    def _execution_step(self) -> Any:
        """One step of the ``timed`` run type (``def`` or ``async def``); the default does nothing."""

    def _execute_once(self) -> Any:
        """Run once, after the first ``_execution_step`` (``def`` or ``async def``)."""

    def main_action_callback(self, goal_handle: Any) -> Any:
        """Execute a goal of the main action (``action_server`` run type; ``def`` in a worker thread
        or ``async def`` on the loop): publish feedback on ``goal_handle``, return the result. A new
        goal aborts the one executing; a cancel request shows as ``goal_handle.is_cancel_requested``."""
        raise NotImplementedError(f"component '{self.node_name}' has run_type 'action_server': override "
                                  "main_action_callback(goal_handle)")

    def main_service_callback(self, request: Any, response: Any) -> Any:
        """Answer the main service of the ``server`` run type: fill and return ``response``."""
        raise NotImplementedError(f"component '{self.node_name}' has run_type 'server': override "
                                  "main_service_callback(request, response)")

    # -- built-in component actions ------------------------------------------------------------

    @component_action
    async def start(self) -> bool:
        """Configure if needed, then activate; True when ACTIVE."""
        return await self._transition(self._start())

    async def _start(self) -> bool:
        if self.lifecycle_state == "active":
            return True
        if self.lifecycle_state == "unconfigured" and not await self.node.configure():
            return False
        return await self.node.activate()

    @component_action
    async def stop(self) -> bool:
        """Deactivate; True when no longer ACTIVE."""
        return await self._transition(self._stop())

    async def _stop(self) -> bool:
        return self.lifecycle_state != "active" or await self.node.deactivate()

    async def _locked(self, work: Any) -> bool:
        async with self._lifecycle_lock:  # one start/stop/restart at a time, state read inside
            return await work

    async def _transition(self, work: Any) -> bool:
        """Run lifecycle ``work`` in a task of its own: called from the component's own step or
        engine, it must survive their cancellation by the deactivation it causes."""
        if self.node is None:
            work.close()
            raise RuntimeError(f"component '{self.node_name}' is not attached")
        task = asyncio.ensure_future(self._locked(work))
        self._transitions.add(task)
        task.add_done_callback(self._transitions.discard)
        return await asyncio.shield(task)

    @component_action
    async def restart(self, wait_time: float | None = None) -> bool:
        """Stop, wait ``wait_time`` seconds (at most ``max_restart_wait``), start; ``ValueError``
        for a wait that is not a number in that range."""
        if wait_time is not None and (not is_positive_finite(wait_time, zero=True)
                                      or wait_time > self.max_restart_wait):
            raise ValueError(f"wait_time must be a number of seconds from 0 to {self.max_restart_wait:g}, "
                             f"not {bounded(repr(wait_time))}")
        return await self._transition(self._restart(wait_time))

    async def _restart(self, wait_time: float | None) -> bool:
        if not await self._stop():
            return False
        if wait_time:
            await anyio.sleep(wait_time)
        return await self._start()

    @component_action
    async def set_param(self, param_name: str, new_value: Any, keep_alive: bool = True) -> bool:
        """Set one configuration field (by name, or dotted for a nested one: ``limits.speed``),
        typed and validated; without ``keep_alive``: stop, set, start."""
        return await self.set_params([param_name], [new_value], keep_alive)

    @component_action
    async def set_params(self, params_names: list[str], new_values: list[Any],
                         keep_alive: bool = True) -> bool:
        """Set several configuration fields at once (all validated first); see ``set_param``."""
        if len(params_names) != len(new_values):
            raise ValueError(f"set_params: {len(params_names)} names but {len(new_values)} values")
        known = {field.name for field in attrs.fields(type(self.config))}
        unknown = [name for name in params_names if str(name).partition(".")[0] not in known]
        if unknown:
            raise ValueError(f"component '{self.node_name}' has no configuration field "
                             f"{bounded(', '.join(map(str, unknown)))} "
                             f"(fields: {', '.join(sorted(known))})")
        config = self.config.updated(dict(zip(params_names, new_values, strict=True)))
        self.check_config(config)
        if keep_alive or self.lifecycle_state != "active":
            return await _applied(self._use_config(config))
        return await self._transition(self._swap_config(config))

    async def _swap_config(self, config: ComponentConfig) -> bool:
        if not await self._stop():
            return False
        self._use_config(config)
        return await self._start()

    def _config_from_file(self, path: str) -> ComponentConfig:
        """The current configuration with the values ``path`` gives this component (see
        ``ComponentConfig.updated_from_file``); an unknown key is warned about once per file, in
        whichever process reads it first."""
        return self.config.updated_from_file(path, self.node_name, warned=self._config_warnings)

    def check_config(self, config: ComponentConfig) -> None:
        """Refuse (``ValueError``) a configuration this component cannot run with: beyond the
        config class's own validation, a ``server`` / ``action_server`` run type needs the
        component's main service / action type."""
        if config.run_type == "server" and self.main_srv_type is None:
            raise ValueError(f"component '{self.node_name}' cannot use run_type 'server': it has no "
                             "main_srv_type")
        if config.run_type == "action_server" and self.main_action_type is None:
            raise ValueError(f"component '{self.node_name}' cannot use run_type 'action_server': it has "
                             "no main_action_type")

    def _use_config(self, config: ComponentConfig,
                    sync_parameters: bool = True) -> asyncio.Future[bool] | None:
        """Make ``config`` the component's configuration, effective at once: a new
        ``status_rate`` retimes the heartbeat and a new ``loop_rate`` the running step timer now;
        a new ``run_type`` while ACTIVE swaps the run-type machinery in a transition of its own
        (one at a time with start/stop), returned (None when there is none). The ROS parameters
        are written back and every ``config_listeners`` entry is called."""
        old, self.config = self.config, config
        retype: asyncio.Future[bool] | None = None
        if sync_parameters and self._parameters is not None:
            self._parameters.sync()
        if self._health is not None and config.status_rate != old.status_rate:
            self._health.retime(config.status_rate)
        if self._timer is not None and config.loop_rate != old.loop_rate:
            self._timer.retime(1.0 / config.loop_rate)
        if config.run_type != old.run_type and self.lifecycle_state == "active":
            retype = asyncio.ensure_future(self._transition(self._retype()))
            retype.add_done_callback(self._retyped)
        for listener in list(self.config_listeners):
            try:
                listener()
            except Exception:
                log.exception("%s: a config listener failed", self.node_name)
        return retype

    async def _retype(self) -> bool:
        if self.lifecycle_state != "active":
            return True  # it went down meanwhile: the next activation starts the new run type
        await self._stop_run_type()
        self._start_run_type()
        return True

    def _retyped(self, task: asyncio.Future[bool]) -> None:
        if not task.cancelled() and task.exception() is not None:
            error = task.exception()
            log.error("%s: run_type '%s' could not start: %r", self.node_name, self.config.run_type, error)
            self.health_status.set_fail_component(msg=f"run_type '{self.config.run_type}' could not "
                                                      f"start: {error}")

    @component_action
    async def reconfigure(self, new_config: Any, keep_alive: bool = False) -> bool:
        """Use ``new_config``: a config of this component's class, a dict of its fields (typed and
        validated as a file's values are), or a config file path (read now and on every
        configure). Without ``keep_alive`` the component goes down to unconfigured and back to
        the state it was in (configure, then activate if it was active); with it, the new values
        apply in place."""
        if isinstance(new_config, str):
            config = self._config_from_file(new_config)
            config_file: str | None = new_config
        elif isinstance(new_config, dict):
            config, config_file = self.config.updated(new_config), None
        elif isinstance(new_config, type(self.config)):
            config, config_file = new_config, None
        else:
            raise TypeError(f"reconfigure: expected a {type(self.config).__name__}, a dict or a file "
                            f"path, not {type(new_config).__name__}")
        self.check_config(config)
        if keep_alive or self.node is None:
            self.config_file = config_file
            return await _applied(self._use_config(config))
        return await self._transition(self._reconfigure(config, config_file))

    async def _reconfigure(self, config: ComponentConfig, config_file: str | None) -> bool:
        initial = self.lifecycle_state
        if initial == "active" and not await self.node.deactivate():
            return False
        if self.lifecycle_state == "inactive" and not await self.node.cleanup():
            return False
        self.config_file = config_file
        self._use_config(config)
        if initial == "unconfigured":
            return True
        if not await self.node.configure():
            return False
        return await self.node.activate() if initial == "active" else True

    @contextlib.asynccontextmanager
    async def safe_restart(self) -> AsyncIterator[None]:
        """``async with component.safe_restart():`` stop (deactivate, clean up), run the block,
        then configure and activate again, even if the block raised (its error propagates). Not
        ACTIVE again within ``config.wait_for_restart_time`` s: a component-failure status and
        ``RuntimeError``."""
        await self._transition(self._stop_and_clean())
        try:
            yield
        finally:
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(self.config.wait_for_restart_time):
                    await self.start()
            if self.lifecycle_state != "active":
                self.health_status.set_fail_component(msg="restart failed")
                raise RuntimeError(f"Error restarting the component '{self.node_name}': it is "
                                   f"{self.lifecycle_state} after safe_restart")

    async def _stop_and_clean(self) -> bool:
        return await self._stop() and (self.lifecycle_state != "inactive" or await self.node.cleanup())

    async def _execute_method(self, request: ExecuteMethod.Request) -> ExecuteMethod.Response:
        return await execute_method.answer(self, request)

    async def _describe(self, request: Describe.Request) -> Describe.Response:
        """``<name>/describe``: read only (``aiosugar._engine.introspection``)."""
        return introspection_reply(request, functools.partial(introspection.describe, self),
                                   f"component '{self.node_name}'")


#: what ``__reduce__`` sends in its own entries, not as changed attributes
_TRAVELS_APART = frozenset({"config"})

#: lifecycle states in which fallbacks do not run
_NO_FALLBACKS = ("finalized", "detached")


def _main_name(component: str, ros_type: type | None) -> str | None:
    if ros_type is None:
        return None
    return f"{component}/{re.sub(r'(?<!^)(?=[A-Z])', '_', ros_type.__name__).lower()}"


def _without_fallbacks(value: Any) -> Any:
    return None if isinstance(value, ComponentFallbacks) else value


def _construct(cls: type[BaseComponent], args: tuple[Any, ...], kwargs: dict[str, Any]) -> BaseComponent:
    return cls(*args, **kwargs)


async def _applied(retype: asyncio.Future[bool] | None) -> bool:
    """True once a configuration change is in effect (False when its new run type failed to start)."""
    if retype is None:
        return True
    await asyncio.wait({retype})
    return not retype.cancelled() and retype.exception() is None and retype.result()


def _one_line(error: BaseException) -> str:
    text = str(error).strip()
    return f"{type(error).__name__}: {text.splitlines()[0]}" if text else type(error).__name__


def _topics(topics: Iterable[Topic] | None, what: str) -> list[Topic]:
    found = list(topics or [])
    for topic in found:
        if not isinstance(topic, Topic):
            raise TypeError(f"{what} must be Topic objects, not {topic!r}")
    return found
