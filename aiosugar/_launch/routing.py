"""Routing: which owner evaluates each event and runs each of its actions (a pure function).

The routing decision tree of the architecture, per (event, action):

- topic condition + component action → that component (it subscribes to the topics itself);
- topic condition + system action → the Monitor;
- topic condition + anything else (recipe function, lifecycle action, log) → the Monitor
  evaluates, the Launcher runs it;
- callable condition + component action → the Monitor polls the callable and signals the
  component over the bridge topic ``/event_bridge/e_{event id}_{component}``;
- callable condition + system action → the Monitor; + anything else → the Launcher (the Monitor
  polls).

An event whose actions have several owners is watched by each of them, independently, with its
own actions in their original order. Whatever is not an ``Action`` is refused, as is a component
method that is not decorated with ``@component_action`` (``check_exposed``), a component action
of a component that is not in the recipe, or two components with one name.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from aiosugar._component.decorators import check_exposed
from aiosugar._component.relay import bridge_topic
from aiosugar._component.system_actions import LifecycleAction
from aiosugar._engine.action import Action, SystemAction
from aiosugar._engine.events import Event, component_owner

#: built-in component actions that change the lifecycle (routed like ``actions.start`` & co.)
LIFECYCLE_METHODS = frozenset({"start", "stop", "restart"})
MONITOR_NODE = "monitor"


@dataclass(frozen=True)
class Route:
    """An event and the actions one owner runs for it, in order."""

    event: Event
    actions: tuple[Action, ...]


@dataclass(frozen=True)
class BridgeRoute:
    """A callable event polled by the Monitor whose actions run in ``component``."""

    event: Event
    component: str
    topic: str
    actions: tuple[Action, ...]


@dataclass
class RoutingPlan:
    """Per owner, what it watches and runs."""

    #: component name → topic events it evaluates and the actions it runs
    components: dict[str, list[Route]] = field(default_factory=dict)
    #: events the Monitor evaluates and whose (system) actions it runs
    monitor: list[Route] = field(default_factory=list)
    #: events the Monitor evaluates and whose actions the Launcher runs
    launcher: list[Route] = field(default_factory=list)
    #: callable events signalled to a component over a bridge topic
    bridges: list[BridgeRoute] = field(default_factory=list)

    def describe(self) -> str:
        """A readable listing, one line per route (``aiosugar inspect`` prints it per event and action)."""
        lines = []
        for name, routes in self.components.items():
            lines += [f"component {name}: {_route_text(route)}" for route in routes]
        lines += [f"monitor: {_route_text(route)}" for route in self.monitor]
        lines += [f"launcher (monitor evaluates): {_route_text(route)}" for route in self.launcher]
        lines += [f"bridge {b.topic} -> {b.component}: {_route_text(Route(b.event, b.actions))}"
                  for b in self.bridges]
        return "\n".join(lines)


def route(events_actions: Mapping[Event, Action | Sequence[Action]],
          components: Iterable[Any]) -> RoutingPlan:
    """The routing plan of a recipe; ``TypeError``/``ValueError`` for what cannot be routed."""
    names = _component_names(components)
    plan = RoutingPlan(components={name: [] for name in names})
    for event, actions in events_actions.items():
        if not isinstance(event, Event):
            raise TypeError(f"routing: expected an Event as key, not {event!r}")
        owners: dict[tuple[str, str], list[Action]] = {}
        for action in [actions] if isinstance(actions, Action) else list(actions):
            owners.setdefault(_owner(event, action, names), []).append(action)
        for (kind, name), owned in owners.items():
            if kind == "component":
                if event.callable is None:
                    plan.components[name].append(Route(event, tuple(owned)))
                else:
                    plan.bridges.append(BridgeRoute(event, name, bridge_topic(event, name), tuple(owned)))
            elif kind == "monitor":
                plan.monitor.append(Route(event, tuple(owned)))
            else:
                plan.launcher.append(Route(event, tuple(owned)))
    return plan


def _owner(event: Event, action: Any, names: dict[str, None]) -> tuple[str, str]:
    if not isinstance(action, Action):
        raise TypeError(f"event '{event.name}': cannot route {action!r}: actions must be Action objects")
    if isinstance(action, SystemAction):
        return ("monitor", "")
    target = lifecycle_target(action)
    if target is not None:  # a component's own start/stop/restart included: the Launcher runs them
        _check_known(target[0], names, event, action)
        return ("launcher", "")
    component = component_of(action)
    if component is not None:
        check_exposed(action.method, f"event '{event.name}'")
        _check_known(component, names, event, action)
        return ("component", component)
    return ("launcher", "")


def lifecycle_target(action: Action) -> tuple[str, str] | None:
    """(component name, ``start``/``stop``/``restart``) when ``action`` changes a component's lifecycle."""
    if isinstance(action, LifecycleAction):
        return (str(action.component.node_name), action.method.__name__)
    component = component_of(action)
    name = getattr(action.method, "__name__", "")
    return (component, name) if component is not None and name in LIFECYCLE_METHODS else None


def component_of(action: Action) -> str | None:
    """The name of the component whose bound method ``action`` runs, if any."""
    owner = component_owner(action.method)
    return None if owner is None else str(owner.node_name)


def _check_known(component: str, names: dict[str, None], event: Event, action: Action) -> None:
    if component not in names:
        known = ", ".join(names) or "none"
        raise ValueError(f"event '{event.name}': action '{action.name}' belongs to component "
                         f"'{component}', which is not in the recipe (known: {known})")


def _component_names(components: Iterable[Any]) -> dict[str, None]:
    """The recipe's component names, in order (a dict: ordered and quick to test)."""
    names: dict[str, None] = {}
    for component in components:
        if not getattr(type(component), "__aiosugar_component__", False):
            raise TypeError(f"routing: expected components, not {component!r}")
        if component.node_name in names:
            raise ValueError(f"two components are named '{component.node_name}'")
        if component.node_name == MONITOR_NODE:
            raise ValueError(f"a component cannot be named '{MONITOR_NODE}': the Monitor's node is")
        names[component.node_name] = None
    return names


def _route_text(route: Route) -> str:
    return f"{route.event.name} ({route.event.kind}) -> {', '.join(a.name for a in route.actions)}"
