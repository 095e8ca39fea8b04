"""The Monitor: the main process's node that evaluates the events no component owns."""

from __future__ import annotations

import asyncio
import itertools
from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import UInt64

from .action import Action
from .engine import EventEngine
from .events import Event
from .ros.abc import RosBridge
from .routing import MONITOR_NODE, BridgeRoute, RoutingPlan
from .topics import Topic

#: Bridge topics: reliable and volatile. A trigger waits (up to ``BRIDGE_MATCH_TIMEOUT_S``) for the
#: component to subscribe, so none is lost before it does; transient-local would instead replay old
#: triggers each time the component is activated again. Each message carries a sequence number.
BRIDGE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
BRIDGE_MATCH_TIMEOUT_S = 30.0
_MATCH_POLL_S = 0.01


def bridge_event(route: BridgeRoute) -> Event:
    """The component's side of a bridge: every message on the bridge topic fires the actions."""
    event = route.event
    return Event(Topic(route.topic, UInt64, qos_profile=BRIDGE_QOS), busy=event.busy,
                 queue_size=event.queue_size, keep_event_delay=event.keep_event_delay,
                 name=f"{event.name}@{route.component}")


class Monitor:
    """Runs the Monitor's part of a routing plan on a node named ``monitor``: system actions,
    the Launcher's actions (same loop: an in-process hand-off), and one long-lived publisher per
    bridge topic that signals a callable event's trigger to its component."""

    def __init__(self, bridge: RosBridge, plan: RoutingPlan, namespace: str = "") -> None:
        self.node = bridge.create_node(MONITOR_NODE, namespace)
        self.engine = EventEngine(self.node)
        for route in (*plan.monitor, *plan.launcher):
            self.engine.add(route.event, list(route.actions))
        for bridge_route in plan.bridges:
            self.engine.add(bridge_route.event, self._signal(bridge_route))

    def _signal(self, route: BridgeRoute) -> Action:
        publisher = self.node.publisher(route.topic, UInt64, BRIDGE_QOS)
        sequence = itertools.count(1)

        async def signal() -> int:
            try:
                async with asyncio.timeout(BRIDGE_MATCH_TIMEOUT_S):
                    while publisher.get_subscription_count() == 0:  # no graph event in Jazzy
                        await asyncio.sleep(_MATCH_POLL_S)
            except TimeoutError:
                raise TimeoutError(f"component '{route.component}' did not subscribe to {route.topic} "
                                   f"within {BRIDGE_MATCH_TIMEOUT_S} s; trigger not delivered") from None
            number = next(sequence)
            publisher.publish(UInt64(data=number))
            return number

        return Action(signal, name=f"bridge({route.topic})")

    async def __aenter__(self) -> Monitor:
        await self.engine.__aenter__()
        return self

    async def __aexit__(self, *exc_info: Any) -> None:
        try:
            await self.engine.__aexit__(*exc_info)
        finally:
            self.node.destroy()
