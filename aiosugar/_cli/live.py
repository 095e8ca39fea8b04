"""What the commands that talk to a running system share: joining the ROS graph, deadlines and
finding a node or a topic by name.

- A command joins the ROS domain the environment names (``ROS_DOMAIN_ID``,
  ``ROS_AUTOMATIC_DISCOVERY_RANGE``, the RMW's own variables) through an ``aiosugar.ros.Bridge``
  and one hidden node (``_aiosugar_cli_<pid>``), for as long as the command runs.
- Every wait has a deadline: ``--timeout`` seconds (``DEFAULT_TIMEOUT_S``) for the whole
  command; a missed one ends it with one line naming what it waited for and ``EXIT_FAILURE``.
- A name is looked for in the graph for ``DISCOVERY_S`` seconds at most (less when the deadline
  is nearer); one not found by then is unknown: a ``CliError`` of ``EXIT_USAGE`` with its
  close matches among what the graph shows.
- ``NAME`` resolution (nodes and topics alike): ``/full/name`` as it is; a relative name in
  ``--namespace`` when one is given; otherwise ``/NAME``, or else the one node (topic) whose
  last part is ``NAME`` in any namespace (two or more: a usage error naming them). A bare name
  is decided once discovery has had ``BARE_NAME_MIN_S`` s and settled, so that one two systems
  share is refused rather than taken from the first discovered; a full name is not delayed.
"""

from __future__ import annotations

import asyncio
import math
import os
from collections.abc import Awaitable, Callable, Iterable
from typing import TYPE_CHECKING, Annotated, Any, TypeVar

import typer

from aiosugar._cli.app import EXIT_FAILURE, EXIT_USAGE, CliError, close_matches

if TYPE_CHECKING:
    from aiosugar.ros.abc import RosNode

T = TypeVar("T")

#: seconds a command that waits gets unless ``--timeout`` says otherwise
DEFAULT_TIMEOUT_S = 10.0
#: seconds a name is looked for in the graph before it is unknown (discovery of another process)
DISCOVERY_S = 3.0
#: a listing of the graph waits this long at least for other processes to be discovered ...
LISTING_MIN_S = 1.0
#: ... and then until what it lists has not changed for this long (within the deadline)
LISTING_SETTLE_S = 0.5

#: a bare name is resolved once discovery has had this long (and settled): a node of the same
#: name in another system may be discovered later than the first one
BARE_NAME_MIN_S = 1.0

#: how alike a full name must be to be a close match of another (they share their namespaces)
FULL_NAME_CUTOFF = 0.8

#: ``--namespace``: the namespace relative names are resolved in
NamespaceOption = Annotated[str, typer.Option(
    "--namespace", "-n", help="Resolve relative names in this namespace (default: find them in any).")]
#: ``--timeout``: the command's deadline
TimeoutOption = Annotated[float, typer.Option(
    "--timeout", help="Seconds the command may wait (discovery and answers included).")]


def check_timeout(timeout: float) -> float:
    """``timeout`` if it is a positive number of seconds; else a usage error."""
    if not math.isfinite(timeout) or timeout <= 0:
        raise CliError(f"--timeout must be a positive number of seconds, not {timeout:g}", EXIT_USAGE)
    return timeout


def run(work: Callable[[RosNode], Awaitable[T]], timeout: float | None, what: str) -> T:
    """``work(node)`` on a node of a fresh bridge, within ``timeout`` seconds (None: none);
    when it passes, ``CliError`` (``EXIT_FAILURE``) saying ``what`` was not done in time. Ctrl-C
    ends the command quietly with exit code 130."""

    async def main() -> T:
        from aiosugar.ros import Bridge, BridgeError

        async with Bridge() as bridge:
            node = bridge.create_node(f"_aiosugar_cli_{os.getpid()}")
            try:
                async with asyncio.timeout(timeout):
                    return await work(node)
            except TimeoutError:
                raise CliError(f"{what}: not done within {timeout:g} s (--timeout)", EXIT_FAILURE) from None
            except BridgeError as error:  # a server that left the graph with the request, for one
                raise CliError(f"{what}: {error}", EXIT_FAILURE) from None

    try:
        return asyncio.run(main())
    except KeyboardInterrupt:
        raise typer.Exit(130) from None


def visible(names: Iterable[str]) -> list[str]:
    """``names`` without hidden ones (a part that starts with ``_``, as ``ros2`` hides them)."""
    return [name for name in names if not any(part.startswith("_") for part in name.split("/"))]


def resolve(name: str, namespace: str, known: Iterable[str], what: str) -> str | None:
    """The fully qualified name among ``known`` that ``name`` means (module docstring), or None;
    ``CliError`` when a bare name fits two or more."""
    known = list(known)
    if name.startswith("/"):
        full = "/" + name.strip("/")
        return full if full in known else None
    if namespace:
        full = "/" + "/".join(part for part in (namespace.strip("/"), name.strip("/")) if part)
        return full if full in known else None
    if "/" + name.strip("/") in known:
        return "/" + name.strip("/")
    fits = [full for full in known if full.endswith("/" + name.strip("/"))]
    if len(fits) > 1:
        raise CliError(f"{what} '{name}' is ambiguous: {', '.join(sorted(fits))} (give --namespace or "
                       "its full name)", EXIT_USAGE)
    return fits[0] if fits else None


def unknown_name(what: str, name: str, known: Iterable[str]) -> CliError:
    """An unknown ``what`` ``name`` with its close matches among ``known`` (full names, which share
    their namespaces, by a stricter likeness; their last parts for a bare name), in one line."""
    known = sorted(set(known))
    if "/" in name:
        matches = close_matches(name, known, cutoff=FULL_NAME_CUTOFF)
    else:
        matches = close_matches(name, [full.rsplit("/", 1)[-1] for full in known])
    hint = f" (close matches: {', '.join(matches)})" if matches else ""
    return CliError(f"unknown {what} '{name}'{hint}", EXIT_USAGE)


async def find(name: str, namespace: str, known: Callable[[], Iterable[str]], what: str) -> str:
    """The fully qualified name ``name`` means among what ``known()`` returns (a graph query),
    looked for during ``DISCOVERY_S`` s at most; unknown then (``unknown_name``)."""
    found = await look_for(name, namespace, known, what)
    if found is None:
        raise unknown_name(what, name, known())
    return found


async def look_for(name: str, namespace: str, known: Callable[[], Iterable[str]], what: str) -> str | None:
    """The fully qualified name ``name`` means among what ``known()`` returns, looked for during
    ``DISCOVERY_S`` s at most; None when it is not there by then."""
    from aiosugar.ros.errors import GraphTimeoutError
    from aiosugar.ros.graph import GraphPoll, wait_for_graph

    found: list[str] = []

    def holds() -> bool:
        full = resolve(name, namespace, known(), what)
        if full is not None:
            found.append(full)
        return full is not None

    start = asyncio.get_running_loop().time()
    try:
        await wait_for_graph(holds, DISCOVERY_S, what, poll=GraphPoll(first=0.02, longest=0.2))
    except GraphTimeoutError:
        return None
    if name.startswith("/") or namespace:
        return found[0]
    # a bare name fits one node in any namespace: another system's may not be discovered yet,
    # so it is resolved again once discovery has settled (two fits are then ambiguous)
    left = DISCOVERY_S - (asyncio.get_running_loop().time() - start)
    settled = await listing(lambda: sorted(known()), min_s=min(BARE_NAME_MIN_S, max(0.0, left)))
    return resolve(name, namespace, settled, what) or found[0]


def nodes_serving(node: RosNode, suffix: str) -> list[str]:
    """The visible nodes that serve ``<node>/<suffix>`` (``execute_method``, ``get_state`` …)."""
    services = {service for service, _ in node.service_names_and_types()}
    return [full for full in visible(node.node_names()) if f"{full.rstrip('/')}/{suffix}" in services]


async def find_node(node: RosNode, name: str, namespace: str, suffix: str, what: str) -> str:
    """The fully qualified name of the node ``name`` means among those serving
    ``<node>/<suffix>``."""
    return await find(name, namespace, lambda: nodes_serving(node, suffix), what)


async def listing(snapshot: Callable[[], Any], min_s: float = LISTING_MIN_S) -> Any:
    """``snapshot()`` (a graph query) once discovery has had ``min_s`` s and it has not
    changed for ``LISTING_SETTLE_S`` s (the command's deadline still applies)."""
    loop = asyncio.get_running_loop()
    start = loop.time()
    last, since = snapshot(), start
    while True:
        await asyncio.sleep(0.05)
        now, current = loop.time(), snapshot()
        if current != last:
            last, since = current, now
        elif now - start >= min_s and now - since >= LISTING_SETTLE_S:
            return current


async def service_call(node: RosNode, srv_type: Any, service: str, request: Any) -> Any:
    """The response of ``service`` to ``request`` (the command's deadline bounds it)."""
    client = node.client(srv_type, service)
    return await node.call(client, request, timeout=None)
