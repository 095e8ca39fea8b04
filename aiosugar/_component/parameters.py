"""A component's configuration as ROS parameters, so the standard parameter services (``ros2
param get/set``) read and set it.

Every field whose value is a bool, int, float or str is declared on the component's node. A set
request is validated against the attrs class and the component (``check_config``; an invalid
value is refused with the validator's message; so is a value of another type than the field's, a
NaN, and a string longer than ``MAX_STRING_CHARS``), its values are stored in the config's own
representation (``run_type`` ``"TIMED"`` is stored, and read back, as ``"timed"``), and it is
applied to the component (``_use_config``: effective at once, reported to the launcher) before
the request is answered, or, when the loop does not apply it within ``APPLY_WAIT_S``, logged and
applied as soon as the loop runs. Changes made through the component (``set_param``,
``reconfigure``, a configure that re-reads the config file) are written back.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import threading
from typing import Any

import attrs

from aiosugar._core.log import bounded
from aiosugar.ros.abc import RosNode

log = logging.getLogger("aiosugar.component")
_SIMPLE = (bool, int, float, str)
#: seconds a set request from another thread waits for the loop to apply it before it is answered
APPLY_WAIT_S = 2.0
#: the longest string a parameter of a configuration field takes
MAX_STRING_CHARS = 1 << 16


def _refusal(name: str, current: Any, value: Any) -> str | None:
    """Why ``value`` cannot replace ``current`` in field ``name`` by its type alone, or None."""
    kind = bool if isinstance(current, bool) else type(current)
    fits = ((isinstance(value, kind) and (kind is bool or not isinstance(value, bool)))
            or (kind is float and isinstance(value, int) and not isinstance(value, bool)))
    if not fits:
        return f"{name} takes a {kind.__name__}, not a value of type {type(value).__name__}"
    if isinstance(value, float) and math.isnan(value):
        return f"{name} must be a number, not NaN"
    if isinstance(value, str) and len(value) > MAX_STRING_CHARS:
        return f"{name}: a string of {len(value)} characters, over the limit of {MAX_STRING_CHARS}"
    return None


class ConfigParameters:
    """The ROS parameters of one component's configuration, on its node."""

    def __init__(self, component: Any, node: RosNode) -> None:
        self._component = component
        self._parameters = node.parameters
        self._loop = asyncio.get_running_loop()
        self._loop_thread = threading.get_ident()
        self._syncing = False
        self.names = [field.name for field in attrs.fields(type(component.config))
                      if isinstance(getattr(component.config, field.name), _SIMPLE)]
        for name in self.names:
            self._parameters.declare(name, getattr(component.config, name))
        self._parameters.on_set(normalise=self._normalise, check=self._check, stored=self._on_stored)

    def sync(self) -> None:
        """Write the configuration's current values to the parameters that differ."""
        config = self._component.config
        changed = {name: getattr(config, name) for name in self.names
                   if self._parameters.get(name) != getattr(config, name)}
        if changed:
            self._syncing = True  # these values come from the config: nothing to apply
            try:
                self._parameters.set(changed)
            finally:
                self._syncing = False

    def _ours(self) -> bool:
        """A set made by ``sync`` (on the loop thread), not a request to apply."""
        return self._syncing and threading.get_ident() == self._loop_thread

    def _normalise(self, values: dict[str, Any]) -> dict[str, Any]:
        """Each value as the config class converts it (an invalid one is left for ``_check``)."""
        if self._ours():
            return values
        normalised = dict(values)
        for name, value in values.items():
            if name in self.names:
                with contextlib.suppress(TypeError, ValueError):
                    normalised[name] = getattr(attrs.evolve(self._component.config, **{name: value}), name)
        return normalised

    def _check(self, values: dict[str, Any]) -> str | None:
        """Why a set is refused, or None; on whichever thread the set runs."""
        if self._ours():
            return None
        changes = {name: value for name, value in values.items() if name in self.names}
        config = self._component.config
        for name, value in changes.items():
            reason = _refusal(name, getattr(config, name), value)
            if reason is not None:
                return reason
        try:
            self._component.check_config(attrs.evolve(config, **changes))
        except (TypeError, ValueError) as exc:
            return bounded(str(exc))
        return None

    def _on_stored(self, values: dict[str, Any]) -> None:
        """Apply what was stored: on the loop, before the request is answered (bounded)."""
        if self._ours():
            return
        changes = {name: value for name, value in values.items() if name in self.names}
        if not changes:
            return
        if threading.get_ident() == self._loop_thread:
            self._apply(changes)
            return
        applied = threading.Event()
        self._loop.call_soon_threadsafe(self._apply, changes, applied)
        if not applied.wait(APPLY_WAIT_S):
            log.warning("%s: parameters %s answered before the loop applied them (it is busy); they "
                        "apply when it runs", self._component.node_name, ", ".join(sorted(changes)))

    def _apply(self, changes: dict[str, Any], applied: threading.Event | None = None) -> None:
        try:
            config = attrs.evolve(self._component.config, **changes)
            self._component.check_config(config)
        except (TypeError, ValueError) as exc:  # the config changed since the request was checked
            log.error("%s: parameters %s not applied: %s", self._component.node_name, bounded(repr(changes)),
                      bounded(str(exc)))
            self.sync()  # the parameters show the config in use
        else:
            self._component._use_config(config, sync_parameters=False)
        finally:
            if applied is not None:
                applied.set()
