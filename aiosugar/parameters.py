"""A component's configuration as ROS parameters, so the standard parameter services (``ros2
param get/set``) read and set it.

Every field whose value is a bool, int, float or str is declared on the component's node. A set
request is validated against the attrs class (an invalid value is refused with the validator's
message; so is a value of another type than the field's, a NaN, and a string longer than
``MAX_STRING_CHARS``) and applied to ``component.config`` on the loop; changes made through the component
(``set_param``, ``reconfigure``, a configure that re-reads the config file) are written back.
"""

from __future__ import annotations

import asyncio
import logging
import math
import threading
from typing import Any

import attrs
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter

log = logging.getLogger("aiosugar.component")
_SIMPLE = (bool, int, float, str)
#: the longest string a parameter of a configuration field takes
MAX_STRING_CHARS = 1 << 16
_ECHO_CHARS = 200


def _cut(text: str) -> str:
    return text if len(text) <= _ECHO_CHARS else f"{text[:_ECHO_CHARS]}... ({len(text)} characters)"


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

    def __init__(self, component: Any, node: Any) -> None:
        self._component = component
        self._rcl = node.rcl
        self._loop = asyncio.get_running_loop()
        self._loop_thread = threading.get_ident()
        self.names = [field.name for field in attrs.fields(type(component.config))
                      if isinstance(getattr(component.config, field.name), _SIMPLE)]
        for name in self.names:
            self._rcl.declare_parameter(name, getattr(component.config, name),
                                        ParameterDescriptor(dynamic_typing=True))
        self._rcl.add_on_set_parameters_callback(self._on_set)

    def sync(self) -> None:
        """Write the configuration's current values to the parameters that differ."""
        config = self._component.config
        changed = [Parameter(name, value=getattr(config, name)) for name in self.names
                   if self._rcl.get_parameter(name).value != getattr(config, name)]
        if changed:
            self._rcl.set_parameters(changed)

    def _on_set(self, parameters: list[Parameter]) -> SetParametersResult:
        """Validate on whichever thread rclpy calls this; apply on the loop."""
        changes = {p.name: p.value for p in parameters if p.name in self.names}
        config = self._component.config
        for name, value in changes.items():
            reason = _refusal(name, getattr(config, name), value)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        try:
            attrs.evolve(config, **changes)
        except (TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=_cut(str(exc)))
        if threading.get_ident() == self._loop_thread:
            self._apply(changes)
        else:
            self._loop.call_soon_threadsafe(self._apply, changes)
        return SetParametersResult(successful=True)

    def _apply(self, changes: dict[str, Any]) -> None:
        for name, value in changes.items():
            try:
                setattr(self._component.config, name, value)
            except (TypeError, ValueError) as exc:  # the config changed since the request was checked
                log.error("%s: parameter '%s' = %s not applied: %s", self._component.node_name, name,
                          _cut(repr(value)), _cut(str(exc)))
