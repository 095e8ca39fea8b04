"""A component's health (Sugarcoat's ``Status``), published where ROS tools and events see it.

The component publishes it on ``<name>/status`` (``aiosugar_interfaces/msg/ComponentStatus``) at
once when it changes and as a heartbeat every ``1/config.status_rate`` s while attached (a
component process also reports each heartbeat to its launcher over its private control pipe:
that, not the ROS topic, is what the launcher's liveness check reads), and mirrors it on ``/diagnostics``
(``diagnostic_msgs/DiagnosticArray``: healthy is OK, an algorithm failure WARN, the rest ERROR).
Each setter replaces the previous state: the sources of a failure are cleared on recovery.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable
from typing import Any

from aiosugar_interfaces.msg import ComponentStatus
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Header

log = logging.getLogger("aiosugar.component")

DIAGNOSTICS_TOPIC = "/diagnostics"
_LEVELS = {ComponentStatus.STATUS_HEALTHY: DiagnosticStatus.OK,
           ComponentStatus.STATUS_FAILURE_ALGORITHM_LEVEL: DiagnosticStatus.WARN}
_MESSAGES = {ComponentStatus.STATUS_HEALTHY: "healthy",
             ComponentStatus.STATUS_FAILURE_ALGORITHM_LEVEL: "algorithm failure",
             ComponentStatus.STATUS_FAILURE_COMPONENT_LEVEL: "component failure",
             ComponentStatus.STATUS_FAILURE_SYSTEM_LEVEL: "system failure",
             ComponentStatus.STATUS_GENERAL_FAILURE: "general failure"}


class Status:
    """The health of component ``component``; every listener (``on_change``, ``add_listener``) is
    called with every change, in the thread that made it (a sync action runs in a worker thread)."""

    def __init__(self, component: str, on_change: Callable[[ComponentStatus], None] | None = None) -> None:
        self.component = component
        self._listeners: tuple[Callable[[ComponentStatus], None], ...] = ()
        self._beat_listeners: tuple[Callable[[], None], ...] = ()
        if on_change is not None:
            self.add_listener(on_change)
        self.msg = ComponentStatus(status=ComponentStatus.STATUS_HEALTHY, msg=_MESSAGES[0])
        #: when the last heartbeat was (``time.monotonic()``), None before the first
        self.last_beat: float | None = None

    def add_heartbeat_listener(self, listener: Callable[[], None]) -> None:
        """Call ``listener()`` at every heartbeat of the component's publisher, on the loop (a
        component process reports its liveness to its launcher this way)."""
        self._beat_listeners = (*self._beat_listeners, listener)

    def heartbeat(self) -> None:
        """One heartbeat (the ``StatusPublisher`` calls it on its timer, on the loop)."""
        self.last_beat = time.monotonic()
        for listener in self._beat_listeners:
            try:
                listener()
            except Exception:  # one listener must not keep the beat from the others
                log.exception("%s: a heartbeat listener failed", self.component)

    def add_listener(self, listener: Callable[[ComponentStatus], None]) -> None:
        self._listeners = (*self._listeners, listener)

    def remove_listener(self, listener: Callable[[ComponentStatus], None]) -> None:
        self._listeners = tuple(known for known in self._listeners if known != listener)

    @property
    def code(self) -> int:
        return int(self.msg.status)

    @property
    def is_healthy(self) -> bool:
        return self.code == ComponentStatus.STATUS_HEALTHY

    def set_healthy(self, msg: str | None = None) -> None:
        self._set(ComponentStatus.STATUS_HEALTHY, msg)

    def set_fail_algorithm(self, algorithm_names: Iterable[str] = (), msg: str | None = None) -> None:
        self._set(ComponentStatus.STATUS_FAILURE_ALGORITHM_LEVEL, msg, algorithms=algorithm_names)

    def set_fail_component(self, component_names: Iterable[str] | None = None,
                           msg: str | None = None) -> None:
        """A failure of components (this one when none are named)."""
        names = [self.component] if component_names is None else component_names
        self._set(ComponentStatus.STATUS_FAILURE_COMPONENT_LEVEL, msg, components=names)

    def set_fail_system(self, component_names: Iterable[str] = (), topic_names: Iterable[str] = (),
                        msg: str | None = None) -> None:
        self._set(ComponentStatus.STATUS_FAILURE_SYSTEM_LEVEL, msg, components=component_names,
                  topics=topic_names)

    def set_failure(self, msg: str | None = None) -> None:
        """A general failure (no level or source)."""
        self._set(ComponentStatus.STATUS_GENERAL_FAILURE, msg)

    def _set(self, code: int, msg: str | None, algorithms: Iterable[str] = (), components: Iterable[str] = (),
             topics: Iterable[str] = ()) -> None:
        new = ComponentStatus(status=code, msg=msg or _MESSAGES[code], src_algorithms=_names(algorithms),
                              src_components=_names(components), src_topics=_names(topics))
        if new == self.msg:
            return
        self.msg = new
        for listener in self._listeners:
            try:
                listener(new)
            except Exception:  # one listener must not keep the change from the others
                log.exception("%s: a status listener failed", self.component)

    def diagnostics(self, node_name: str, stamp: object) -> DiagnosticArray:
        """The status as a ``/diagnostics`` array for node ``node_name``."""
        msg = self.msg
        values = [KeyValue(key="status", value=str(msg.status))]
        values += [KeyValue(key=key, value=", ".join(names)) for key, names in
                   (("src_algorithms", msg.src_algorithms), ("src_components", msg.src_components),
                    ("src_topics", msg.src_topics)) if names]
        status = DiagnosticStatus(level=_LEVELS.get(msg.status, DiagnosticStatus.ERROR), name=node_name,
                                  message=msg.msg, hardware_id=self.component, values=values)
        return DiagnosticArray(header=Header(stamp=stamp), status=[status])


class StatusPublisher:
    """Publishes a component's ``Status`` on its node: on every change and as a heartbeat."""

    def __init__(self, node: Any, status: Status, rate: float) -> None:
        self._node = node
        self._status = status
        self._publisher = node.publisher(f"{status.component}/status", ComponentStatus, 10)
        self._diagnostics = node.publisher(DIAGNOSTICS_TOPIC, DiagnosticArray, 10)
        status.add_listener(self._on_change)
        self._heartbeat = node.timer(1.0 / rate, self._beat)

    def _on_change(self, _msg: ComponentStatus) -> None:
        self.publish()

    def _beat(self) -> None:
        try:
            self.publish()
        finally:  # the process is alive even when its ROS side fails
            self._status.heartbeat()

    def publish(self) -> None:
        self._publisher.publish(self._status.msg)
        stamp = self._node.stamp()
        self._diagnostics.publish(self._status.diagnostics(self._node.fully_qualified_name, stamp))

    def retime(self, rate: float) -> None:
        """Beat at ``rate`` Hz from now on (the next beat is ``1/rate`` s from now)."""
        self._heartbeat.retime(1.0 / rate)

    def close(self) -> None:
        self._heartbeat.cancel()
        self._status.remove_listener(self._on_change)


def _names(names: Iterable[str]) -> list[str]:
    if isinstance(names, str):
        return [names]
    return [str(name) for name in names]
