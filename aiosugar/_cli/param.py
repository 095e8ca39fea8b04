"""``aiosugar param list|get|set COMPONENT [NAME [VALUE]]``: a node's ROS parameters through its
standard parameter services (``<node>/list_parameters``, ``get_parameters``,
``set_parameters``), any node that serves them (a component's config fields are its
parameters, nested ones by their dotted names).

``VALUE`` is read as a YAML scalar or list, as ``ros2 param set`` reads it (``2``: an integer,
``2.0``: a double, ``true``, ``[1, 2]``, anything else a string). Values are printed as JSON (a
string as it is); ``--json`` prints ``component`` and the parameters (``name``, ``type``,
``value``; ``type`` is ROS's: ``bool``, ``integer``, ``double``, ``string``, ``*_array``).
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Annotated, Any

import typer

from aiosugar._cli.app import EXIT_FAILURE, EXIT_USAGE, CliError, JsonOption, app, close_matches
from aiosugar._cli.live import (
    DEFAULT_TIMEOUT_S,
    NamespaceOption,
    TimeoutOption,
    check_timeout,
    find_node,
    run,
    service_call,
)
from aiosugar._cli.output import console, print_json, print_text

if TYPE_CHECKING:
    from aiosugar.ros.abc import RosNode

param_app = typer.Typer(name="param", help="List, get and set a node's ROS parameters.",
                        no_args_is_help=True)
app.add_typer(param_app)

_ComponentArgument = Annotated[str, typer.Argument(
    help="The component or node (its name, or /namespace/name).", show_default=False)]
_NameArgument = Annotated[str, typer.Argument(help="The parameter's name (dotted for a nested field).",
                                              show_default=False)]


@param_app.command("list")
def list_command(component: _ComponentArgument, json_output: JsonOption = False,
                 namespace: NamespaceOption = "", timeout: TimeoutOption = DEFAULT_TIMEOUT_S) -> None:
    """List a node's parameters with their types and values."""
    check_timeout(timeout)

    async def work(node: RosNode) -> tuple[str, list[dict[str, Any]]]:
        full = await _find(node, component, namespace)
        names = await list_names(node, full)
        return full, await get_values(node, full, names)

    full, parameters = run(work, timeout, f"list the parameters of '{component}'")
    if json_output:
        print_json({"component": full, "parameters": parameters})
        return
    from rich.table import Table

    table = Table(title=f"Parameters of {full}", title_justify="left", title_style="bold")
    for column in ("Name", "Type", "Value"):
        table.add_column(column, overflow="fold")
    for parameter in parameters:
        table.add_row(parameter["name"], parameter["type"], shown(parameter["value"]))
    console().print(table)


@param_app.command("get")
def get_command(component: _ComponentArgument, name: _NameArgument, json_output: JsonOption = False,
                namespace: NamespaceOption = "", timeout: TimeoutOption = DEFAULT_TIMEOUT_S) -> None:
    """Print a parameter's value."""
    check_timeout(timeout)

    async def work(node: RosNode) -> tuple[str, dict[str, Any]]:
        full = await _find(node, component, namespace)
        names = await list_names(node, full)
        if name not in names:
            raise _unknown(name, full, names)
        (parameter,) = await get_values(node, full, [name])
        return full, parameter

    full, parameter = run(work, timeout, f"get parameter '{name}' of '{component}'")
    if json_output:
        print_json({"component": full, **parameter})
    else:
        print_text(shown(parameter["value"]))


@param_app.command("set")
def set_command(component: _ComponentArgument, name: _NameArgument,
                value: Annotated[str, typer.Argument(help="The new value, read as YAML.",
                                                     show_default=False)],
                json_output: JsonOption = False, namespace: NamespaceOption = "",
                timeout: TimeoutOption = DEFAULT_TIMEOUT_S) -> None:
    """Set a parameter (the node may refuse it: exit code 1 with its reason)."""
    check_timeout(timeout)
    new = parse_value(value)

    async def work(node: RosNode) -> tuple[str, dict[str, Any]]:
        full = await _find(node, component, namespace)
        names = await list_names(node, full)
        if name not in names:
            raise _unknown(name, full, names)
        await set_value(node, full, name, new)
        (parameter,) = await get_values(node, full, [name])
        return full, parameter

    full, parameter = run(work, timeout, f"set parameter '{name}' of '{component}'")
    if json_output:
        print_json({"component": full, **parameter})
    else:
        print_text(f"{name} = {shown(parameter['value'])}")


def parse_value(text: str) -> Any:
    """``text`` read as a YAML scalar or list; a usage error for anything else."""
    import yaml

    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise CliError(f"'{text}' is not a YAML value: {str(error).splitlines()[0]}", EXIT_USAGE) from None
    if isinstance(value, dict) or value is None or (
            isinstance(value, list) and any(isinstance(item, (dict, list)) for item in value)):
        raise CliError(f"'{text}' is not a parameter value: give a scalar (bool, int, float, string) or a "
                       "list of one of them", EXIT_USAGE)
    return value


def shown(value: Any) -> str:
    """A value as the plain output prints it: a string as it is, anything else as JSON."""
    return value if isinstance(value, str) else json.dumps(value, ensure_ascii=False)


async def list_names(node: RosNode, full: str) -> list[str]:
    """The names of the parameters ``full`` declares, sorted."""
    from rcl_interfaces.srv import ListParameters

    response = await service_call(node, ListParameters, f"{full}/list_parameters", ListParameters.Request())
    return sorted(response.result.names)


async def get_values(node: RosNode, full: str, names: list[str]) -> list[dict[str, Any]]:
    """``name``, ``type`` and ``value`` of each of ``names`` (declared ones: the node answers
    nothing for the others); ``EXIT_FAILURE`` when one of them is no longer declared."""
    from rcl_interfaces.srv import GetParameters

    from aiosugar.ros.plain import parameter_type_name, plain_parameter

    if not names:
        return []
    response = await service_call(node, GetParameters, f"{full}/get_parameters",
                                  GetParameters.Request(names=names))
    if len(response.values) != len(names):
        raise CliError(f"'{full}' answered {len(response.values)} of the {len(names)} parameter(s) asked "
                       "for: some are no longer declared", EXIT_FAILURE)
    return [{"name": name, "type": parameter_type_name(value), "value": plain_parameter(value)}
            for name, value in zip(names, response.values, strict=True)]


async def set_value(node: RosNode, full: str, name: str, value: Any) -> None:
    """Set ``name`` of ``full`` to ``value``; ``EXIT_FAILURE`` with the node's reason when refused."""
    from rcl_interfaces.msg import Parameter
    from rcl_interfaces.srv import SetParameters

    from aiosugar.ros.plain import parameter_value

    try:
        message = Parameter(name=name, value=parameter_value(value))
    except ValueError as error:
        raise CliError(str(error), EXIT_USAGE) from None
    response = await service_call(node, SetParameters, f"{full}/set_parameters",
                                  SetParameters.Request(parameters=[message]))
    result = response.results[0]
    if not result.successful:
        raise CliError(f"'{full}' refused {name} = {shown(value)}: {result.reason or 'no reason given'}",
                       EXIT_FAILURE)


async def _find(node: RosNode, component: str, namespace: str) -> str:
    return await find_node(node, component, namespace, "list_parameters", "component")


def _unknown(name: str, full: str, names: list[str]) -> CliError:
    matches = close_matches(name, names)
    hint = f" (close matches: {', '.join(matches)})" if matches else ""
    return CliError(f"unknown parameter '{name}' of '{full}'{hint}", EXIT_USAGE)

