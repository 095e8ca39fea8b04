"""A component's configuration as ROS parameters, so the standard parameter services (``ros2
param get/set``) read and set it.

Every field whose value is a bool, int, float or str is declared on the component's node. A set
request is validated against the attrs class (an invalid value is refused with the validator's
message) and applied to ``component.config`` on the loop; changes made through the component
(``set_param``, ``reconfigure``, a configure that re-reads the config file) are written back.
"""

from __future__ import annotations

import asyncio
import logging
import threading
from typing import Any

import attrs
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter

from ._log import bounded

log = logging.getLogger("aiosugar.component")
_SIMPLE = (bool, int, float, str)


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
        try:
            attrs.evolve(self._component.config, **changes)
        except (TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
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
                          bounded(value), bounded(str(exc)))
