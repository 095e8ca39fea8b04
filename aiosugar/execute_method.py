"""A component's ``execute_method`` service, both ends.

Server: only methods decorated with ``@component_action`` / ``@component_fallback`` are callable,
as ``method(**json.loads(kwargs_json))``; Sugarcoat's response mapping (reference §7.9): a bool
sets ``success`` (``response_json`` is ``true``/``false``; False also says so in ``error_msg``),
None gives success and no JSON, anything else its JSON (or success with an error message when it
is not serialisable); unknown names, bad JSON and exceptions give ``success=False`` and a message.

Client: ``request_for(action)`` carries an action's static arguments as JSON keyword arguments
(positional ones named from the method's signature); ``result_of`` reads the mapping back.
"""

from __future__ import annotations

import functools
import inspect
import json
import logging
from typing import Any

import anyio
from aiosugar_interfaces.srv import ExecuteMethod

from ._log import bounded
from .action import Action
from .decorators import action_info
from .errors import RemoteActionError

log = logging.getLogger("aiosugar.component")


async def answer(component: Any, request: ExecuteMethod.Request) -> ExecuteMethod.Response:
    """Run the requested method of ``component`` and map its result (see the module docstring)."""
    response = ExecuteMethod.Response()
    if action_info(getattr(type(component), request.name, None)) is None:
        response.error_msg = (f"component '{component.node_name}' does not have a method with requested "
                              f"name '{request.name}' decorated with @component_action or "
                              "@component_fallback")
        return response
    try:
        kwargs = json.loads(request.kwargs_json) if request.kwargs_json.strip() else {}
        if not isinstance(kwargs, dict):
            raise ValueError(f"expected a JSON object, got {type(kwargs).__name__}")
    except ValueError as exc:
        response.error_msg = f"invalid kwargs_json for '{request.name}': {exc}"
        return response
    method = getattr(component, request.name)
    try:
        if inspect.iscoroutinefunction(method):
            result = await method(**kwargs)
        else:
            result = await anyio.to_thread.run_sync(functools.partial(method, **kwargs),
                                                    abandon_on_cancel=True)
    except Exception as exc:
        log.warning("%s: execute_method '%s' raised %s", component.node_name, bounded(request.name),
                    bounded(repr(exc)))
        response.error_msg = f"'{request.name}' raised {type(exc).__name__}: {exc}"
        return response
    _fill(response, request.name, result)
    return response


def _fill(response: ExecuteMethod.Response, name: str, result: Any) -> None:
    if isinstance(result, bool):
        response.success = result
        response.response_json = json.dumps(result)  # "false" too: the caller can tell it from an error
        if not result:
            response.error_msg = f"'{name}' returned False"
        return
    response.success = True
    if result is None:
        return
    try:
        response.response_json = json.dumps(result)
    except (TypeError, ValueError) as exc:
        response.error_msg = f"result of '{name}' is not JSON serializable: {exc}"


def request_for(action: Action) -> ExecuteMethod.Request:
    """The request running ``action``; ``ValueError`` if its arguments cannot travel as JSON."""
    if action.topics():
        raise ValueError(f"action '{action.name}' takes trigger data (message paths): it can only run "
                         "from its event, not through execute()")
    signature = inspect.signature(action.method)
    if any(p.kind is p.VAR_POSITIONAL for p in signature.parameters.values()) and action.args:
        raise ValueError(f"action '{action.name}': positional arguments for *args cannot be sent to "
                         "another process; pass keyword arguments")
    kwargs = dict(signature.bind(*action.args, **action.kwargs).arguments)
    for name, parameter in signature.parameters.items():
        if parameter.kind is parameter.VAR_KEYWORD:
            kwargs.update(kwargs.pop(name, {}))
    return method_request(action.method.__name__, kwargs, action.name)


def method_request(method: str, kwargs: dict[str, Any], what: str) -> ExecuteMethod.Request:
    """A request calling ``method(**kwargs)``; ``ValueError`` if ``kwargs`` are not JSON."""
    try:
        kwargs_json = json.dumps(kwargs)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what} runs in a component through execute_method, but its arguments are not "
                         f"JSON serialisable: {exc}") from None
    return ExecuteMethod.Request(name=method, kwargs_json=kwargs_json)


def result_of(response: ExecuteMethod.Response, component: str, name: str) -> Any:
    """The method's result; ``RemoteActionError`` when it failed or was refused."""
    if response.response_json:
        return json.loads(response.response_json)
    if not response.success:
        raise RemoteActionError("ExecuteMethodError", f"component '{component}': {response.error_msg}")
    if response.error_msg:  # it ran, but its result could not come back
        raise TypeError(f"component '{component}': {response.error_msg}")
    return None
