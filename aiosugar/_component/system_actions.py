"""Prebuilt actions: publish, call a service, send an action goal, change a component's
parameters or configuration (system actions), start, stop and restart a component (lifecycle
actions), shut the system down, log.

They run on the owner's ROS node (in a launched system that owner is the Monitor). A
``SystemAction`` declared in a recipe is bound to an owner's node when the owner's engine takes
it: its publishers and clients are created then, once, and reused by every run (so the first
message is not published on a publisher nobody has matched yet).
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Awaitable, Callable
from typing import Any

import attrs
from aiosugar_interfaces.srv import ExecuteMethod

from aiosugar._component import execute_method, typed
from aiosugar._core.checks import is_positive_finite
from aiosugar._engine.action import Action, SystemAction
from aiosugar._engine.topics import Topic
from aiosugar.ros.abc import RosNode
from aiosugar.ros.timers import ticks
from aiosugar.ros.types import resolve_type


def publish_message(topic: Topic, msg: Any, publish_rate: float | None = None,
                    publish_period: float | None = None) -> SystemAction:
    """Publish ``msg`` on ``topic``: once; or every ``1/publish_rate`` s for ``publish_period`` s (the
    run lasts that long); or, with a rate and no period, until the run is cancelled.

    Returns the number of messages published.
    """
    if not isinstance(topic, Topic):
        raise TypeError(f"publish_message: topic must be a Topic, not {topic!r}")
    if not isinstance(msg, topic.ros_msg_type):
        raise TypeError(f"publish_message: topic '{topic.name}' carries {topic.msg_type}, "
                        f"not {type(msg).__name__}")
    if publish_period is not None and publish_rate is None:
        raise ValueError("publish_message: publish_period needs a publish_rate")
    for label, value in (("publish_rate", publish_rate), ("publish_period", publish_period)):
        if value is not None and not is_positive_finite(value):
            raise ValueError(f"publish_message: {label} must be a positive number, not {value!r}")

    def prepare(node: RosNode) -> Callable[[], Awaitable[int]]:
        publisher = node.publisher(topic.name, topic.ros_msg_type, topic.qos_profile)

        async def publish() -> int:
            publisher.publish(msg)
            if publish_rate is None:
                return 1
            count = 1
            limit = math.inf if publish_period is None else round(publish_period * publish_rate)
            async for _ in ticks(1.0 / publish_rate, f"publish_message on '{topic.name}'"):
                if count >= limit:
                    break
                publisher.publish(msg)
                count += 1
            return count

        return publish

    return SystemAction(f"publish_message({topic.name})", prepare)


def send_srv_request(srv_name: str, srv_type: Any, srv_request_msg: Any = None,
                     timeout: float | None = 5.0) -> SystemAction:
    """Call service ``srv_name`` (finding the server counts in ``timeout``); returns the response.
    ``ServerLostError`` when the server that got the request leaves the ROS graph first."""
    cls = resolve_type(srv_type, "srv")
    request = _message_or_default(cls.Request, srv_request_msg, f"send_srv_request: '{srv_name}'")

    def prepare(node: RosNode) -> Callable[[], Awaitable[Any]]:
        client = node.client(cls, srv_name)
        return functools.partial(node.call, client, request, timeout=timeout)

    return SystemAction(f"send_srv_request({srv_name})", prepare)


def send_action_goal(server_name: str, server_type: Any, request_msg: Any = None,
                     timeout: float | None = 5.0) -> SystemAction:
    """Send a goal to ``server_name`` and await its result. ``timeout`` bounds finding the server
    and the acceptance; the result is awaited while the server that accepted the goal is on the
    ROS graph, and ``GoalLostError`` ends the run once it has left (its process died). Bound the
    whole run with the ``Action`` timeout or cancellation, which cancels the goal."""
    cls = resolve_type(server_type, "action")
    goal = _message_or_default(cls.Goal, request_msg, f"send_action_goal: '{server_name}'")

    def prepare(node: RosNode) -> Callable[[], Awaitable[Any]]:
        client = node.action_client(cls, server_name)

        async def run() -> Any:
            handle = await node.send_goal(client, goal, timeout=timeout)
            return await handle.result()

        return run

    return SystemAction(f"send_action_goal({server_name})", prepare)


def trigger_service(srv_name: str, srv_type: Any, timeout: float | None = 5.0) -> SystemAction:
    """Call service ``srv_name`` with a default request (Sugarcoat's conversion of the event's
    message into the request is not offered: build the request and use ``send_srv_request``)."""
    action = send_srv_request(srv_name, srv_type, None, timeout)
    action.name = f"trigger_service({srv_name})"
    return action


def trigger_action_server(server_name: str, server_type: Any, timeout: float | None = 5.0) -> SystemAction:
    """Send a default goal to ``server_name`` and await its result (see ``trigger_service``)."""
    action = send_action_goal(server_name, server_type, None, timeout)
    action.name = f"trigger_action_server({server_name})"
    return action


def update_parameter(component: Any, param_name: str, new_value: Any, keep_alive: bool = True,
                     timeout: float | None = 30.0) -> SystemAction:
    """Set one configuration field of ``component`` (its ``set_param``, through its
    ``execute_method`` service, wherever it runs); checked against its config class now."""
    return update_parameters(component, [param_name], [new_value], keep_alive, timeout)


def update_parameters(component: Any, params_names: list[str], new_values: list[Any], keep_alive: bool = True,
                      timeout: float | None = 30.0) -> SystemAction:
    """Set several configuration fields of ``component`` (its ``set_params``); see ``update_parameter``."""
    _component_name(component, "update_parameters")
    if len(params_names) != len(new_values):
        raise ValueError(f"update_parameters: {len(params_names)} names but {len(new_values)} values")
    component.config.updated(dict(zip(params_names, new_values, strict=True)))  # ConfigError if invalid
    return _component_method(component, "set_params", {"params_names": list(params_names),
                                                       "new_values": [typed.unstructure(value)
                                                                      for value in new_values],
                                                       "keep_alive": keep_alive}, timeout)


def reconfigure(component: Any, new_config: Any, keep_alive: bool = False,
                timeout: float | None = 30.0) -> SystemAction:
    """Give ``component`` a new configuration (an instance of its config class, or a config file
    path) through its ``reconfigure`` action; a wrong config type is refused now."""
    _component_name(component, "reconfigure")
    if isinstance(new_config, type(component.config)):  # as plain data: the component types it again
        new_config = {name: value for name, value in new_config.to_plain().items()
                      if attrs.fields_dict(type(new_config))[name].init}
    elif not isinstance(new_config, str):
        raise TypeError(f"reconfigure: expected a {type(component.config).__name__} or a file path, "
                        f"not {type(new_config).__name__}")
    return _component_method(component, "reconfigure", {"new_config": new_config, "keep_alive": keep_alive},
                             timeout)


def _component_name(component: Any, where: str) -> str:
    if not getattr(type(component), "__aiosugar_component__", False):
        raise TypeError(f"{where}: expected a component, not {component!r}")
    return str(component.node_name)


class ComponentMethodAction(SystemAction):
    """A system action calling a component's method through its ``execute_method`` service;
    ``component`` and ``request`` say which, so a launcher runs it in a component process of its
    own over that process's private control channel instead (see ``Launcher.execute``)."""

    def __init__(self, component: str, request: ExecuteMethod.Request, call_timeout: float | None) -> None:
        self.component = component
        self.request = request
        self.call_timeout = call_timeout
        super().__init__(f"{request.name}({component})", self._prepare_call)

    def _prepare_call(self, node: RosNode) -> Callable[[], Awaitable[Any]]:
        client = node.client(ExecuteMethod, f"{self.component}/execute_method")

        async def run() -> Any:
            response = await node.call(client, self.request, timeout=self.call_timeout)
            return execute_method.result_of(response, self.component, self.request.name)

        return run


def _component_method(component: Any, method: str, kwargs: dict[str, Any],
                      timeout: float | None) -> SystemAction:
    """A system action calling ``method(**kwargs)`` through the component's ``execute_method``."""
    name = component.node_name
    return ComponentMethodAction(name, execute_method.method_request(method, kwargs, f"{method}({name})"),
                                 timeout)


def _message_or_default(expected: type, given: Any, where: str) -> Any:
    """``given``, or a default ``expected()`` if None; ``TypeError`` if it is another type."""
    msg = expected() if given is None else given
    if not isinstance(msg, expected):
        raise TypeError(f"{where} takes a {expected.__name__}, not {type(msg).__name__}")
    return msg


class LifecycleAction(Action):
    """Start, stop or restart a component: run by the Launcher (which owns the processes)."""

    def __init__(self, component: Any, transition: str, **kwargs: Any) -> None:
        method = getattr(component, transition, None)
        if not getattr(type(component), "__aiosugar_component__", False) or method is None:
            raise TypeError(f"{transition}: expected a component, not {component!r}")
        self.component = component
        super().__init__(method, kwargs=kwargs, name=f"{transition}({component.node_name})")


def start(component: Any) -> LifecycleAction:
    """Configure if needed and activate ``component``."""
    return LifecycleAction(component, "start")


def stop(component: Any) -> LifecycleAction:
    """Deactivate ``component``."""
    return LifecycleAction(component, "stop")


def restart(component: Any, wait_time: float | None = None) -> LifecycleAction:
    """Deactivate, wait ``wait_time`` seconds, activate ``component``."""
    return LifecycleAction(component, "restart", wait_time=wait_time)


class ShutdownAction(Action):
    """Shut the whole system down: run by the Launcher, which binds it to itself."""

    def __init__(self) -> None:
        super().__init__(self._unbound, name="shutdown")

    async def _unbound(self) -> None:
        raise TypeError("shutdown runs in a Launcher (route it through launcher.on / add_pkg)")


def shutdown() -> ShutdownAction:
    """End ``launcher.bringup()`` (and set ``launcher.shutdown_requested`` for ``async with`` users)."""
    return ShutdownAction()


def log(msg: str, logger_name: str | None = None) -> Action:
    """Log ``msg`` at INFO on ``logger_name`` (default ``aiosugar.recipe``); runs anywhere."""
    logger = logging.getLogger(logger_name or "aiosugar.recipe")
    return Action(functools.partial(logger.info, "%s", msg), name=f"log({msg[:40]})")
