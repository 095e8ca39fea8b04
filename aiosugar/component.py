"""Components: lifecycle nodes that own actions, inputs and outputs (Sugarcoat's ``BaseComponent``).

A component is declared in a recipe and gets its ROS node only when it is attached to a bridge
(``await component.attach(bridge)``), so the same declaration can run in this process or, later,
in a child process. Its lifecycle runs on the loop: the hooks below are the lifecycle node's
transition callbacks, and subclasses extend them through ``custom_on_*`` (``def`` or ``async def``).
"""

from __future__ import annotations

import asyncio
import functools
import inspect
import json
import logging
from collections.abc import Iterable
from typing import Any

import anyio
from aiosugar_interfaces.msg import ComponentStatus
from aiosugar_interfaces.srv import ExecuteMethod
from rclpy.validate_node_name import validate_node_name

from ._numbers import is_positive_finite
from ._waiters import RunWaiters
from .action import Action
from .config import ComponentConfig
from .decorators import action_info, component_action
from .engine import EngineStoppedError, EventEngine
from .events import Event
from .outcomes import EventRun
from .ros.abc import RosBridge, Subscription
from .ros.timers import LoopTimer
from .topics import Topic

log = logging.getLogger("aiosugar.component")

class BaseComponent:
    """A lifecycle node with inputs (subscribed on activation), outputs (``publishers_dict``),
    events routed to it, a ``timed`` step and the ``execute_method`` service.

    - configure: the configuration re-read from ``config_file`` (if given), ``custom_on_configure()``.
    - activate: output publishers, input subscriptions (latest message in ``inputs_msgs``), the
      events routed with ``add_event`` (an engine on the component's node), the ``timed`` step
      (``_execution_step``, ``def`` or ``async def``, every ``1/config.loop_rate`` s), a healthy
      status on ``<name>/status``, then ``custom_on_activate()``.
    - deactivate: all of that stopped and destroyed, then ``custom_on_deactivate()``.
    - ``<name>/execute_method`` (``aiosugar_interfaces/srv/ExecuteMethod``) calls a method decorated
      with ``@component_action`` / ``@component_fallback`` with JSON keyword arguments.
    """

    __aiosugar_component__ = True
    _init_args: tuple[tuple[Any, ...], dict[str, Any]]

    def __new__(cls, *args: Any, **kwargs: Any) -> BaseComponent:
        instance = super().__new__(cls)
        instance._init_args = (args, kwargs)  # how to construct it again in a child process
        return instance

    def __reduce__(self) -> tuple[Any, ...]:
        """A component travels to its process as its class, its constructor arguments, its
        current config and the events added to it: the child constructs it again (so its
        ``__init__`` runs there), and bound methods in the same pickle resolve to that instance."""
        args, kwargs = self._init_args
        return (_construct, (type(self), args, kwargs), {"config": self.config, "events": self._events})

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.config = state["config"]
        self._events = state["events"]

    def __init__(self, component_name: str, inputs: Iterable[Topic] | None = None,
                 outputs: Iterable[Topic] | None = None, config: ComponentConfig | None = None,
                 config_file: str | None = None) -> None:
        validate_node_name(component_name)
        self.node_name = component_name
        self.inputs = _topics(inputs, "inputs")
        self.outputs = _topics(outputs, "outputs")
        self.config = config or ComponentConfig()
        self.config_file = config_file
        if config_file is not None:
            self.config = self.config.updated_from_file(config_file, component_name)
        self.node: Any = None
        self.publishers_dict: dict[str, Any] = {}
        self.inputs_msgs: dict[str, Any] = {}
        self._events: list[tuple[Event, list[Action]]] = []
        self._routed: list[tuple[Event, list[Action]]] = []
        self._engine: EventEngine | None = None
        self._runs = RunWaiters()  # outlives the engine: wait_for works while inactive too
        self._subscriptions: list[Subscription] = []
        self._timer: LoopTimer | None = None
        self._status: Any = None
        self._transitions: set[asyncio.Task[bool]] = set()
        self._lifecycle_lock = asyncio.Lock()

    # -- declaration and attachment ----------------------------------------------------------

    def add_event(self, event: Event, actions: Action | Iterable[Action]) -> None:
        """Watch ``event`` in this component (while active) and run ``actions`` here."""
        actions = [actions] if isinstance(actions, Action) else list(actions)
        self._events.append((event, actions))

    async def attach(self, bridge: RosBridge, namespace: str = "",
                     routed: Iterable[tuple[Event, list[Action]]] = ()) -> Any:
        """Create the component's lifecycle node on ``bridge`` (unconfigured); ``routed`` are the
        events a launcher routed here (watched, with ``add_event``'s, while active)."""
        if self.node is not None:
            raise RuntimeError(f"component '{self.node_name}' is already attached")
        self._routed = list(routed)
        self.node = bridge.create_lifecycle_node(self.node_name, namespace, hooks=self)
        self._status = self.node.publisher(f"{self.node_name}/status", ComponentStatus, 1)
        self.node.serve(ExecuteMethod, f"{self.node_name}/execute_method", self._execute_method)
        return self.node

    async def detach(self) -> None:
        """Shut the component down (if it still runs) and destroy its node."""
        if self.node is None:
            return
        for transition in list(self._transitions):  # a hung configure must not hold the shutdown
            transition.cancel()
        await asyncio.gather(*self._transitions, return_exceptions=True)
        if self.lifecycle_state not in ("finalized", "unconfigured"):
            await self.node.shutdown()
        self.node.destroy()
        self.node = self._status = None
        self._runs.fail_all(EngineStoppedError(f"component '{self.node_name}' was shut down"))
        self._runs = RunWaiters()

    def watches(self, event: Event) -> bool:
        """True when ``event`` is added or routed to this component (active or not)."""
        return any(e.id == event.id for e, _ in (*self._events, *self._routed))

    async def wait_for(self, event: Event, timeout: float | None = None) -> EventRun:
        """The next run of ``event``'s actions here, whenever the component is active."""
        if not self.watches(event):
            raise ValueError(f"event '{event.name}' is not watched by component '{self.node_name}'")
        return await self._runs.wait(event.id, timeout, lambda: (
            f"event '{event.name}' did not run in component '{self.node_name}' within {timeout} s"))

    @property
    def engine(self) -> EventEngine | None:
        """The engine of its events while active (None otherwise)."""
        return self._engine

    @property
    def lifecycle_state(self) -> str:
        """``unconfigured``, ``inactive``, ``active``, ``finalized``, a transition, or ``detached``."""
        return "detached" if self.node is None else self.node.state.label

    # -- lifecycle hooks (called by the lifecycle node, on the loop) -------------------------

    async def on_configure(self, _previous: Any) -> bool | None:
        if self.config_file is not None:  # re-read on every configure, as Sugarcoat does
            self.config = self.config.updated_from_file(self.config_file, self.node_name)
        return await _maybe_await(self.custom_on_configure())

    async def on_activate(self, previous: Any) -> bool | None:
        """Bring everything up; a failure (raised or returned) takes it all down again."""
        try:
            result = await self._activate()
        except BaseException:
            await self._stop_running()
            raise
        if result is False:
            await self._stop_running()
        return result

    async def on_error(self, _previous: Any) -> bool | None:
        await self._stop_running()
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
            self._engine = EventEngine(node, on_run=self._runs.resolve)
            for event, actions in [*self._events, *self._routed]:
                self._engine.add(event, actions)
            await self._engine.__aenter__()
        if self.config.run_type == "timed":
            self._timer = node.timer(1.0 / self.config.loop_rate, self._execution_step)
        self._status.publish(ComponentStatus(status=ComponentStatus.STATUS_HEALTHY, msg="Running - Healthy"))
        return await _maybe_await(self.custom_on_activate())

    async def on_deactivate(self, _previous: Any) -> bool | None:
        await self._stop_running()
        return await _maybe_await(self.custom_on_deactivate())

    async def on_cleanup(self, _previous: Any) -> bool | None:
        return await _maybe_await(self.custom_on_cleanup())

    async def on_shutdown(self, _previous: Any) -> bool | None:
        await self._stop_running()
        return await _maybe_await(self.custom_on_shutdown())

    async def _stop_running(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        if self._engine is not None:
            engine, self._engine = self._engine, None
            await engine.__aexit__(None, None, None)
        for subscription in self._subscriptions:
            subscription.close()
        self._subscriptions.clear()
        for publisher in self.publishers_dict.values():
            self.node.rcl.destroy_publisher(publisher)
        self.publishers_dict.clear()
        self.inputs_msgs.clear()

    def _on_input(self, name: str, msg: Any) -> None:
        self.inputs_msgs[name] = msg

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
        """Stop, wait ``wait_time`` seconds, start."""
        if wait_time is not None and not is_positive_finite(wait_time, zero=True):
            raise ValueError(f"wait_time must be a non-negative number of seconds, not {wait_time!r}")
        return await self._transition(self._restart(wait_time))

    async def _restart(self, wait_time: float | None) -> bool:
        if not await self._stop():
            return False
        if wait_time:
            await anyio.sleep(wait_time)
        return await self._start()

    # -- execute_method --------------------------------------------------------------------------

    async def _execute_method(self, request: ExecuteMethod.Request) -> ExecuteMethod.Response:
        """Sugarcoat's mapping: bool → success (True also as ``"true"``), None → success and no
        JSON, anything else → its JSON (or success with an error message if not serialisable)."""
        response = ExecuteMethod.Response()
        if action_info(getattr(type(self), request.name, None)) is None:
            response.error_msg = (f"component '{self.node_name}' does not have a method with requested "
                                  f"name '{request.name}' decorated with @component_action or "
                                  "@component_fallback")
            return response
        try:
            kwargs = json.loads(request.kwargs_json) if request.kwargs_json.strip() else {}
            if not isinstance(kwargs, dict):
                raise ValueError(f"expected a JSON object, got {type(kwargs).__name__}")
        except ValueError as exc:
            response.error_msg = f"invalid kwargs_json for '{request.name}': {exc}"
            return response
        method = getattr(self, request.name)
        try:
            if inspect.iscoroutinefunction(method):
                result = await method(**kwargs)
            else:
                result = await anyio.to_thread.run_sync(functools.partial(method, **kwargs))
        except Exception as exc:
            log.warning("%s: execute_method '%s' raised %r", self.node_name, request.name, exc)
            response.error_msg = f"'{request.name}' raised {type(exc).__name__}: {exc}"
            return response
        _fill_response(response, request.name, result)
        return response


def _fill_response(response: ExecuteMethod.Response, name: str, result: Any) -> None:
    if isinstance(result, bool):
        response.success = result
        response.response_json = json.dumps(result)  # "false" too: the caller can tell it from an error
        if not result:
            response.error_msg = f"'{name}' returned False"
        return
    response.success = True
    if result is None:
        return
    try:
        response.response_json = json.dumps(result)
    except (TypeError, ValueError) as exc:
        response.error_msg = f"result of '{name}' is not JSON serializable: {exc}"


def _construct(cls: type[BaseComponent], args: tuple[Any, ...], kwargs: dict[str, Any]) -> BaseComponent:
    return cls(*args, **kwargs)


async def _maybe_await(value: Any) -> Any:
    return await value if inspect.isawaitable(value) else value


def _topics(topics: Iterable[Topic] | None, what: str) -> list[Topic]:
    found = list(topics or [])
    for topic in found:
        if not isinstance(topic, Topic):
            raise TypeError(f"{what} must be Topic objects, not {topic!r}")
    return found
