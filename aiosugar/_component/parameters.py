"""A component's configuration as ROS parameters, so the standard parameter services (``ros2
param get/set``) read and set it.

Declared on the component's node, from the values the configuration holds when the node is
made: every field whose value is a bool, int, float or str (an enum: its member's value), every
list or tuple of one of these types and every one-dimensional numeric numpy array (as a ROS
array parameter), and, with their names dotted as ROS 2 does (``limits.speed``), the same fields
of nested attrs configurations, at any depth. Not parameters: fields holding None, mappings,
lists of configurations or of mixed types, arrays of more dimensions.

A set request is validated as ``ComponentConfig.updated`` validates (the value built into the
field's type: an integer array for a float list is taken, a string for a number is not), against
the attrs validators and the component (``check_config``); an invalid value is refused with the
reason, key path first; so is a value of another type than the parameter's, a NaN, and a string
longer than ``MAX_STRING_CHARS``. Its values are stored in the config's own representation
(``run_type`` ``"TIMED"`` is stored, and read back, as ``"timed"``), and it is applied to the
component (``_use_config``: effective at once, reported to the launcher) before the request is
answered, or, when the loop does not apply it within ``APPLY_WAIT_S``, logged and applied as soon
as the loop runs. Changes made through the component (``set_param``, ``reconfigure``, a configure
that re-reads the config file) are written back.
"""

from __future__ import annotations

import asyncio
import contextlib
import enum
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


class _NotAParameter:
    """The marker of a value no ROS parameter holds."""


_NOT_A_PARAMETER = _NotAParameter()


def parameter_value(value: Any) -> Any:
    """``value`` as a ROS parameter holds it, or ``_NOT_A_PARAMETER``."""
    if isinstance(value, enum.Enum):
        value = value.value
    if isinstance(value, _SIMPLE):
        return value
    if type(value).__name__ == "ndarray" and type(value).__module__ == "numpy":
        if value.ndim != 1 or value.dtype.kind not in "biuf":
            return _NOT_A_PARAMETER
        value = value.tolist()
    if isinstance(value, list | tuple):
        items = [item.value if isinstance(item, enum.Enum) else item for item in value]
        for kind in (bool, int, float, str):
            if all(type(item) is kind for item in items):
                return items
        if all(type(item) in (int, float) for item in items):
            return [float(item) for item in items]
    return _NOT_A_PARAMETER


def parameter_values(config: Any, prefix: str = "") -> dict[str, Any]:
    """Every field of ``config`` a ROS parameter holds, by dotted name (see the module docstring)."""
    values: dict[str, Any] = {}
    for field in attrs.fields(type(config)):
        value = getattr(config, field.name)
        if attrs.has(type(value)):
            values.update(parameter_values(value, f"{prefix}{field.name}."))
            continue
        plain = parameter_value(value)
        if plain is not _NOT_A_PARAMETER:
            values[prefix + field.name] = plain
    return values


def _kind_name(value: Any) -> str:
    """The type of a parameter value as ROS names it: a list is an array."""
    return "array" if isinstance(value, list | tuple) else type(value).__name__


def _refusal(name: str, current: Any, value: Any) -> str | None:
    """Why ``value`` cannot replace the parameter value ``current`` of ``name`` by its type alone,
    or None."""
    if isinstance(current, list):
        if not isinstance(value, list):
            return f"{name} takes an array, not a value of type {_kind_name(value)}"
        # an empty array has no item type: the field's own type decides (``updated``)
        reasons = (_refusal(f"{name}[{index}]", current[0], item) for index, item in enumerate(value))
        return next((reason for reason in reasons if reason is not None), None) if current else None
    kind = bool if isinstance(current, bool) else type(current)
    fits = ((isinstance(value, kind) and (kind is bool or not isinstance(value, bool)))
            or (kind is float and isinstance(value, int) and not isinstance(value, bool)))
    if not fits:
        return f"{name} takes a {kind.__name__}, not a value of type {_kind_name(value)}"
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
        declared = parameter_values(component.config)
        self.names = list(declared)
        for name, value in declared.items():
            self._parameters.declare(name, value)
        self._parameters.on_set(normalise=self._normalise, check=self._check, stored=self._on_stored)

    def sync(self) -> None:
        """Write the configuration's current values to the parameters that differ."""
        current = parameter_values(self._component.config)
        changed = {name: current[name] for name in self.names
                   if name in current and self._parameters.get(name) != current[name]}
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
                    plain = parameter_values(self._component.config.updated({name: value})).get(name)
                    if plain is not None:
                        normalised[name] = plain
        return normalised

    def _check(self, values: dict[str, Any]) -> str | None:
        """Why a set is refused, or None; on whichever thread the set runs."""
        if self._ours():
            return None
        changes = {name: value for name, value in values.items() if name in self.names}
        config = self._component.config
        current = parameter_values(config)
        for name, value in changes.items():
            reason = _refusal(name, current[name], value) if name in current else None
            if reason is not None:
                return reason
        try:
            self._component.check_config(config.updated(changes))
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
            config = self._component.config.updated(changes)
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
