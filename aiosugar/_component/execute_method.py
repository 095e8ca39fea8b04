"""A component's ``execute_method`` service, both ends.

Server: only methods decorated with ``@component_action`` / ``@component_fallback`` are callable,
as ``method(**json.loads(kwargs_json))``; Sugarcoat's response mapping: a bool
sets ``success`` (``response_json`` is ``true``/``false``; False also says so in ``error_msg``),
None gives success and no JSON, anything else its JSON (or success with an error message when it
is not serialisable); unknown names, bad JSON and exceptions give ``success=False`` and a message.

Bounded input: a request whose ``kwargs_json`` is longer than the component's
``max_request_bytes`` (default ``MAX_REQUEST_BYTES``, 1 MiB) or whose JSON nests deeper than
``max_json_depth`` (default ``MAX_JSON_DEPTH``) is refused before it is parsed further, and no
error message or log line echoes more than ``_ECHO_CHARS`` characters of what the peer sent.

Client: ``request_for(action)`` carries an action's static arguments as JSON keyword arguments
(positional ones named from the method's signature); ``result_of`` reads the mapping back.
"""

from __future__ import annotations

import inspect
import json
import logging
from typing import Any

from aiosugar_interfaces.srv import ExecuteMethod

from aiosugar._component.decorators import action_info
from aiosugar._core.callables import call_work
from aiosugar._core.exceptions import RemoteActionError
from aiosugar._core.log import PEER_TEXT_LIMIT, bounded
from aiosugar._engine.action import Action

log = logging.getLogger("aiosugar.component")

#: default cap on the length of a request's ``kwargs_json`` (characters)
MAX_REQUEST_BYTES = 1 << 20
#: default cap on how deep arrays and objects nest in ``kwargs_json``
MAX_JSON_DEPTH = 64
#: how much of a peer's input an error message or log line quotes
_ECHO_CHARS = PEER_TEXT_LIMIT
_MAX_NAME = 256



def _depth_over(value: Any, limit: int) -> bool:
    """Whether arrays/objects in ``value`` nest deeper than ``limit`` (iterative: any depth)."""
    stack = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict):
            children: Any = item.values()
        elif isinstance(item, list):
            children = item
        else:
            continue
        if depth > limit:
            return True
        stack.extend((child, depth + 1) for child in children if isinstance(child, (dict, list)))
    return False


def parse_kwargs(kwargs_json: str, max_bytes: int = MAX_REQUEST_BYTES,
                 max_depth: int = MAX_JSON_DEPTH) -> dict[str, Any]:
    """The keyword arguments in ``kwargs_json``; ``ValueError`` (with a short reason) when it is
    too long, nests too deep, is not JSON, or is not an object."""
    if len(kwargs_json) > max_bytes:
        raise ValueError(f"kwargs_json is {len(kwargs_json)} characters, over the limit of {max_bytes}")
    if not kwargs_json.strip():
        return {}
    try:
        kwargs = json.loads(kwargs_json)
    except RecursionError:
        raise ValueError(f"kwargs_json nests deeper than the limit of {max_depth}") from None
    except ValueError as exc:
        raise ValueError(bounded(str(exc))) from None
    if not isinstance(kwargs, dict):
        raise ValueError(f"expected a JSON object, got {type(kwargs).__name__}")
    if _depth_over(kwargs, max_depth):
        raise ValueError(f"kwargs_json nests deeper than the limit of {max_depth}")
    return kwargs


async def answer(component: Any, request: ExecuteMethod.Request) -> ExecuteMethod.Response:
    """Run the requested method of ``component`` and map its result (see the module docstring)."""
    response = ExecuteMethod.Response()
    name = request.name
    if len(name) > _MAX_NAME or action_info(getattr(type(component), name, None)) is None:
        response.error_msg = (f"component '{component.node_name}' does not have a method with requested "
                              f"name '{bounded(name)}' decorated with @component_action or "
                              "@component_fallback")
        return response
    try:
        kwargs = parse_kwargs(request.kwargs_json,
                              getattr(component, "max_request_bytes", MAX_REQUEST_BYTES),
                              getattr(component, "max_json_depth", MAX_JSON_DEPTH))
    except ValueError as exc:
        response.error_msg = f"invalid kwargs_json for '{name}': {exc}"
        return response
    method = getattr(component, name)
    try:
        result = await call_work(method, kwargs=kwargs)
    except Exception as exc:
        reason = bounded(f"{type(exc).__name__}: {exc}", 2 * _ECHO_CHARS)
        log.warning("%s: execute_method '%s' raised %s", component.node_name, name, reason)
        response.error_msg = f"'{name}' raised {reason}"
        return response
    _fill(response, name, result)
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
    """The method's result; ``RemoteActionError`` when it failed or was refused, when its result
    could not be sent back (not JSON serialisable: ``kind`` ``TypeError``), or when its answer is
    not JSON (or nests beyond what the parser takes)."""
    if response.response_json:
        try:
            return json.loads(response.response_json)
        except (ValueError, RecursionError) as exc:
            raise RemoteActionError("ExecuteMethodError", f"component '{component}': unreadable answer to "
                                    f"'{name}': {bounded(f'{type(exc).__name__}: {exc}')}") from None
    if not response.success:
        raise RemoteActionError("ExecuteMethodError", f"component '{component}': {response.error_msg}")
    if response.error_msg:  # it ran, but its result could not come back
        raise RemoteActionError("TypeError", f"component '{component}': {response.error_msg}")
    return None
