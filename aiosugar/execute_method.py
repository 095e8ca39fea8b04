"""Running a component action in another process through the component's ``execute_method``.

The request carries the action's static arguments as JSON keyword arguments (positional ones
are named from the method's signature); the response follows the mapping of
``BaseComponent._execute_method``: JSON result, ``true``/``false`` for a bool, nothing for None.
"""

from __future__ import annotations

import inspect
import json
from typing import Any

from aiosugar_interfaces.srv import ExecuteMethod

from .action import Action
from .traces import RemoteActionError


def request_for(action: Action) -> ExecuteMethod.Request:
    """The request running ``action``; ``ValueError`` if its arguments cannot travel as JSON."""
    if action.topics():
        raise ValueError(f"action '{action.name}' takes trigger data (message paths): it can only run "
                         "from its event, not through execute()")
    signature = inspect.signature(action.method)
    if any(p.kind is p.VAR_POSITIONAL for p in signature.parameters.values()) and action.args:
        raise ValueError(f"action '{action.name}': positional arguments for *args cannot be sent to "
                         "another process; pass keyword arguments")
    bound = signature.bind(*action.args, **action.kwargs)
    kwargs = dict(bound.arguments)
    for name, parameter in signature.parameters.items():
        if parameter.kind is parameter.VAR_KEYWORD:
            kwargs.update(kwargs.pop(name, {}))
    try:
        kwargs_json = json.dumps(kwargs)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"action '{action.name}' runs in another process, but its arguments are not "
                         f"JSON serialisable: {exc}") from None
    return ExecuteMethod.Request(name=action.method.__name__, kwargs_json=kwargs_json)


def result_of(response: ExecuteMethod.Response, component: str, name: str) -> Any:
    """The method's result; ``RemoteActionError`` when it failed or was refused."""
    if response.response_json:
        return json.loads(response.response_json)
    if not response.success:
        raise RemoteActionError("ExecuteMethodError", f"component '{component}': {response.error_msg}")
    if response.error_msg:  # it ran, but its result could not come back
        raise TypeError(f"component '{component}': {response.error_msg}")
    return None
