"""Where each action of a recipe runs: :func:`route` and the plan it returns."""

from ._launch.routing import BridgeRoute, Route, RoutingPlan, bridge_topic, route

__all__ = ["BridgeRoute", "Route", "RoutingPlan", "bridge_topic", "route"]
