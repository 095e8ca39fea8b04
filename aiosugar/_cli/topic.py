"""``aiosugar topic list|echo|pub|hz``: the topics of the ROS graph, what goes on one, and
putting messages on one (the part of ``ros2 topic`` a pip install lacks).

- ``list``: every topic the graph shows (hidden ones with ``--include-hidden``), its types and
  how many publishers and subscriptions it has, once discovery has settled.
- ``echo TOPIC``: its messages as YAML documents (``---`` between them) or, with ``--json``,
  one JSON object a line; the type is the one the graph shows, the QoS one that hears every
  publisher (best effort if one of them is).
- ``pub TOPIC TYPE [VALUES]``: ``VALUES`` a YAML mapping of the message's fields (nested
  messages as mappings); ``TYPE`` as aiosugar resolves it (``Float32``, ``std_msgs/Float32``,
  ``std_msgs/msg/Float32``). ``TOPIC`` is resolved as the other commands resolve it when the
  graph shows it within the discovery window (its type must then be ``TYPE``), else by ROS's
  rules in ``--namespace`` (a new topic). It waits for ``--wait-matching`` subscriptions
  (default 1) first, so that the first message is heard, and for the messages to be
  acknowledged (``ACK_S``) before it exits.
- ``hz TOPIC``: the rate over ``--count`` messages.

Deadlines: ``echo`` and ``hz`` with ``--count`` must get their messages within ``--timeout``
(exit 1 otherwise); ``echo`` without ``--count`` and ``pub --rate`` without ``--count`` run
until interrupted, or for ``--timeout`` seconds when it is given (then exit 0).
"""

from __future__ import annotations

import asyncio
import itertools
import json
import math
import statistics
import sys
from typing import TYPE_CHECKING, Annotated, Any

import typer

from aiosugar._cli.app import EXIT_FAILURE, EXIT_USAGE, CliError, JsonOption, app, close_matches
from aiosugar._cli.live import (
    DEFAULT_TIMEOUT_S,
    NamespaceOption,
    check_timeout,
    find,
    listing,
    look_for,
    run,
    visible,
)
from aiosugar._cli.output import console, print_json

if TYPE_CHECKING:
    from aiosugar.ros.abc import RosNode

topic_app = typer.Typer(name="topic", help="List topics, print their messages and rate, publish.",
                        no_args_is_help=True)
app.add_typer(topic_app)

_TopicArgument = Annotated[str, typer.Argument(help="The topic (/full/name, or a name to resolve).",
                                               show_default=False)]
_OptionalTimeout = Annotated[float | None, typer.Option(
    "--timeout", help=f"Seconds the command may run (default {DEFAULT_TIMEOUT_S:g} with --count, else until "
    "interrupted).", show_default=False)]
_Count = Annotated[int | None, typer.Option("--count", "-c", help="Stop after this many messages.",
                                            show_default=False)]
#: seconds ``pub`` waits for its messages to be acknowledged before it exits
ACK_S = 2.0
#: messages ``hz`` measures unless ``--count`` says otherwise
DEFAULT_HZ_COUNT = 20


@topic_app.command("list")
def list_command(json_output: JsonOption = False,
                 include_hidden: Annotated[bool, typer.Option(
                     "--include-hidden", help="Also list hidden topics (a part that starts with '_').")]
                 = False,
                 timeout: Annotated[float, typer.Option("--timeout", help="Seconds discovery may take.")]
                 = DEFAULT_TIMEOUT_S) -> None:
    """List the topics of the ROS graph with their types, publishers and subscriptions."""
    check_timeout(timeout)

    async def work(node: RosNode) -> list[dict[str, Any]]:
        def snapshot() -> list[dict[str, Any]]:
            topics = node.topic_names_and_types()
            shown = {name for name, _ in topics} if include_hidden else set(visible(n for n, _ in topics))
            return [{"name": name, "types": types, "publishers": len(node.publishers_of(name)),
                     "subscribers": len(node.subscribers_of(name))}
                    for name, types in topics if name in shown]

        return await listing(snapshot)

    topics = run(work, timeout, "list the topics")
    if json_output:
        print_json({"topics": topics})
        return
    from rich.table import Table

    table = Table(title="Topics", title_justify="left", title_style="bold")
    for column in ("Topic", "Type", "Publishers", "Subscribers"):
        table.add_column(column, overflow="fold")
    for topic in topics:
        table.add_row(topic["name"], "\n".join(topic["types"]), str(topic["publishers"]),
                      str(topic["subscribers"]))
    console().print(table)


@topic_app.command("echo")
def echo_command(topic: _TopicArgument, count: _Count = None, json_output: JsonOption = False,
                 namespace: NamespaceOption = "", timeout: _OptionalTimeout = None) -> None:
    """Print a topic's messages as they come (YAML, or one JSON object a line)."""
    check_count(count, 1)
    limit = deadline(count, timeout) if count is not None else None  # a stream's end is its own
    stream_for = check_timeout(timeout) if count is None and timeout is not None else None

    async def work(node: RosNode) -> int:
        from aiosugar.ros import qos
        from aiosugar.ros.plain import to_plain

        full, msg_type = await typed_topic(node, topic, namespace)
        subscription = node.subscribe(full, msg_type, qos.matching(node.publishers_of(full)))
        received = 0
        try:
            async with asyncio.timeout(stream_for):
                async for msg in subscription:
                    print_message(to_plain(msg), json_output)
                    received += 1
                    if count is not None and received >= count:
                        break
        except TimeoutError:  # the duration of a stream without --count
            pass
        finally:
            subscription.close()
            progress[0] = received
        return received

    progress = [0]
    try:
        run(work, limit, f"echo '{topic}'")
    except CliError as error:
        raise short_of(error, progress[0], count) from None


@topic_app.command("hz")
def hz_command(topic: _TopicArgument,
               count: Annotated[int, typer.Option("--count", "-c", help="Messages to measure over.")]
               = DEFAULT_HZ_COUNT,
               json_output: JsonOption = False, namespace: NamespaceOption = "",
               timeout: Annotated[float, typer.Option("--timeout", help="Seconds the messages may take.")]
               = DEFAULT_TIMEOUT_S) -> None:
    """Print a topic's rate, measured over --count messages."""
    check_count(count, 2)
    check_timeout(timeout)
    progress = [0]

    async def work(node: RosNode) -> dict[str, Any]:
        from aiosugar.ros import qos

        full, msg_type = await typed_topic(node, topic, namespace)
        subscription = node.subscribe(full, msg_type, qos.matching(node.publishers_of(full)))
        loop = asyncio.get_running_loop()
        stamps: list[float] = []
        try:
            async for _ in subscription:
                stamps.append(loop.time())
                progress[0] = len(stamps)
                if len(stamps) >= count:
                    break
        finally:
            subscription.close()
        return {"topic": full, "type": _type_name(msg_type), "messages": len(stamps), **rate_of(stamps)}

    try:
        measured = run(work, timeout, f"measure the rate of '{topic}'")
    except CliError as error:
        raise short_of(error, progress[0], count) from None
    if json_output:
        print_json(measured)
    else:
        period = measured["period_s"]
        console().print(f"{measured['topic']}: {measured['rate_hz']:.3f} Hz over {measured['messages']} "
                        f"messages (period mean {period['mean']:.4f} s, min {period['min']:.4f} s, max "
                        f"{period['max']:.4f} s, std dev {period['std_dev']:.4f} s)")


@topic_app.command("pub")
def pub_command(topic: _TopicArgument,
                type_name: Annotated[str, typer.Argument(metavar="TYPE", help="The message type (Float32, "
                                                         "std_msgs/Float32, std_msgs/msg/Float32).",
                                                         show_default=False)],
                values: Annotated[str, typer.Argument(help="The message's fields as YAML ('{data: 1.5}').")]
                = "{}",
                rate: Annotated[float | None, typer.Option("--rate", "-r", help="Messages a second (default: "
                                                           "one message, or 1 Hz with --count).",
                                                           show_default=False)] = None,
                count: _Count = None,
                wait_matching: Annotated[int, typer.Option(
                    "--wait-matching", help="Subscriptions to wait for before the first message.")] = 1,
                json_output: JsonOption = False, namespace: NamespaceOption = "",
                timeout: _OptionalTimeout = None) -> None:
    """Publish a message on a topic: once, --count times, or at --rate until interrupted."""
    from aiosugar.ros.plain import from_plain

    check_count(count, 1)
    if rate is not None and (not math.isfinite(rate) or rate <= 0):
        raise CliError(f"--rate must be a positive number of messages a second, not {rate:g}", EXIT_USAGE)
    if wait_matching < 0:
        raise CliError(f"--wait-matching must be 0 or more, not {wait_matching}", EXIT_USAGE)
    total = count if count is not None else (None if rate is not None else 1)
    period = 1.0 / (rate if rate is not None else 1.0)
    msg_type = message_type(type_name)
    fields = parse_fields(values)
    try:
        message = from_plain(msg_type, fields)
    except ValueError as error:
        raise CliError(f"bad {_type_name(msg_type)}: {error}", EXIT_USAGE) from None
    limit = deadline(total, timeout) if total is not None else None  # a stream's end is its own
    stream_for = check_timeout(timeout) if total is None and timeout is not None else None
    published = [0]

    async def work(node: RosNode) -> str:
        from aiosugar.ros.names import resolve_topic_name

        full = await look_for(topic, namespace, lambda: [name for name, _ in node.topic_names_and_types()],
                              "topic")
        if full is None:  # a new topic: named by ROS's rules in the namespace
            full = resolve_topic_name(topic, namespace or "/")
        check_type(node, full, msg_type)
        publisher = node.publisher(full, msg_type, 10)
        loop = asyncio.get_running_loop()
        try:
            async with asyncio.timeout(stream_for):
                while publisher.get_subscription_count() < wait_matching:
                    await asyncio.sleep(0.02)
                start = loop.time()
                while total is None or published[0] < total:
                    if published[0]:
                        await asyncio.sleep(max(0.0, start + published[0] * period - loop.time()))
                    publisher.publish(message)
                    published[0] += 1
        except TimeoutError:  # the duration of publishing at --rate without --count
            pass
        if published[0] and not await node.acknowledged(publisher, ACK_S):
            print(f"aiosugar: not every message on '{full}' was acknowledged within {ACK_S:g} s",
                  file=sys.stderr)
        return full

    try:
        full = run(work, limit, f"publish on '{topic}'")
    except CliError as error:
        if published[0] == 0 and error.code == EXIT_FAILURE and wait_matching:
            raise CliError(f"{error.message}: fewer than {wait_matching} subscription(s) matched "
                           "(--wait-matching 0 publishes without waiting)", EXIT_FAILURE) from None
        raise
    if json_output:
        print_json({"topic": full, "type": _type_name(msg_type), "published": published[0]})
    else:
        console().print(f"published {published[0]} {_type_name(msg_type)} message(s) on {full}")


def check_count(count: int | None, least: int) -> None:
    """A usage error unless ``count`` is None or at least ``least``."""
    if count is not None and count < least:
        raise CliError(f"--count must be at least {least}, not {count}", EXIT_USAGE)


def deadline(count: int | None, timeout: float | None) -> float | None:
    """The command's deadline: ``timeout`` (checked), or the default when it waits for ``count``
    messages, or none for a stream without an end."""
    if timeout is not None:
        return check_timeout(timeout)
    return DEFAULT_TIMEOUT_S if count is not None else None


def message_type(name: str) -> type:
    """The message class ``name`` means; an unknown type is a usage error with close matches."""
    from aiosugar.ros import UnknownTypeError, resolve_type
    from aiosugar.ros.types import short_type_names

    try:
        return resolve_type(name, "msg")
    except UnknownTypeError:
        matches = close_matches(name.rsplit("/", 1)[-1], short_type_names("msg"))
        hint = f" (close matches: {', '.join(matches)})" if matches else ""
        raise CliError(f"unknown type '{name}'{hint}", EXIT_USAGE) from None


def parse_fields(text: str) -> dict[str, Any] | None:
    """The YAML mapping of a message's fields (None: all defaults); a usage error otherwise."""
    import yaml

    try:
        fields = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise CliError(f"the message '{text}' is not YAML: {str(error).splitlines()[0]}",
                       EXIT_USAGE) from None
    if fields is not None and not isinstance(fields, dict):
        raise CliError(f"the message '{text}' must be a YAML mapping of its fields ('{{data: 1.5}}')",
                       EXIT_USAGE)
    return fields


def check_type(node: RosNode, full: str, msg_type: type) -> None:
    """A usage error when the graph shows ``full`` with types that are not ``msg_type``'s."""
    shown = dict(node.topic_names_and_types()).get(full)
    if shown and _type_name(msg_type) not in shown:
        raise CliError(f"topic '{full}' has type {', '.join(shown)}, not {_type_name(msg_type)}", EXIT_USAGE)


async def typed_topic(node: RosNode, topic: str, namespace: str) -> tuple[str, type]:
    """The fully qualified name of ``topic`` in the graph and its message class."""
    from aiosugar.ros import UnknownTypeError, resolve_type

    full = await find(topic, namespace, lambda: [name for name, _ in node.topic_names_and_types()], "topic")
    types = dict(node.topic_names_and_types()).get(full) or []
    if not types:
        raise CliError(f"topic '{full}' has no type in the graph (no publisher nor subscription left)",
                       EXIT_FAILURE)
    if len(types) > 1:
        print(f"aiosugar: topic '{full}' has several types ({', '.join(types)}): echoing {types[0]}",
              file=sys.stderr)
    try:
        return full, resolve_type(types[0], "msg")
    except UnknownTypeError:
        raise CliError(f"topic '{full}' has type {types[0]}, which is not installed here",
                       EXIT_USAGE) from None


def print_message(plain: dict[str, Any], as_json: bool) -> None:
    """One message: a JSON line, or a YAML document followed by ``---``."""
    if as_json:
        sys.stdout.write(json.dumps(plain, ensure_ascii=False) + "\n")
    else:
        import yaml

        sys.stdout.write(yaml.safe_dump(plain, sort_keys=False, allow_unicode=True) + "---\n")
    sys.stdout.flush()


def rate_of(stamps: list[float]) -> dict[str, Any]:
    """``rate_hz`` and ``period_s`` (``mean``, ``min``, ``max``, ``std_dev``) of arrival times."""
    periods = [b - a for a, b in itertools.pairwise(stamps)]
    mean = statistics.fmean(periods)
    return {"rate_hz": 1.0 / mean if mean > 0 else math.inf,
            "period_s": {"mean": mean, "min": min(periods), "max": max(periods),
                         "std_dev": statistics.pstdev(periods)}}


def short_of(error: CliError, received: int, count: int | None,
             what: str = "message(s) received") -> CliError:
    """``error``, or when it is a missed deadline of a command waiting for ``count`` items, the
    same saying how many came (``"<received> of <count> <what>"``)."""
    if error.code == EXIT_FAILURE and count is not None and error.message.endswith("(--timeout)"):
        return CliError(f"{error.message}: {received} of {count} {what}", EXIT_FAILURE)
    return error


def _type_name(msg_type: type) -> str:
    from aiosugar.ros import type_name

    return type_name(msg_type)
