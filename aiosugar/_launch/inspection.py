"""The system view of a recipe: its routing, per event and action, as JSON-ready data (a pure function).

``system_view(declaration, plan)`` says, for every event a launcher declares, how it is
triggered and, for each of its actions in the recipe's order, which owner runs it (a component,
the Monitor or the Launcher), which owner evaluates the event for it, which of the six execution
flows of the architecture it takes, over which bridge topic, and why. Nothing is started: it
reads declarations and a ``RoutingPlan`` only. ``aiosugar inspect`` prints it; its keys are a
versioned schema (``SCHEMA``, ``SCHEMA_VERSION``) documented in ``docs/guides/cli.md``.

The flow of an (event, action) pair follows from where the plan put the action and from the
event's trigger: a callable condition is polled by the Monitor in the recipe's process (flows
4 to 6); every other trigger (a topic condition, any message on a topic, a ``silent_for``
deadline) is evaluated by whoever subscribes to its topics (flows 1 to 3).

1. topic condition → system action: the Monitor evaluates and runs it;
2. topic condition → component action: the component evaluates and runs it;
3. topic condition → recipe or launcher action: the Monitor evaluates, the Launcher runs it;
4. callable condition → system action: the Monitor polls and runs it;
5. callable condition → component action: the Monitor polls and signals the component over a
   bridge topic, the component runs it;
6. callable condition → recipe or launcher action: the Monitor polls, the Launcher runs it.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

from aiosugar._component.relay import ack_topic
from aiosugar._component.system_actions import ComponentMethodAction, LifecycleAction, ShutdownAction
from aiosugar._engine.action import Action, SystemAction
from aiosugar._engine.conditions import AllOf, AnyOf, Condition, Leaf, Not
from aiosugar._engine.events import Event
from aiosugar._engine.topics import Topic
from aiosugar._launch.routing import MONITOR_NODE, RoutingPlan, component_of, lifecycle_target

#: the ``schema`` key of a system view
SCHEMA = "aiosugar.inspect"
#: the ``version`` key of a system view: raised when a key changes meaning or goes away
SCHEMA_VERSION = 1
#: the owner name of the actions the Launcher runs (the recipe's process)
LAUNCHER_OWNER = "launcher"
#: the message type of a bridge topic and of its acknowledgements
BRIDGE_TYPE = "std_msgs/msg/UInt64"

_OPERATOR_TEXT = {"equals": "==", "not_equals": "!=", "greater_than": ">", "greater_or_equal": ">=",
                  "less_than": "<", "less_or_equal": "<="}
_TRIGGER_LABELS = {"condition": "topic condition", "on_any": "any message", "deadline": "deadline",
                   "callable": "polled callable"}


@dataclass(frozen=True)
class Flow:
    """One of the six execution flows of the architecture (the seed's "Execution Flows")."""

    number: int
    #: a stable identifier (``topic-monitor`` …)
    name: str
    #: the seed's title of the flow
    title: str
    #: who evaluates the event (``monitor`` or ``component``)
    evaluated_by: str
    #: who runs the action (``monitor``, ``component`` or ``launcher``)
    run_by: str


FLOWS: tuple[Flow, ...] = (
    Flow(1, "topic-monitor", "Topic Condition → Monitor Action", "monitor", "monitor"),
    Flow(2, "topic-component", "Topic Condition → Component Action", "component", "component"),
    Flow(3, "topic-launcher", "Topic Condition → Launcher Action", "monitor", "launcher"),
    Flow(4, "callable-monitor", "Callable Condition → Monitor Action", "monitor", "monitor"),
    Flow(5, "callable-bridge-component", "Callable Condition → Component Action (Bridge)", "monitor",
         "component"),
    Flow(6, "callable-launcher", "Callable Condition → Launcher Action", "monitor", "launcher"),
)


class Declaration(NamedTuple):
    """What a launcher declares, as it stands (``Launcher._declaration()``); nothing routed or started."""

    namespace: str
    #: the components, in the order they were added
    components: tuple[Any, ...]
    #: names of the components that run in a process of their own
    in_own_process: frozenset[str]
    #: names of the components activated at bringup
    to_activate: frozenset[str]
    #: each event with its actions, in the order they were added
    events_actions: Mapping[Event, Sequence[Action]]


def flow_of(event: Event, run_by: str) -> Flow:
    """The flow an action of ``event`` takes when ``run_by`` (``monitor``, ``component`` or
    ``launcher``) runs it."""
    callable_trigger = event.callable is not None
    return next(flow for flow in FLOWS if flow.run_by == run_by and (flow.number > 3) == callable_trigger)


def action_kind(action: Action) -> str:
    """What ``action`` is, in the order the routing tells them apart: ``system`` (a
    ``SystemAction``: publish, service request, action goal, a call of a component's method such
    as ``update_parameter``), ``lifecycle`` (start, stop or restart a component), ``component`` (a
    component's own method), ``shutdown``, or ``recipe`` (any other function: the recipe's, ``log``)."""
    if isinstance(action, SystemAction):
        return "system"
    if lifecycle_target(action) is not None:
        return "lifecycle"
    if component_of(action) is not None:
        return "component"
    return "shutdown" if isinstance(action, ShutdownAction) else "recipe"


def system_view(declaration: Declaration, plan: RoutingPlan) -> dict[str, Any]:
    """The JSON-ready view of a recipe routed by ``plan`` (its launcher's ``routing()``): keys as
    documented in ``docs/guides/cli.md``; events and actions in the recipe's order. An action
    the plan does not place (the plan of another declaration) raises ``ValueError``."""
    placed = _placements(plan)
    events = []
    for event, actions in declaration.events_actions.items():
        rows = []
        for index, action in enumerate(actions):
            where = placed.get((event.id, id(action)))
            if where is None:
                raise ValueError(f"event '{event.name}': action '{action.name}' is not in the routing plan")
            rows.append(_action_view(index, event, action, *where))
        watched_by = list(dict.fromkeys(row["evaluated_by"] for row in rows))
        events.append({**_event_view(event), "watched_by": watched_by, "actions": rows})
    counts = {flow.number: 0 for flow in FLOWS}
    for event_view in events:
        for row in event_view["actions"]:
            counts[row["flow"]] += 1
    return {
        "schema": SCHEMA,
        "version": SCHEMA_VERSION,
        "namespace": declaration.namespace or "/",
        "components": [_component_view(component, declaration) for component in declaration.components],
        "events": events,
        "bridges": [{"topic": link.topic, "ack_topic": ack_topic(link.topic), "type": BRIDGE_TYPE,
                     "event_id": link.event.id, "event": link.event.name, "from": MONITOR_NODE,
                     "to": link.component, "actions": [action.name for action in link.actions]}
                    for link in plan.bridges],
        "flows": [{"number": flow.number, "name": flow.name, "title": flow.title,
                   "evaluated_by": flow.evaluated_by, "run_by": flow.run_by, "actions": counts[flow.number]}
                  for flow in FLOWS],
    }


def condition_text(trigger: Condition | Any) -> str:
    """A condition as a recipe writes it: ``battery.msg.data < 10.0``,
    ``(a.msg.data > 1) & ~b.msg.data.is_in([1, 2])``."""
    if isinstance(trigger, Leaf):
        where = trigger.topic.name if not trigger.path else _path_text(trigger)
        if trigger.op is None:
            return where
        symbol = _OPERATOR_TEXT.get(trigger.op)
        ref = json.dumps(trigger.ref) if isinstance(trigger.ref, str) else repr(trigger.ref)
        return f"{where} {symbol} {ref}" if symbol else f"{where}.{trigger.op}({ref})"
    if isinstance(trigger, AllOf | AnyOf):
        joint = " & " if isinstance(trigger, AllOf) else " | "
        return joint.join(_grouped(child) for child in trigger.children)
    if isinstance(trigger, Not):
        return f"~{_grouped(trigger.child)}"
    return repr(trigger)


def _grouped(condition: Condition) -> str:
    """A part of a compound condition, parenthesised as the recipe has to write it."""
    text = condition_text(condition)
    compared = isinstance(condition, Leaf) and condition.op in _OPERATOR_TEXT
    return f"({text})" if compared or isinstance(condition, AllOf | AnyOf) else text


def _path_text(leaf: Leaf) -> str:
    text = f"{leaf.topic.name}.msg"
    for element in leaf.path:
        text += f"[{element}]" if isinstance(element, int) else f".{element}"
    return text


def _placements(plan: RoutingPlan) -> dict[tuple[str, int], tuple[str, str, str | None]]:
    """(event id, action identity) → (run by, owner name, bridge topic) for every action of ``plan``."""
    owned: list[tuple[Event, tuple[Action, ...], tuple[str, str, str | None]]] = [
        *((r.event, r.actions, ("component", name, None)) for name, routes in plan.components.items()
          for r in routes),
        *((r.event, r.actions, ("monitor", MONITOR_NODE, None)) for r in plan.monitor),
        *((r.event, r.actions, ("launcher", LAUNCHER_OWNER, None)) for r in plan.launcher),
        *((b.event, b.actions, ("component", b.component, b.topic)) for b in plan.bridges)]
    return {(event.id, id(action)): where for event, actions, where in owned for action in actions}


def _event_view(event: Event) -> dict[str, Any]:
    if event.callable is not None:
        text = f"{_callable_name(event.callable)}() polled at {event.check_rate:g} Hz"
    elif event.deadline is not None:
        text = f"no message on {event.deadline.topic.name} for {event.deadline.seconds:g} s"
    elif event.topic is not None:
        text = f"every message on {event.topic.name}"
    else:
        text = condition_text(event.condition)
    return {
        "id": event.id,
        "name": event.name,
        "trigger": {
            "kind": event.kind,
            "label": _TRIGGER_LABELS[event.kind],
            "text": text,
            "silent_for": None if event.deadline is None else event.deadline.seconds,
            "callable": None if event.callable is None else _callable_name(event.callable),
            "check_rate": event.check_rate,
        },
        "topics": [_topic_view(topic) for topic in event.topics()],
        "on_change": event.on_change,
        "handle_once": event.handle_once,
        "keep_event_delay": event.keep_event_delay,
        "busy": event.busy,
    }


def _topic_view(topic: Topic) -> dict[str, Any]:
    return {"name": topic.name, "type": topic.msg_type, "data_timeout": topic.data_timeout}


def _action_view(index: int, event: Event, action: Action, run_by: str, owner: str,
                 bridge: str | None) -> dict[str, Any]:
    flow = flow_of(event, run_by)
    evaluated_by = owner if flow.evaluated_by == "component" else MONITOR_NODE
    return {"index": index, "name": action.name, "kind": action_kind(action), "owner": owner,
            "owner_kind": run_by, "evaluated_by": evaluated_by, "flow": flow.number, "flow_name": flow.name,
            "bridge_topic": bridge, "reason": _reason(event, action, owner, bridge)}


def _reason(event: Event, action: Action, owner: str, bridge: str | None) -> str:
    """Why ``action`` of ``event`` runs at ``owner``: the branch of the routing decision tree it took."""
    kind = action_kind(action)
    watcher = ("the Monitor polls the event's callable" if event.callable is not None
               else "the Monitor subscribes to the event's topics and evaluates it")
    if kind == "system":
        what = (f"a call of a method of component '{action.component}' through its execute_method "
                "service" if isinstance(action, ComponentMethodAction)
                else "a system action (publish, service request, action goal)")
        return f"{what}: the Monitor runs it on its node; {watcher}"
    if kind == "lifecycle":
        target = lifecycle_target(action)
        assert target is not None
        how = "" if isinstance(action, LifecycleAction) else ", called as the component's own method"
        return (f"changes the lifecycle of component '{target[0]}' ({target[1]}{how}): the Launcher runs "
                f"it, as it owns the components and their processes; {watcher} and hands each trigger over")
    if kind == "component":
        if bridge is not None:
            return (f"a method of component '{owner}' on a callable condition: the callable lives in the "
                    f"recipe's process, so the Monitor polls it and signals each trigger to '{owner}' over "
                    f"the bridge topic {bridge}; '{owner}' runs the action")
        return (f"a method of component '{owner}': '{owner}' subscribes to the event's topics, "
                "evaluates it and runs the action itself")
    what = ("shuts the system down" if kind == "shutdown"
            else "a recipe function (not a component's method nor a system action)")
    return f"{what}: the Launcher runs it in the recipe's process; {watcher} and hands each trigger over"


def _component_view(component: Any, declaration: Declaration) -> dict[str, Any]:
    name = str(component.node_name)
    cls = type(component)
    return {"name": name, "class": f"{cls.__module__}.{cls.__qualname__}",
            "process": "own" if name in declaration.in_own_process else LAUNCHER_OWNER,
            "activate_on_start": name in declaration.to_activate}


def _callable_name(fn: Any) -> str:
    """``fn``'s qualified name within its module (``is_low``, ``Robot.ready``, ``<lambda>``)."""
    return str(getattr(fn, "__qualname__", None) or getattr(fn, "__name__", None) or type(fn).__qualname__)
