"""``aiosugar lifecycle COMPONENT [get|configure|activate|deactivate|cleanup|shutdown]``: a
lifecycle node's state through ``<node>/get_state``, a transition through
``<node>/change_state`` (by its label, so ``shutdown`` fits any primary state).

``get`` (the default) prints the state's label; a transition prints ``FROM -> TO``. A transition
the node refuses (not valid in its state, or its hook failed) exits with 1 and the state it is in.
``--json``: ``component``, ``state``, ``id``, and for a transition also ``transition``, ``from``
and ``success``.
"""

from __future__ import annotations

import enum
from typing import TYPE_CHECKING, Annotated, Any

import typer

from aiosugar._cli.app import EXIT_FAILURE, CliError, JsonOption, app, unknown
from aiosugar._cli.live import (
    DEFAULT_TIMEOUT_S,
    NamespaceOption,
    TimeoutOption,
    check_timeout,
    find_node,
    run,
    service_call,
)
from aiosugar._cli.output import print_json, print_text

if TYPE_CHECKING:
    from aiosugar.ros.abc import RosNode


class Verb(enum.StrEnum):
    """What ``aiosugar lifecycle`` does: read the state, or run the transition of that label."""

    get = "get"
    configure = "configure"
    activate = "activate"
    deactivate = "deactivate"
    cleanup = "cleanup"
    shutdown = "shutdown"


@app.command("lifecycle")
def lifecycle_command(
    component: Annotated[str, typer.Argument(help="The component or lifecycle node (its name, or "
                                             "/namespace/name).", show_default=False)],
    verb_name: Annotated[str, typer.Argument(
        metavar="[get|configure|activate|deactivate|cleanup|shutdown]",
        help="Read the state (get) or run a transition.")] = "get",
    json_output: JsonOption = False,
    namespace: NamespaceOption = "",
    timeout: TimeoutOption = DEFAULT_TIMEOUT_S,
) -> None:
    """Print a lifecycle node's state, or run one transition."""
    check_timeout(timeout)
    if verb_name not in Verb.__members__:
        raise unknown("transition", verb_name, Verb.__members__)
    verb = Verb(verb_name)

    async def work(node: RosNode) -> dict[str, Any]:
        full = await find_node(node, component, namespace, "get_state", "lifecycle node")
        before = await get_state(node, full)
        if verb is Verb.get:
            return {"component": full, **before}
        success = await change_state(node, full, verb.value)
        after = await get_state(node, full)
        return {"component": full, **after, "transition": verb.value, "from": before["state"],
                "success": success}

    what = f"{verb.value} of '{component}'" if verb is not Verb.get else f"the state of '{component}'"
    answer = run(work, timeout, what)
    if verb is not Verb.get and not answer["success"]:
        raise CliError(f"'{answer['component']}' refused the transition '{verb.value}' in state "
                       f"'{answer['from']}' (now '{answer['state']}')", EXIT_FAILURE)
    if json_output:
        print_json(answer)
    elif verb is Verb.get:
        print_text(answer["state"])
    else:
        print_text(f"{answer['from']} -> {answer['state']}")


async def get_state(node: RosNode, full: str) -> dict[str, Any]:
    """``state`` (its label) and ``id`` of lifecycle node ``full``."""
    from lifecycle_msgs.srv import GetState

    response = await service_call(node, GetState, f"{full}/get_state", GetState.Request())
    return {"state": response.current_state.label, "id": response.current_state.id}


async def change_state(node: RosNode, full: str, label: str) -> bool:
    """Whether lifecycle node ``full`` ran the transition ``label`` to its end."""
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState

    request = ChangeState.Request(transition=Transition(label=label))
    return bool((await service_call(node, ChangeState, f"{full}/change_state", request)).success)
