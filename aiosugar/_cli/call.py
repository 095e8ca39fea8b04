"""``aiosugar call COMPONENT METHOD [KEY=VALUE ...]``: run a component's ``@component_action``
through its ``<component>/execute_method`` service and print what it returned.

Arguments: ``KEY=VALUE`` pairs, each value read as a YAML scalar or list (``3``, ``2.5``,
``true``, ``hello``, ``[1, 2]``), and/or ``--kwargs '{"key": 1}'`` (a JSON object; pairs given
as well override its keys). The result is printed as JSON (a string as it is); with ``--json``
as one document: ``component``, ``method``, ``kwargs``, ``result``.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Annotated, Any

import typer

from aiosugar._cli.app import EXIT_FAILURE, EXIT_USAGE, CliError, JsonOption, app, close_matches
from aiosugar._cli.live import DEFAULT_TIMEOUT_S, NamespaceOption, TimeoutOption, check_timeout
from aiosugar._cli.output import print_json, print_text

if TYPE_CHECKING:
    from aiosugar.ros.abc import RosNode

#: what the server answers for a name it does not serve (``aiosugar._component.execute_method``)
_NO_SUCH_METHOD = "does not have a method with requested name"


@app.command("call")
def call_command(
    component: Annotated[str, typer.Argument(help="The component (its node name, or /namespace/name).",
                                             show_default=False)],
    method: Annotated[str, typer.Argument(help="A method decorated with @component_action or "
                                          "@component_fallback.", show_default=False)],
    arguments: Annotated[list[str] | None, typer.Argument(
        metavar="[KEY=VALUE]...", help="Keyword arguments, each value read as YAML.",
        show_default=False)] = None,
    kwargs: Annotated[str | None, typer.Option("--kwargs", help="Keyword arguments as a JSON object.",
                                               show_default=False)] = None,
    json_output: JsonOption = False,
    namespace: NamespaceOption = "",
    timeout: TimeoutOption = DEFAULT_TIMEOUT_S,
) -> None:
    """Call a component's method through its execute_method service and print its result."""
    from aiosugar._cli import live

    check_timeout(timeout)
    values = parse_arguments(arguments or [], kwargs)

    async def work(node: RosNode) -> tuple[str, Any]:
        full = await live.find_node(node, component, namespace, "execute_method", "component")
        return full, await call_method(node, full, method, values)

    full, result = live.run(work, timeout, f"call {method} of component '{component}'")
    if json_output:
        print_json({"component": full, "method": method, "kwargs": values, "result": result})
    else:
        print_text(result if isinstance(result, str) else json.dumps(result, ensure_ascii=False))


def parse_arguments(pairs: list[str], kwargs: str | None) -> dict[str, Any]:
    """The keyword arguments of ``--kwargs`` (a JSON object) updated with ``KEY=VALUE`` pairs."""
    import yaml

    values: dict[str, Any] = {}
    if kwargs is not None:
        try:
            values = json.loads(kwargs)
        except ValueError as error:
            raise CliError(f"--kwargs is not JSON: {error}", EXIT_USAGE) from None
        if not isinstance(values, dict):
            raise CliError(f"--kwargs must be a JSON object, not {type(values).__name__}", EXIT_USAGE)
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep or not key.isidentifier():
            raise CliError(f"argument '{pair}' is not KEY=VALUE (a keyword and its value)", EXIT_USAGE)
        try:
            values[key] = yaml.safe_load(text) if text else ""
        except yaml.YAMLError as error:
            raise CliError(f"argument '{key}': '{text}' is not a YAML value ({_first_line(error)})",
                           EXIT_USAGE) from None
    try:
        json.dumps(values)
    except (TypeError, ValueError) as error:  # YAML dates and the like
        raise CliError(f"the arguments cannot be sent as JSON: {error}", EXIT_USAGE) from None
    return values


async def call_method(node: RosNode, component: str, method: str, kwargs: dict[str, Any]) -> Any:
    """``method(**kwargs)`` of ``component`` (fully qualified) through ``execute_method``: its
    result; an unknown method is a usage error, a failing one ``EXIT_FAILURE``."""
    from aiosugar_interfaces.srv import ExecuteMethod

    from aiosugar._cli.live import service_call
    from aiosugar._component.execute_method import method_request, result_of
    from aiosugar._core.exceptions import RemoteActionError

    request = method_request(method, kwargs, f"'{method}'")
    response = await service_call(node, ExecuteMethod, f"{component}/execute_method", request)
    if not response.success and _NO_SUCH_METHOD in response.error_msg:
        raise unknown_method(method, component, response.error_msg)
    try:
        return result_of(response, component, method)
    except RemoteActionError as error:
        raise CliError(f"'{method}' of component '{component}' failed: {response.error_msg or error}",
                       EXIT_FAILURE) from None


def unknown_method(method: str, component: str, refusal: str) -> CliError:
    """The usage error of ``method``, which ``component`` refused as unknown with ``refusal``
    (its ``error_msg``): its close matches among the methods the refusal lists (an older server
    lists none)."""
    from aiosugar._component.execute_method import METHODS_ARE

    _, found, listed = refusal.partition(METHODS_ARE)
    methods = [name for name in listed.split(", ") if name.isidentifier()] if found else []
    matches = close_matches(method, methods)
    if matches:
        hint = f"close matches: {', '.join(matches)}"
    elif methods:
        hint = (f"none of its {len(methods)} method(s) decorated with @component_action or "
                "@component_fallback is like it")
    else:
        hint = "only methods decorated with @component_action or @component_fallback can be called"
    return CliError(f"unknown method '{method}' of component '{component}' ({hint})", EXIT_USAGE)


def _first_line(error: Exception) -> str:
    return str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
