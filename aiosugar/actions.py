"""Prebuilt actions: publish, call a service, send an action goal (system actions), start, stop and
restart a component (lifecycle actions), log.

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

from ._numbers import is_positive_finite
from .action import Action
from .ros.abc import RosNode
from .ros.timers import ticks
from .ros.types import resolve_type
from .topics import Topic


class SystemAction(Action):
    """An action that needs a ROS node: ``prepare(node)`` creates its entities and returns the
    coroutine function to run (the owner's engine does this when the action is added)."""

    def __init__(self, name: str, prepare: Callable[[RosNode], Callable[..., Awaitable[Any]]],
                 *, timeout: float | None = None) -> None:
        self._prepare = prepare
        super().__init__(self._unbound, timeout=timeout, name=name)

    def on(self, node: RosNode | None) -> Action:
        """This action bound to ``node``; ``TypeError`` without one."""
        if node is None:
            raise TypeError(f"system action '{self.name}' runs on a ROS node: give the engine a node")
        return Action(self._prepare(node), timeout=self.timeout, name=self.name)

    async def _unbound(self) -> None:
        raise TypeError(f"system action '{self.name}' was run without being bound to a node")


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
    """Call service ``srv_name`` (finding the server counts in ``timeout``); returns the response."""
    cls = resolve_type(srv_type, "srv")
    request = _message_or_default(cls.Request, srv_request_msg, f"send_srv_request: '{srv_name}'")

    def prepare(node: RosNode) -> Callable[[], Awaitable[Any]]:
        client = node.client(cls, srv_name)
        return functools.partial(node.call, client, request, timeout=timeout)

    return SystemAction(f"send_srv_request({srv_name})", prepare)


def send_action_goal(server_name: str, server_type: Any, request_msg: Any = None,
                     timeout: float | None = 5.0) -> SystemAction:
    """Send a goal to ``server_name`` and await its result (``timeout`` bounds the acceptance;
    bound the whole run with the event's ``Action`` timeout or cancellation, which cancels the goal)."""
    cls = resolve_type(server_type, "action")
    goal = _message_or_default(cls.Goal, request_msg, f"send_action_goal: '{server_name}'")

    def prepare(node: RosNode) -> Callable[[], Awaitable[Any]]:
        client = node.action_client(cls, server_name)

        async def run() -> Any:
            handle = await node.send_goal(client, goal, timeout=timeout)
            return await handle.result()

        return run

    return SystemAction(f"send_action_goal({server_name})", prepare)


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


def log(msg: str, logger_name: str | None = None) -> Action:
    """Log ``msg`` at INFO on ``logger_name`` (default ``aiosugar.recipe``); runs anywhere."""
    logger = logging.getLogger(logger_name or "aiosugar.recipe")
    return Action(functools.partial(logger.info, "%s", msg), name=f"log({msg[:40]})")
