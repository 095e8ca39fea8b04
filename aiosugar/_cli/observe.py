"""``aiosugar ps`` and ``aiosugar events OWNER``: what runs in this ROS domain, read from the
describe services (``aiosugar_interfaces/srv/Describe``; nothing they answer changes state).

- ``ps`` finds every launcher by its ``<namespace>/monitor/describe_system`` service in the ROS
  graph, asks each as soon as it shows (concurrently) and lists the launchers and their
  components: lifecycle state, placement, pid, health, respawns used of the budget, uptime. A
  system found but not answering within the deadline (``--timeout`` less ``_MARGIN_S``) is
  listed with its error and the command exits 1; none found is an empty listing (exit 0).
  ``--wait`` makes it listen to the graph at least that long (``systems_of`` says why).
- ``events OWNER`` asks ``<owner>/describe`` (a component, or ``monitor``) and lists its events
  with their counters and, per event, its blackboard entries with their state (``fresh``,
  ``processed``, ``expired``, ``empty``). An owner not in the graph is a usage error (exit 2)
  naming it and its close matches.

A request is sent again, read-only as it is, when no answer comes within ``_ATTEMPT_S`` (then
twice as long each time, within ``--timeout``): Fast DDS drops the answer to a request that
reached a server before it matched the new client's reader.
"""

from __future__ import annotations

import asyncio
import json
import math
from typing import TYPE_CHECKING, Annotated, Any

import typer

from aiosugar._cli.app import EXIT_FAILURE, EXIT_USAGE, CliError, JsonOption, app
from aiosugar._cli.live import DEFAULT_TIMEOUT_S, NamespaceOption, TimeoutOption, check_timeout
from aiosugar._cli.output import console, print_json

if TYPE_CHECKING:
    from aiosugar.ros.abc import RosNode

#: the service of every launcher, under its namespace
SYSTEM_SERVICE = "monitor/describe_system"
#: the service of every owner, under its node
OWNER_SERVICE = "describe"
DESCRIBE_TYPE = "aiosugar_interfaces/srv/Describe"
#: ``ps`` lists the systems once what the graph shows has not changed for this long ...
PS_SETTLE_S = 0.3
#: ... and looks this long for a first one before it lists none
PS_DISCOVERY_S = 3.0
#: seconds the first request waits for its answer before it is sent again
_ATTEMPT_S = 0.25
#: seconds of ``--timeout`` kept for printing after the slowest system's answer (at most a quarter)
_MARGIN_S = 0.5


@app.command("ps")
def ps_command(
    json_output: JsonOption = False,
    wait: Annotated[float, typer.Option(
        "--wait", help="Seconds to listen to the ROS graph at least before listing (a system whose "
                       "discovery is slow is then not missed).")] = 0.0,
    timeout: TimeoutOption = DEFAULT_TIMEOUT_S,
) -> None:
    """List the aiosugar systems running in this ROS domain: launchers, components, state, pid,
    health, restarts, uptime."""
    from aiosugar._cli import live

    check_timeout(timeout)
    if not math.isfinite(wait) or wait < 0 or wait >= timeout:
        raise CliError(f"--wait must be a number of seconds from 0 to less than --timeout ({timeout:g}), "
                       f"not {wait:g}", EXIT_USAGE)

    async def work(node: RosNode) -> list[dict[str, Any]]:
        return await systems_of(node, timeout - min(_MARGIN_S, timeout / 4), wait)

    systems = live.run(work, timeout, "ps")
    if json_output:
        print_json({"systems": systems})
    else:
        _print_systems(systems)
    if any("error" in system for system in systems):
        raise typer.Exit(EXIT_FAILURE)


@app.command("events")
def events_command(
    owner: Annotated[str, typer.Argument(help="A component (its node name, or /namespace/name), or "
                                         "'monitor'.", show_default=False)],
    json_output: JsonOption = False,
    namespace: NamespaceOption = "",
    timeout: TimeoutOption = DEFAULT_TIMEOUT_S,
) -> None:
    """List an owner's events, their counters and blackboard entries (through <owner>/describe)."""
    from aiosugar._cli import live

    check_timeout(timeout)

    async def work(node: RosNode) -> dict[str, Any]:
        full = await live.find_node(node, owner, namespace, OWNER_SERVICE, "owner")
        return await describe(node, f"{full.rstrip('/')}/{OWNER_SERVICE}")

    doc = live.run(work, timeout, f"events of '{owner}'")
    if json_output:
        print_json(doc)
    else:
        _print_events(doc)


def system_services(node: RosNode) -> list[str]:
    """The ``describe_system`` services the graph shows now, sorted."""
    return sorted(name for name, types in node.service_names_and_types()
                  if name.endswith(f"/{SYSTEM_SERVICE}") and DESCRIBE_TYPE in types)


async def systems_of(node: RosNode, budget: float, wait: float = 0.0) -> list[dict[str, Any]]:
    """Every system's ``describe_system`` document (``_system``), sorted by service. Each
    service is asked as soon as the graph shows it; the listing is complete once ``wait`` s have
    passed, the graph has shown at least one and no new one for ``PS_SETTLE_S`` s (none after
    ``PS_DISCOVERY_S`` s, or ``wait``: empty), and every system asked has answered or spent
    ``budget`` s (its ``error`` then says so). Not guaranteed: a system whose services the graph
    shows later than that is not listed (see docs/benchmarks.md for how long discovery takes);
    ``wait`` bounds that.
    The graph has no change event to wait on: it is read every 20 ms."""
    loop = asyncio.get_running_loop()
    start = loop.time()
    asked: dict[str, asyncio.Task[dict[str, Any]]] = {}
    changed = start
    try:
        while True:
            now = loop.time()
            for service in system_services(node):
                if service not in asked:
                    asked[service] = asyncio.ensure_future(_system(node, service, start + budget - now))
                    changed = now
            if now - start >= wait and ((asked and now - changed >= PS_SETTLE_S)
                                        or (not asked and now - start >= PS_DISCOVERY_S)):
                break
            await asyncio.sleep(0.02)
        return [await asked[service] for service in sorted(asked)]
    finally:
        for task in asked.values():
            task.cancel()


async def describe(node: RosNode, service: str) -> dict[str, Any]:
    """The document ``service`` answers (schema version 1), asked again while no answer comes
    (module docstring); a refusal or an unreadable answer raises ``CliError`` (``EXIT_FAILURE``)."""
    from aiosugar_interfaces.srv import Describe

    client = node.client(Describe, service)
    attempt = _ATTEMPT_S
    while True:
        try:
            response = await node.call(client, Describe.Request(version=1), timeout=attempt)
            break
        except TimeoutError:
            attempt *= 2
    if not response.success:
        raise CliError(f"{service}: {response.error_msg}", EXIT_FAILURE)
    try:
        doc = json.loads(response.json)
    except ValueError as error:
        raise CliError(f"{service}: its answer is not JSON ({error})", EXIT_FAILURE) from None
    if not isinstance(doc, dict):
        raise CliError(f"{service}: its answer is not a JSON object", EXIT_FAILURE)
    return doc


async def _system(node: RosNode, service: str, budget: float) -> dict[str, Any]:
    """One system's ``describe_system`` document with its ``service``, or its ``error`` (one
    that does not answer within ``budget`` s, for one)."""
    try:
        async with asyncio.timeout(max(budget, 0.0)):
            doc = await describe(node, service)
    except TimeoutError:
        return {"service": service, "error": f"{service}: no answer within {budget:.1f} s"}
    except CliError as error:
        return {"service": service, "error": error.message}
    except Exception as error:  # a server gone with the request (ServerLostError), for one
        return {"service": service, "error": f"{service}: {error}"}
    return {"service": service, **doc}


def _seconds(value: Any) -> str:
    if not isinstance(value, int | float):
        return "-"
    value = float(value)
    if value < 120:
        return f"{value:.1f}s"
    if value < 7200:
        return f"{value / 60:.1f}m"
    return f"{value / 3600:.1f}h"


def _print_systems(systems: list[dict[str, Any]]) -> None:
    from rich.table import Table

    if not systems:
        console().print("no aiosugar systems found in this ROS domain")
        return
    launchers = Table(title="Launchers", title_justify="left", title_style="bold")
    for column in ("namespace", "pid", "components", "uptime", "service"):
        launchers.add_column(column)
    components = Table(title="Components", title_justify="left", title_style="bold")
    for column in ("namespace", "component", "mode", "state", "pid", "health", "restarts", "uptime"):
        components.add_column(column)
    for system in systems:
        if "error" in system:
            launchers.add_row("?", "-", "-", "-", f"{system['service']} (error: {system['error']})")
            continue
        launcher = system.get("launcher", {})
        namespace = str(launcher.get("namespace", "?"))
        members = system.get("components", [])
        launchers.add_row(namespace, str(launcher.get("pid", "-")), str(len(members)),
                          _seconds(launcher.get("uptime")), system["service"])
        for member in members:
            health = member.get("health") or {}
            budget = member.get("restart_budget")
            restarts = f"{member.get('restarts', 0)}/{budget}" if budget is not None else "-"
            components.add_row(namespace, str(member.get("name")), str(member.get("mode")),
                               str(member.get("lifecycle_state")), str(member.get("pid") or "-"),
                               str(health.get("label", "-")), restarts, _seconds(member.get("uptime")))
    console().print(launchers)
    console().print(components)


def _print_events(doc: dict[str, Any]) -> None:
    from rich.table import Table

    events = Table(title=f"Events of {doc.get('node') or doc.get('owner')}", title_justify="left",
                   title_style="bold")
    columns = ("event", "kind", "busy", "evaluations", "triggers", "runs", "dropped", "overflowed",
               "coalesced", "restarted", "errors")
    for column in columns:
        events.add_column(column)
    entries = Table(title="Blackboard", title_justify="left", title_style="bold")
    for column in ("event", "topic", "type", "state", "age", "ttl"):
        entries.add_column(column)
    for event in doc.get("events", []):
        stats = event.get("stats") or {}
        counts = [str(stats.get(key, "-")) for key in ("evaluations", "triggers", "runs", "dropped",
                                                       "overflowed", "coalesced", "restarted",
                                                       "evaluation_errors")]
        events.add_row(str(event.get("name")), str(event.get("kind")), str(event.get("busy")), *counts)
        for entry in event.get("entries", []):
            entries.add_row(str(event.get("name")), str(entry.get("topic")), str(entry.get("type")),
                            str(entry.get("state")), _seconds(entry.get("age")), _seconds(entry.get("ttl")))
    console().print(events)
    console().print(entries)
