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

The launcher runs a method of a component process over that process's control pipe instead:
the same ``checked`` and ``call``, answered by ``reply`` and read by ``result_of_reply``, which
carry the result by the results rule of ``aiosugar._component.results`` (a ROS message arrives
as a message) and what the method raised by its type's name.
"""

from __future__ import annotations

import inspect
import json
import logging
import re
from typing import Any

from aiosugar_interfaces.srv import ExecuteMethod

from aiosugar._component import results
from aiosugar._component.decorators import action_info
from aiosugar._core.callables import call_work
from aiosugar._core.exceptions import RemoteActionError, ResultNotSendableError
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
#: what introduces, in an unknown method's refusal, the names of the methods a component serves
METHODS_ARE = "; its methods are: "
#: how many of them the refusal lists at most
_LISTED_METHODS = 200
#: how ``answer`` says what a method raised (``'name' raised Kind: message``)
_RAISED = re.compile(r"'(?P<name>[^']*)' raised (?P<kind>[A-Za-z_]\w*): ")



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


def exposed(component: Any) -> list[str]:
    """The names of ``component``'s methods decorated with ``@component_action`` or
    ``@component_fallback`` (what its ``execute_method`` serves), sorted."""
    return sorted(name for name in dir(type(component))
                  if not name.startswith("__") and action_info(getattr(type(component), name, None)))


def checked(component: Any, name: str, kwargs_json: str) -> tuple[str | None, dict[str, Any]]:
    """Why a request for ``name`` with ``kwargs_json`` is refused (no such decorated method of
    ``component``, or unreadable arguments), or None, with the keyword arguments to call it with.
    An unknown name's refusal ends with ``METHODS_ARE`` and the methods it serves, comma
    separated (the first ``_LISTED_METHODS``; a client reads its close matches there)."""
    if len(name) > _MAX_NAME or action_info(getattr(type(component), name, None)) is None:
        names = exposed(component)
        listed = ", ".join(names[:_LISTED_METHODS]) + (", ..." if len(names) > _LISTED_METHODS else "")
        return (f"component '{component.node_name}' does not have a method with requested name "
                f"'{bounded(name)}' decorated with @component_action or @component_fallback"
                f"{METHODS_ARE}{listed}"), {}
    try:
        return None, parse_kwargs(kwargs_json, getattr(component, "max_request_bytes", MAX_REQUEST_BYTES),
                                  getattr(component, "max_json_depth", MAX_JSON_DEPTH))
    except ValueError as exc:
        return f"invalid kwargs_json for '{name}': {exc}", {}


async def call(component: Any, name: str, kwargs: dict[str, Any]) -> Any:
    """The result of ``component``'s method ``name`` (``checked`` first) called with ``kwargs``
    by the rule for work (``aiosugar._core.callables.call_work``); its exceptions propagate."""
    return await call_work(getattr(component, name), kwargs=kwargs)


async def answer(component: Any, request: ExecuteMethod.Request) -> ExecuteMethod.Response:
    """Run the requested method of ``component`` and map its result (see the module docstring)."""
    response = ExecuteMethod.Response()
    name = request.name
    refusal, kwargs = checked(component, name, request.kwargs_json)
    if refusal is not None:
        response.error_msg = refusal
        return response
    try:
        result = await call(component, name, kwargs)
    except Exception as exc:
        reason = bounded(f"{type(exc).__name__}: {exc}", 2 * _ECHO_CHARS)
        log.warning("%s: execute_method '%s' raised %s", component.node_name, name, reason)
        response.error_msg = f"'{name}' raised {reason}"
        return response
    _fill(response, name, result)
    return response


async def reply(component: Any, name: str, kwargs_json: str) -> dict[str, Any]:
    """What a component process answers the launcher's ``execute`` with, over its control pipe:
    ``{"value": encoded result}`` (crossed by ``results``' rule, so a message stays a message),
    ``{"refused": reason}``, or ``{"error": {"type": ..., "message": ...}}`` with the type name of
    what the method raised (``ResultNotSendableError`` for a result that cannot cross)."""
    refusal, kwargs = checked(component, name, kwargs_json)
    if refusal is not None:
        return {"refused": refusal}
    try:
        value = results.crossed(await call(component, name, kwargs), component.node_name, name)
        return {"value": results.encode(value)}
    except Exception as exc:
        log.warning("%s: execute '%s' raised %s", component.node_name, name,
                    bounded(f"{type(exc).__name__}: {exc}", 2 * _ECHO_CHARS))
        return {"error": results.encode_error(exc)}


def result_of_reply(reply: Any, component: str, name: str) -> Any:
    """The result a component process sent (``reply``); ``RemoteActionError`` whose ``kind`` is
    the type name of what the method raised there (``ExecuteMethodError`` for a refused request or
    a malformed reply, ``ResultNotSendableError`` for a result that could not cross)."""
    if not isinstance(reply, dict):
        raise RemoteActionError("ExecuteMethodError", f"component '{component}': malformed reply to "
                                f"'{name}': {bounded(repr(reply))}")
    if "refused" in reply:
        raise RemoteActionError("ExecuteMethodError", f"component '{component}': {reply['refused']}")
    if "error" in reply:
        error = reply["error"] if isinstance(reply["error"], dict) else {}
        kind, message = str(error.get("type", "Error")), str(error.get("message", ""))
        if kind == ResultNotSendableError.__name__:
            raise results.remote_error(kind, message)
        raise results.remote_error(kind, f"component '{component}': '{name}' raised {kind}: {message}")
    try:
        return results.decode(reply.get("value"))
    except ValueError as exc:
        raise RemoteActionError("ExecuteMethodError", f"component '{component}': unreadable answer to "
                                f"'{name}': {bounded(str(exc))}") from None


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
    """The method's result; ``RemoteActionError`` when it raised (``kind``: its type's name, as
    on the control pipe), was refused (``ExecuteMethodError``), when its result could not be sent
    back (not JSON serialisable: ``kind`` ``TypeError``), or when its answer is not JSON (or nests
    beyond what the parser takes)."""
    if response.response_json:
        try:
            return json.loads(response.response_json)
        except (ValueError, RecursionError) as exc:
            raise RemoteActionError("ExecuteMethodError", f"component '{component}': unreadable answer to "
                                    f"'{name}': {bounded(f'{type(exc).__name__}: {exc}')}") from None
    if not response.success:
        raised = _RAISED.match(response.error_msg)  # what the method raised there, by its type's name
        kind = raised["kind"] if raised and raised["name"] == name else "ExecuteMethodError"
        raise RemoteActionError(kind, f"component '{component}': {response.error_msg}")
    if response.error_msg:  # it ran, but its result could not come back
        raise RemoteActionError("TypeError", f"component '{component}': {response.error_msg}")
    return None
