"""What a component says about itself: its state snapshot (``ComponentSnapshot``, what
``Launcher.components`` maps each component to), the report a component process sends with each
heartbeat, and the document of its ``<name>/describe`` service (schema in
``aiosugar._engine.introspection``; the keys are listed in ``docs/guides/cli.md``).

Everything here only reads: building a snapshot, a report or a document changes nothing in the
component (no counter, no blackboard entry, no fallback budget).
"""

from __future__ import annotations

import dataclasses
import math
import time
import types
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import attrs
from aiosugar_interfaces.msg import ComponentStatus

from aiosugar._component.fallbacks import FallbackAttempt, FallbacksState
from aiosugar._engine.introspection import plain
from aiosugar._engine.outcomes import EventStats

#: the health code names, as ``aiosugar ps`` prints them
HEALTH_LABELS = {ComponentStatus.STATUS_HEALTHY: "healthy",
                 ComponentStatus.STATUS_FAILURE_ALGORITHM_LEVEL: "algorithm failure",
                 ComponentStatus.STATUS_FAILURE_COMPONENT_LEVEL: "component failure",
                 ComponentStatus.STATUS_FAILURE_SYSTEM_LEVEL: "system failure",
                 ComponentStatus.STATUS_GENERAL_FAILURE: "general failure"}
_STATS_FIELDS = frozenset(field.name for field in dataclasses.fields(EventStats))


@dataclass(frozen=True)
class ComponentHealth:
    """A component's health as its ``health_status`` last reported it: the ``ComponentStatus``
    ``code`` (``STATUS_HEALTHY`` is 0), its ``label`` (``healthy``, ``algorithm failure`` ...),
    ``msg`` and the failure's sources."""

    code: int
    label: str
    msg: str
    src_algorithms: tuple[str, ...] = ()
    src_components: tuple[str, ...] = ()
    src_topics: tuple[str, ...] = ()

    @property
    def healthy(self) -> bool:
        return self.code == ComponentStatus.STATUS_HEALTHY

    @staticmethod
    def of(msg: Any) -> ComponentHealth:
        """The health a ``ComponentStatus`` message reports."""
        code = int(msg.status)
        return ComponentHealth(code, HEALTH_LABELS.get(code, f"status {code}"), str(msg.msg),
                               tuple(msg.src_algorithms), tuple(msg.src_components), tuple(msg.src_topics))

    @staticmethod
    def from_dict(data: Mapping[str, Any]) -> ComponentHealth:
        code = int(data["code"])
        return ComponentHealth(code, HEALTH_LABELS.get(code, f"status {code}"), str(data.get("msg", "")),
                               *(tuple(map(str, data.get(key, ()))) for key in
                                 ("src_algorithms", "src_components", "src_topics")))


@dataclass(frozen=True)
class ComponentSnapshot:
    """One component of a running system at one moment, wherever it runs (``Launcher.components``).

    - ``lifecycle_state``: ``unconfigured``, ``inactive``, ``active``, ``finalized``, a transition,
      ``detached`` (not attached: the launcher is not running), and for a component process also
      ``spawning`` (started, not attached yet) and ``exited`` (ended; a respawn may follow).
    - ``mode``: ``in-process`` (in the launcher's process) or ``process`` (a process of its own).
    - ``pid``: the OS process the component runs in, so the launcher's own pid for an
      ``in-process`` one; None while no process of it runs (a component process before it is
      spawned, or the launcher not running).
    - ``health``: the last health it reported (None: a component process that has not reported
      one yet).
    - ``restarts`` / ``restart_budget``: respawns of its process in a row and the policy's
      ``max_retries`` (``Launcher.on_process_fail``; the budget comes back after its
      ``stable_period``); ``restart_budget`` is None without a respawn policy and for an
      ``in-process`` component, whose ``restarts`` is 0. ``respawns`` counts every respawn
      that came back since the launcher started.
    - ``heartbeat_age``: seconds since its last status heartbeat (for a component process, since
      the launcher last received one over its control pipe: what liveness judges); None before
      the first.
    - ``uptime``: seconds since the component (its current process) was attached; None when not.
    - ``fallbacks``: where its fallbacks are (``BaseComponent.fallbacks_state``).
    - ``events``: the counters of the events it watches, by event name (an event's id when two
      share a name), while it is active (empty otherwise: an engine's counters end with it).

    For a component process, ``health``, ``fallbacks`` and ``events`` are as of its last
    heartbeat report (``heartbeat_age`` says how old: ``1/config.status_rate`` s at most while it
    runs); the rest is the launcher's own knowledge, current.
    """

    name: str
    lifecycle_state: str
    mode: Literal["in-process", "process"]
    pid: int | None
    health: ComponentHealth | None
    restarts: int
    restart_budget: int | None
    respawns: int
    heartbeat_age: float | None
    uptime: float | None
    fallbacks: FallbacksState
    events: Mapping[str, EventStats]

    def to_dict(self) -> dict[str, Any]:
        """The snapshot as JSON-ready data (what ``describe_system`` and ``aiosugar ps --json`` show)."""
        return {"name": self.name, "lifecycle_state": self.lifecycle_state, "mode": self.mode,
                "pid": self.pid, "health": None if self.health is None else health_dict(self.health),
                "restarts": self.restarts, "restart_budget": self.restart_budget, "respawns": self.respawns,
                "heartbeat_age": _finite(self.heartbeat_age), "uptime": _finite(self.uptime),
                "fallbacks": fallbacks_dict(self.fallbacks),
                "events": {name: dataclasses.asdict(stats) for name, stats in self.events.items()}}


def health_dict(health: ComponentHealth) -> dict[str, Any]:
    return {"code": health.code, "label": health.label, "msg": health.msg,
            "src_algorithms": list(health.src_algorithms), "src_components": list(health.src_components),
            "src_topics": list(health.src_topics)}


def fallbacks_dict(state: FallbacksState) -> dict[str, Any]:
    return {"gave_up": state.gave_up, "running": state.running,
            "attempts": [dataclasses.asdict(attempt) for attempt in state.attempts]}


def fallbacks_from(data: Any) -> FallbacksState:
    """The ``FallbacksState`` of ``fallbacks_dict``'s data (an empty one for anything else)."""
    if not isinstance(data, Mapping):
        return NO_FALLBACKS
    attempts = tuple(FallbackAttempt(str(a["slot"]), str(a["action"]), int(a["number"]), bool(a["recovered"]),
                                     None if a.get("error") is None else str(a["error"]))
                     for a in data.get("attempts", ()) if isinstance(a, Mapping))
    return FallbacksState(bool(data.get("gave_up")), bool(data.get("running")), attempts)


NO_FALLBACKS = FallbacksState(gave_up=False, running=False, attempts=())


def event_stats(component: Any) -> list[dict[str, Any]]:
    """The id, name and counters of every event ``component``'s engine watches (none while it is
    not active)."""
    engine = component.engine
    if engine is None:
        return []
    return [{"id": event["id"], "name": event["name"], "stats": event["stats"]}
            for event in engine.describe_events()]


def stats_by_name(events: Any) -> Mapping[str, EventStats]:
    """``event_stats``'s list as ``ComponentSnapshot.events`` (read-only, by name; by id for a
    name two events share)."""
    if not isinstance(events, list):
        return types.MappingProxyType({})
    rows = [event for event in events
            if isinstance(event, Mapping) and isinstance(event.get("stats"), Mapping)]
    names = [str(event.get("name")) for event in rows]
    found = {}
    for event, name in zip(rows, names, strict=True):
        key = name if names.count(name) == 1 else str(event.get("id"))
        found[key] = EventStats(**{k: int(v) for k, v in event["stats"].items() if k in _STATS_FIELDS})
    return types.MappingProxyType(found)


def report(component: Any) -> dict[str, Any]:
    """What a component process sends with each heartbeat: its health, fallbacks and counters."""
    return {"health": health_dict(ComponentHealth.of(component.health_status.msg)),
            "fallbacks": fallbacks_dict(component.fallbacks_state), "events": event_stats(component)}


def snapshot_here(component: Any, pid: int) -> ComponentSnapshot:
    """The snapshot of ``component`` running in this process (``pid``: this process's)."""
    attached = component.attached_at
    beat = component.health_status.last_beat
    now = time.monotonic()
    return ComponentSnapshot(
        name=component.node_name, lifecycle_state=component.lifecycle_state, mode="in-process",
        pid=pid if attached is not None else None, health=ComponentHealth.of(component.health_status.msg),
        restarts=0, restart_budget=None, respawns=0, heartbeat_age=None if beat is None else now - beat,
        uptime=None if attached is None else now - attached, fallbacks=component.fallbacks_state,
        events=stats_by_name(event_stats(component)))


def describe(component: Any) -> dict[str, Any]:
    """The ``<name>/describe`` document of ``component`` (schema version 1, without ``version``)."""
    engine = component.engine
    if engine is not None:
        events = engine.describe_events()
    else:  # not active: what it will watch, without counters or entries
        events = [{"id": event.id, "name": event.name, "kind": event.kind,
                   "topics": [topic.name for topic in event.topics()], "busy": event.busy,
                   "queue_size": event.queue_size, "on_change": event.on_change,
                   "handle_once": event.handle_once, "armed": False, "stats": None, "entries": []}
                  for event, _ in (*component._events, *component._routed)]
    config = component.config
    return {"kind": "component", "owner": component.node_name,
            "node": None if component.node is None else component.node.fully_qualified_name,
            "lifecycle_state": component.lifecycle_state,
            "health": health_dict(ComponentHealth.of(component.health_status.msg)),
            "events": events, "fallbacks": {**fallbacks_dict(component.fallbacks_state),
                                             "declared": _declared_fallbacks(component.fallbacks)},
            "config": {"class": f"{type(config).__module__}.{type(config).__qualname__}",
                       "file": component.config_file, "values": plain(attrs.asdict(config, recurse=True))}}


def _declared_fallbacks(fallbacks: Any) -> dict[str, Any] | None:
    """Per slot, its actions and attempts per action (None: the component has no fallbacks)."""
    if fallbacks is None:
        return None
    from aiosugar._component.fallbacks import SLOTS

    slots: dict[str, Any] = {"rate": fallbacks.rate}
    for slot in SLOTS:
        fallback = getattr(fallbacks, slot)
        slots[slot] = None if fallback is None else {
            "actions": [action.name for action in fallback.actions],
            "attempts_per_action": fallback.attempts_per_action}
    return slots


def _finite(value: float | None) -> float | None:
    return value if value is None or math.isfinite(value) else None


def snapshot_from_report(name: str, state: str, pid: int | None, report: Any, last_beat: float | None,
                         attached_at: float | None, *, restarts: int, budget: int | None,
                         respawns: int) -> ComponentSnapshot:
    """The snapshot of a component process from what its launcher knows (``state``, ``pid``,
    when it attached and last beat) and its last heartbeat ``report`` (``report``: None before
    the first; a malformed one gives no health, fallbacks nor counters, rather than raising)."""
    now = time.monotonic()
    health: ComponentHealth | None = None
    fallbacks, events = NO_FALLBACKS, stats_by_name(None)
    if isinstance(report, Mapping):
        try:
            health = ComponentHealth.from_dict(report["health"])
            fallbacks = fallbacks_from(report.get("fallbacks"))
            events = stats_by_name(report.get("events"))
        except (KeyError, TypeError, ValueError):
            health, fallbacks, events = None, NO_FALLBACKS, stats_by_name(None)
    return ComponentSnapshot(
        name=name, lifecycle_state=state, mode="process", pid=pid, health=health, restarts=restarts,
        restart_budget=budget, respawns=respawns,
        heartbeat_age=None if last_beat is None else now - last_beat,
        uptime=None if attached_at is None else now - attached_at, fallbacks=fallbacks, events=events)
