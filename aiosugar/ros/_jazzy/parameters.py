"""A node's ROS parameters with plain values (the Jazzy implementation of ``Parameters``)."""

from __future__ import annotations

import array
from collections.abc import Callable, Mapping
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterAlreadyDeclaredException, ParameterNotDeclaredException
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..abc import Parameters


class JazzyParameters(Parameters):
    """Wraps the parameters of an rclpy ``Node``; its hooks run where rclpy calls them (the
    executor thread for a request from the graph, the caller's thread for ``set``)."""

    def __init__(self, rcl: Node) -> None:
        self._rcl = rcl

    def declare(self, name: str, value: Any) -> None:
        try:
            self._rcl.declare_parameter(name, value, ParameterDescriptor(dynamic_typing=True))
        except ParameterAlreadyDeclaredException:
            raise ValueError(f"parameter '{name}' is declared already") from None
        except (TypeError, ValueError) as exc:
            raise ValueError(f"parameter '{name}': {exc}") from None

    def get(self, name: str) -> Any:
        try:
            return _plain(self._rcl.get_parameter(name).value)
        except ParameterNotDeclaredException:
            raise KeyError(name) from None

    def set(self, values: Mapping[str, Any]) -> None:
        results = self._rcl.set_parameters([Parameter(name, value=value) for name, value in values.items()])
        refused = [result.reason for result in results if not result.successful]
        if refused:
            raise ValueError(f"parameters {', '.join(values)} refused: {'; '.join(refused)}")

    def on_set(self, *, normalise: Callable[[dict[str, Any]], dict[str, Any]],
               check: Callable[[dict[str, Any]], str | None],
               stored: Callable[[dict[str, Any]], None]) -> None:
        def pre_set(parameters: list[Parameter]) -> list[Parameter]:
            requested = {p.name: _plain(p.value) for p in parameters}
            values = normalise(requested)
            return [p if _same(values[p.name], p.value) else Parameter(p.name, value=values[p.name])
                    for p in parameters]

        def on_set(parameters: list[Parameter]) -> SetParametersResult:
            reason = check({p.name: _plain(p.value) for p in parameters})
            return SetParametersResult(successful=reason is None, reason=reason or "")

        def post_set(parameters: list[Parameter]) -> None:
            stored({p.name: _plain(p.value) for p in parameters})

        self._rcl.add_pre_set_parameters_callback(pre_set)
        self._rcl.add_on_set_parameters_callback(on_set)
        self._rcl.add_post_set_parameters_callback(post_set)


def _same(a: Any, b: Any) -> bool:
    return type(a) is type(b) and a == b


def _plain(value: Any) -> Any:
    """A parameter's value with its arrays as lists (a request's arrive as ``array.array``)."""
    return value.tolist() if isinstance(value, array.array) else value
