"""The Monitor: the main process's node that evaluates the events no component owns."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from aiosugar_interfaces.srv import Describe
from std_msgs.msg import UInt64

from aiosugar._component.relay import BRIDGE_BACKLOG, BRIDGE_MATCH_TIMEOUT_S, BRIDGE_QOS, BridgeLink
from aiosugar._core.resources import AsyncResource
from aiosugar._engine.action import Action
from aiosugar._engine.engine import EventEngine
from aiosugar._engine.events import Event
from aiosugar._engine.introspection import reply
from aiosugar._engine.outcomes import EventRun
from aiosugar._engine.owner import Owner
from aiosugar._engine.topics import Topic
from aiosugar._launch.routing import MONITOR_NODE, BridgeRoute, RoutingPlan
from aiosugar.ros.abc import RosBridge

__all__ = ["BRIDGE_BACKLOG", "BRIDGE_MATCH_TIMEOUT_S", "BRIDGE_QOS", "Monitor", "bridge_event"]


def bridge_event(route: BridgeRoute) -> Event:
    """The component's side of a bridge: every trigger delivered on the bridge topic fires the
    actions (its ``BridgeInbox`` feeds them, once each)."""
    event = route.event
    return Event(Topic(route.topic, UInt64, qos_profile=BRIDGE_QOS), busy=event.busy,
                 queue_size=event.queue_size, keep_event_delay=event.keep_event_delay,
                 name=f"{event.name}@{route.component}")


class Monitor(Owner, AsyncResource):
    """Runs the Monitor's part of a routing plan on a node named ``monitor``: system actions,
    the Launcher's actions (same loop: an in-process hand-off), and one ``BridgeLink`` per bridge
    topic that forwards a callable event's triggers to its component until it is done with them
    (see ``aiosugar._component.relay``). ``rebind`` is the launcher's binding of the actions it
    runs (see ``ActionBinder``), applied to every action of the Monitor's engine."""

    def __init__(self, bridge: RosBridge, plan: RoutingPlan, namespace: str = "",
                 rebind: Callable[[Action], Action] | None = None,
                 on_run: Callable[[EventRun], None] | None = None) -> None:
        """``on_run`` gets every run of the events whose actions the Monitor or the launcher run
        (not the forwarding of a trigger to a component: that run is the component's)."""
        self.node = bridge.create_node(MONITOR_NODE, namespace)
        self._on_run = on_run
        self.engine = EventEngine(self.node, rebind=rebind, on_run=self._ran)
        #: the events whose actions the Monitor or the launcher run (a callable event whose only
        #: Monitor action is its bridge signal is not among them: its actions run in a component)
        self._runs_actions = {route.event.id for route in (*plan.monitor, *plan.launcher)}
        #: component name → the links forwarding triggers to it
        self.links: dict[str, list[BridgeLink]] = {}
        for route in (*plan.monitor, *plan.launcher):
            self.engine.add(route.event, list(route.actions))
        for bridge_route in plan.bridges:
            self._forward(bridge_route)
        self.node.serve(Describe, f"{MONITOR_NODE}/describe", self._describe)

    def describe(self) -> dict[str, Any]:
        """The ``monitor/describe`` document (schema version 1, without ``version``): its events
        (what ``EventEngine.describe_events`` gives) and its bridge links to components."""
        return {"kind": "monitor", "owner": MONITOR_NODE, "node": self.node.fully_qualified_name,
                "lifecycle_state": None, "health": None, "events": self.engine.describe_events(),
                "bridges": [{"component": link.component, "topic": link.topic, "state": link.state,
                             "pending": link.pending}
                            for links in self.links.values() for link in links],
                "fallbacks": None, "config": None}

    async def _describe(self, request: Describe.Request) -> Describe.Response:
        return reply(request, self.describe, "the Monitor")

    def _forward(self, route: BridgeRoute) -> None:
        """The Monitor's action for a bridge: hand each trigger to the route's ``BridgeLink``."""
        link = BridgeLink(self.node, route.topic, route.component, route.event.name, route.event.busy)
        self.engine.add(route.event, Action(link.signal, name=f"bridge({route.topic})"))
        link.stats = self.engine.stats(route.event)  # the event's counters in the Monitor
        self.links.setdefault(route.component, []).append(link)

    def _ran(self, run: EventRun) -> None:
        if self._on_run is not None and run.event.id in self._runs_actions:
            self._on_run(run)

    def watches(self, event: Event) -> bool:
        """True when the Monitor or the launcher run actions of ``event``."""
        return event.id in self._runs_actions

    async def wait_for(self, event: Event, timeout: float | None = None) -> EventRun:
        """The next run of ``event``'s actions by the Monitor or the launcher."""
        if not self.watches(event):
            raise ValueError(f"event '{event.name}' is not watched by the Monitor")
        return await self.engine.wait_for(event, timeout)

    def component_down(self, name: str) -> None:
        """``name``'s process died (it is being respawned): its triggers wait, by busy policy."""
        for link in self.links.get(name, ()):
            link.down()

    def component_back(self, name: str) -> None:
        """``name``'s process was respawned: its links send it every trigger it is not done with."""
        for link in self.links.get(name, ()):
            link.back()

    def component_gone(self, name: str) -> None:
        """``name`` will not come back (given up on, or no respawn): its triggers are dropped."""
        for link in self.links.get(name, ()):
            link.gone()

    async def start(self) -> None:
        """Start the Monitor's engine (its events are evaluated and their actions run from now)."""
        await self.engine.start()

    async def aclose(self) -> None:
        """Stop the engine, close the bridge links and the Monitor's node, whatever fails first."""
        try:
            await self.engine.aclose()
        finally:
            try:
                for links in self.links.values():
                    for link in links:
                        await link.aclose()
            finally:
                self.node.close()
