"""A ROS node whose entities deliver to the loop (the Jazzy implementation of ``RosNode``)."""

from __future__ import annotations

import functools
from collections.abc import Awaitable, Callable
from typing import Any

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node, NodeNameNonExistentError
from rclpy.qos import QoSProfile, qos_profile_services_default
from rclpy.type_support import check_is_valid_srv_type

from ..abc import LOG_LEVEL_NAMES, Endpoint, GoalHandle, MessageHandler, QoS, RosNode, ServiceHandler
from ..errors import GraphTimeoutError, ServerLostError, ServiceUnavailableError
from ..graph import wait_for_graph
from ..timers import LoopTimer
from ..types import resolve_type, type_name
from . import services
from .inbox import Inbox
from .parameters import JazzyParameters
from .services import LoopService
from .subscription import Subscription
from .topic_types import TypeWatch, clash_error


class JazzyNode(RosNode):
    """Wraps an rclpy ``Node`` spun by the process's executor thread.

    ``rcl`` is the rclpy node itself, for what the bridge does not wrap (parameters, logger,
    clock); its callbacks run on the executor thread, so code that uses it directly must not
    touch loop state from them.

    A subscription or publisher of a type the process already has its topic as raises
    ``TopicTypeError``; a publisher of another type anywhere on the graph is warned about once
    (``topic_types``).
    """

    #: the bridge's watch of subscribed topics' types on the graph (set by the bridge)
    type_watch: TypeWatch | None = None

    def __init__(self, rcl: Node, inbox: Inbox, on_destroy: Callable[[JazzyNode], None]) -> None:
        self.rcl = rcl
        self.name = rcl.get_name()
        self.namespace = rcl.get_namespace()
        self._inbox = inbox
        self._on_destroy = on_destroy
        self._subscriptions: list[Subscription] = []
        self._services: list[LoopService] = []
        self._timers: list[LoopTimer] = []
        self._parameters: JazzyParameters | None = None

    @property
    def fully_qualified_name(self) -> str:
        return self.rcl.get_fully_qualified_name()

    def subscribe(self, topic: str, msg_type: Any, qos: QoS = 10, *,
                  handler: MessageHandler | None = None, buffer: int = 1000) -> Subscription:
        cls = resolve_type(msg_type, "msg")
        sub = Subscription(topic, handler, buffer, on_close=lambda: self._close_subscription(sub, rcl_sub))
        # a partial, not a lambda: one Python frame less on the executor thread before it wakes the loop
        hand_off = functools.partial(self._inbox.post, sub.deliver)
        try:
            rcl_sub = self.rcl.create_subscription(cls, topic, hand_off, qos)
        except Exception as exc:
            sub.close_unsubscribed()
            clash = clash_error(self.rcl, topic, type_name(cls), "subscription")
            if clash is not None:
                raise clash from exc
            raise
        sub.topic = rcl_sub.topic_name
        self._subscriptions.append(sub)
        if self.type_watch is not None:
            self.type_watch.add(sub.topic, type_name(cls), self.fully_qualified_name)
        return sub

    def _close_subscription(self, sub: Subscription, rcl_sub: Any) -> None:
        self._subscriptions.remove(sub)
        if self.type_watch is not None:
            self.type_watch.remove(sub.topic, type_name(rcl_sub.msg_type), self.fully_qualified_name)
        self.rcl.destroy_subscription(rcl_sub)

    def publisher(self, topic: str, msg_type: Any, qos: QoS = 10) -> Any:
        cls = resolve_type(msg_type, "msg")
        try:
            return self.rcl.create_publisher(cls, topic, qos)
        except Exception as exc:
            clash = clash_error(self.rcl, topic, type_name(cls), "publisher")
            if clash is not None:
                raise clash from exc
            raise

    async def acknowledged(self, publisher: Any, timeout: float) -> bool:
        from rclpy.duration import Duration

        at_once = Duration(seconds=0)
        try:
            return await wait_for_graph(lambda: publisher.wait_for_all_acked(at_once), timeout,
                                        "acknowledgements")
        except GraphTimeoutError:
            return False

    def unpublish(self, publisher: Any) -> None:
        self.rcl.destroy_publisher(publisher)

    def client(self, srv_type: Any, name: str, qos: QoS | None = None) -> Any:
        return self.rcl.create_client(resolve_type(srv_type, "srv"), name,
                                      qos_profile=qos or qos_profile_services_default)

    async def call(self, client: Any, request: Any, *, timeout: float | None = 5.0) -> Any:
        return await services.call(self.rcl, client, request, self._inbox, timeout)

    def serve(self, srv_type: Any, name: str, handler: ServiceHandler,
              qos: QoS | None = None) -> LoopService:
        cls = resolve_type(srv_type, "srv")
        check_is_valid_srv_type(cls)  # also loads the C type support the handle needs
        profile: QoSProfile = qos or qos_profile_services_default
        group = self.rcl.default_callback_group
        with self.rcl.handle:
            impl = _rclpy.Service(self.rcl.handle, cls, name, profile.get_c_qos_profile())
        service = LoopService(impl, cls, name, handler, group, profile, self._inbox)
        self.adopt_service(service)
        return service

    def unserve(self, service: LoopService) -> None:
        service.cancel_pending()
        if service in self._services:
            self._services.remove(service)
        self.rcl.destroy_service(service)

    def adopt_service(self, service: LoopService) -> None:
        """Register a loop-answered service with the node, as ``Node.create_service`` does."""
        service.callback_group.add_entity(service)
        self.rcl._services.append(service)
        self._services.append(service)
        self.rcl._wake_executor()

    # rclpy.action is imported on first use: it pulls in numpy, which a process without actions
    # never pays for (docs/design.md has the cost)

    def action_client(self, action_type: Any, name: str) -> Any:
        from rclpy.action import ActionClient

        return ActionClient(self.rcl, resolve_type(action_type, "action"), name)

    def action_server(self, action_type: Any, name: str, execute: Callable[[Any], Any]) -> Any:
        from .action_server import LoopActionServer

        return LoopActionServer(self.rcl, resolve_type(action_type, "action"), name, execute, self._inbox)

    async def send_goal(self, client: Any, goal: Any, *, timeout: float | None = 5.0) -> GoalHandle:
        from . import goals

        return await goals.send_goal(client, goal, self._inbox, timeout)

    def timer(self, period: float, callback: Callable[[], Awaitable[None] | None]) -> LoopTimer:
        timer = LoopTimer(period, callback, name=f"timer of {self.fully_qualified_name}")
        self._timers = [*(t for t in self._timers if t.active), timer]  # forget cancelled ones
        return timer

    def node_names(self) -> list[str]:
        return self.rcl.get_fully_qualified_node_names()

    def topic_names_and_types(self) -> list[tuple[str, list[str]]]:
        return sorted(self.rcl.get_topic_names_and_types())

    def service_names_and_types(self, node: str | None = None) -> list[tuple[str, list[str]]]:
        if node is None:
            return sorted(self.rcl.get_service_names_and_types())
        namespace, _, name = node.rstrip("/").rpartition("/")
        try:
            found = self.rcl.get_service_names_and_types_by_node(name, namespace or "/")
        except NodeNameNonExistentError:  # no node of that name in the graph: it serves nothing
            return []
        return sorted(found)

    def publishers_of(self, topic: str) -> list[Endpoint]:
        return [_endpoint(info) for info in self.rcl.get_publishers_info_by_topic(topic)]

    def subscribers_of(self, topic: str) -> list[Endpoint]:
        return [_endpoint(info) for info in self.rcl.get_subscriptions_info_by_topic(topic)]

    async def node_answers(self, fully_qualified_name: str, timeout: float, *,
                           discover: bool = False) -> bool | None:
        from rcl_interfaces.srv import ListParameters

        service = f"{fully_qualified_name.rstrip('/')}/list_parameters"
        served = any(name == service for name, _ in self.rcl.get_service_names_and_types())
        if not served and not discover:
            return None
        client = self.rcl.create_client(ListParameters, service)
        try:
            await services.call(self.rcl, client, ListParameters.Request(depth=1), self._inbox, timeout)
        except ServiceUnavailableError:
            return None
        except (TimeoutError, ServerLostError):  # listed, but gone or not answering: a leftover
            return False
        finally:
            self.rcl.destroy_client(client)
        return True

    @property
    def parameters(self) -> JazzyParameters:
        if self._parameters is None:
            self._parameters = JazzyParameters(self.rcl)
        return self._parameters

    def set_log_level(self, level: str) -> None:
        from rclpy.logging import LoggingSeverity

        if not isinstance(level, str) or level.lower() not in LOG_LEVEL_NAMES:
            raise ValueError(f"a log level is one of {', '.join(LOG_LEVEL_NAMES)}, not {level!r}")
        self.rcl.get_logger().set_level(LoggingSeverity[level.upper()])

    def stamp(self) -> Any:
        return self.rcl.get_clock().now().to_msg()

    def close(self) -> None:
        for sub in list(self._subscriptions):
            sub.close()
        for service in self._services:
            service.cancel_pending()
        for timer in self._timers:
            timer.cancel()
        self._on_destroy(self)
        self.rcl.destroy_node()


def _endpoint(info: Any) -> Endpoint:
    """An ``Endpoint`` of rclpy's ``TopicEndpointInfo``."""
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    namespace = info.node_namespace.rstrip("/")
    return Endpoint(node=f"{namespace}/{info.node_name}", type=info.topic_type,
                    reliable=info.qos_profile.reliability == ReliabilityPolicy.RELIABLE,
                    transient_local=info.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL)
