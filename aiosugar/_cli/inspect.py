"""``aiosugar inspect RECIPE``: a recipe's routing, without starting ROS.

The data is ``aiosugar._launch.inspection.system_view`` of the recipe's launcher, with the
``recipe`` it came from; printed as rich tables, as JSON (``--json``) or as a Mermaid flowchart
(``--mermaid``, drawn from the same data).
"""

from __future__ import annotations

import math
from typing import Annotated, Any

import typer
from rich.markup import escape
from rich.table import Table

from aiosugar._cli.app import EXIT_FAILURE, EXIT_USAGE, CliError, JsonOption, app
from aiosugar._cli.output import console, print_json, print_text
from aiosugar._cli.recipes import DEFAULT_LOAD_TIMEOUT_S, RECIPE_MODULE, load_recipe

_RECIPE_HELP = ("A recipe file (recipe.py) or module (package.module), with ':NAME' for an attribute other "
                "than 'launcher': a Launcher, or a function without arguments that returns one.")


@app.command("inspect")
def inspect_command(
    recipe: Annotated[str, typer.Argument(metavar="RECIPE", help=_RECIPE_HELP, show_default=False)],
    json_output: JsonOption = False,
    mermaid: Annotated[bool, typer.Option("--mermaid",
                                          help="Print the routing as a Mermaid flowchart.")] = False,
    timeout: Annotated[float, typer.Option("--timeout", help="Seconds the recipe gets to load (import "
                                           "and build its launcher).")] = DEFAULT_LOAD_TIMEOUT_S,
) -> None:
    """Print a recipe's routing: its events, who runs each action, the flow it takes, the bridge topics.

    The recipe is loaded without running its `if __name__ == "__main__":` block; nothing is
    started (no ROS, no process).
    """
    if json_output and mermaid:
        raise CliError("--json and --mermaid cannot be combined: choose one", EXIT_USAGE)
    if not math.isfinite(timeout) or timeout <= 0:
        raise CliError(f"--timeout must be a positive number of seconds, not {timeout:g}", EXIT_USAGE)
    view = recipe_view(recipe, timeout)
    if json_output:
        print_json(view)
    elif mermaid:
        print_text(mermaid_flowchart(view))
    else:
        print_tables(view)


def recipe_view(recipe: str, timeout: float | None = DEFAULT_LOAD_TIMEOUT_S) -> dict[str, Any]:
    """The system view of the launcher ``recipe`` names (loaded within ``timeout`` s), with a
    ``recipe`` key (``source:NAME``)."""
    from aiosugar._launch.inspection import system_view

    loaded = load_recipe(recipe, timeout)
    try:
        plan = loaded.launcher.routing()
    except (TypeError, ValueError) as error:
        raise CliError(f"recipe '{loaded.ref}' cannot be routed: {error}", EXIT_FAILURE) from None
    view = system_view(loaded.launcher._declaration(), plan)
    for component in view["components"]:  # a class of the recipe file: named by the file
        if component["class"].startswith(f"{RECIPE_MODULE}."):
            component["class"] = f"{loaded.ref.source}:{component['class'].removeprefix(RECIPE_MODULE + '.')}"
    return {"schema": view.pop("schema"), "version": view.pop("version"), "recipe": str(loaded.ref), **view}


def print_tables(view: dict[str, Any]) -> None:
    """``view`` as rich tables: components, events, routing, why, bridge topics, the flows used."""
    out = console()
    events, components = view["events"], view["components"]
    out.print(f"[bold]{escape(view['recipe'])}[/bold]: {len(events)} event(s), {len(components)} "
              f"component(s), namespace {escape(view['namespace'])}")
    if components:
        table = _table("Components", "Component", "Class", "Process", "Activated at bringup")
        for component in components:
            process = "its own" if component["process"] == "own" else "the launcher's"
            table.add_row(component["name"], component["class"], process,
                          "yes" if component["activate_on_start"] else "no")
        out.print(table)
    if not events:
        out.print("No events: nothing is routed.")
        return
    table = _table("Events", "Event", "Id", "Trigger", "Condition", "Topics", "Watched by")
    for event in events:
        topics = "\n".join(f"{t['name']} ({t['type']})" for t in event["topics"]) or "-"
        table.add_row(event["name"], event["id"][:8], event["trigger"]["label"], event["trigger"]["text"],
                      topics, ", ".join(event["watched_by"]))
    out.print(table)
    routing = _table("Routing", "Event", "#", "Action", "Kind", "Evaluated by", "Runs in", "Flow")
    why = _table("Why", "Action", "Why it runs there")
    for event in events:
        for action in event["actions"]:
            flow = f"{action['flow']} {action['flow_name']}"
            routing.add_row(event["name"], str(action["index"]), action["name"], action["kind"],
                            action["evaluated_by"], action["owner"], flow)
            why.add_row(f"{event['name']} #{action['index']}", action["reason"])
    out.print(routing)
    out.print(why)
    if view["bridges"]:
        bridges = _table("Bridge topics", "Topic", "Type", "From → to", "Event", "Actions")
        for link in view["bridges"]:
            bridges.add_row(f"{link['topic']}\n(acks: {link['ack_topic']})", link["type"],
                            f"{link['from']} → {link['to']}", link["event"], ", ".join(link["actions"]))
        out.print(bridges)
    flows = _table("Flows", "Flow", "Name", "Trigger → action", "Actions")
    for flow in view["flows"]:
        if flow["actions"]:
            flows.add_row(str(flow["number"]), flow["name"], flow["title"], str(flow["actions"]))
    out.print(flows)


def _table(title: str, *columns: str) -> Table:
    """A table whose cells wrap long names rather than cut them."""
    table = Table(title=title, title_justify="left", title_style="bold")
    for column in columns:
        table.add_column(column, overflow="fold")
    return table


def mermaid_flowchart(view: dict[str, Any]) -> str:
    """``view`` as a Mermaid flowchart: topics → events → actions, each action inside the owner
    that runs it (the Monitor and the Launcher in the recipe's process, with the components that
    run there; each component process apart), edges labelled with their flow, bridge topics as
    nodes between the Monitor's polling and the component's action."""
    lines = ["flowchart LR"]
    topics: dict[str, str] = {}
    for event in view["events"]:
        for topic in event["topics"]:
            if topic["name"] not in topics:
                topics[topic["name"]] = node = f"t{len(topics)}"
                lines.append(f'  {node}[/"{_label(topic["name"])}<br/>{_label(topic["type"])}"/]')
    owned: dict[str, list[str]] = {}
    edges: list[str] = []
    bridges = {link["topic"]: f"b{i}" for i, link in enumerate(view["bridges"])}
    for link in view["bridges"]:
        lines.append(f'  {bridges[link["topic"]]}[/"{_label(link["topic"])}<br/>{_label(link["type"])}"/]')
    for e, event in enumerate(view["events"]):
        node = f"e{e}"
        trigger = event["trigger"]
        lines.append(f'  {node}{{{{"{_label(event["name"])}<br/>{_label(trigger["label"])}: '
                     f'{_label(trigger["text"])}"}}}}')
        edges += [f"  {topics[topic['name']]} --> {node}" for topic in event["topics"]]
        for action in event["actions"]:
            target = f"a{e}_{action['index']}"
            owned.setdefault(action["owner"], []).append(f'{target}["{_label(action["name"])}"]')
            label = f"flow {action['flow']}"
            bridge = action["bridge_topic"]
            if bridge:
                edges += [f'  {node} -->|"{label}"| {bridges[bridge]}', f"  {bridges[bridge]} --> {target}"]
            else:
                edges.append(f'  {node} -->|"{label}"| {target}')
    in_launcher = [c["name"] for c in view["components"] if c["process"] != "own"]
    own = [c["name"] for c in view["components"] if c["process"] == "own"]
    lines.append('  subgraph main["recipe process"]')
    for owner, title in (("monitor", "Monitor"), ("launcher", "Launcher")):
        lines += _owner_block(f"o_{owner}", title, owned.get(owner, []), "    ")
    for name in in_launcher:
        lines += _owner_block(f"c_{_ident(name)}", f"component {name}", owned.get(name, []), "    ")
    lines.append("  end")
    for name in own:
        title = f"component {name} (own process)"
        lines += _owner_block(f"c_{_ident(name)}", title, owned.get(name, []), "  ")
    return "\n".join([*lines, *edges]) + "\n"


def _owner_block(ident: str, title: str, nodes: list[str], indent: str) -> list[str]:
    body = [f"{indent}  {node}" for node in nodes] or [f'{indent}  {ident}_idle["no actions"]']
    return [f'{indent}subgraph {ident}["{_label(title)}"]', *body, f"{indent}end"]


def _label(text: str) -> str:
    """``text`` safe inside a quoted Mermaid label (Mermaid's ``#name;`` entity codes)."""
    return (str(text).replace("#", "#35;").replace('"', "#quot;").replace("<", "#lt;")
            .replace(">", "#gt;"))


def _ident(name: str) -> str:
    return "".join(char if char.isalnum() else "_" for char in name)
