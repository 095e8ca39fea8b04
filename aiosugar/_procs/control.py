"""The control channel between the launcher and a component process: JSON lines over pipes.

Launcher → child (the child's stdin, after the spec): ``{"id": n, "op": "start" | "stop" |
"restart" | "execute", "kwargs": {...}}`` (``execute``: ``name`` and ``kwargs_json`` of an
``execute_method`` request); end of stdin means "shut down and exit", preceded by ``{"bye":
true}`` when the launcher closes it (not when the launcher dies). Child → launcher (the
control pipe): ``{"state": label}`` after attaching and after every lifecycle transition,
``{"config": state}`` after every accepted configuration change (``spec.config_state``: what a
respawn restores), ``{"reply": n, "result": ...}`` or ``{"reply": n, "error": "..."}`` per
command (an ``execute``'s result is ``execute_method.reply``'s: the method's result encoded by
``aiosugar._component.results``, its refusal, or what it raised, by type name), ``{"beat":
{...}}`` at every status heartbeat (its health, fallbacks and event counters:
``aiosugar._component.introspection.report``; ``{"beat": 1}`` is a heartbeat without a report),
and ``{"run": {...}}`` per completed run of a routed event (see
``aiosugar._procs.remote_runs``).

Both pipes are private to the process instance the launcher spawned: liveness, ``execute`` and
the runs ``wait_for`` returns come from that instance only, never from another process on the
ROS graph. A line is at most ``LINE_LIMIT`` bytes: the sender refuses (or replaces) a longer one.
"""

from __future__ import annotations

import asyncio
import json
import logging
import os
from collections.abc import Mapping
from typing import Any

log = logging.getLogger("aiosugar.control")

#: commands a component process accepts (the component's lifecycle actions)
OPS = frozenset({"start", "stop", "restart", "execute"})
#: a control line longer than this is a protocol error, not a message
LINE_LIMIT = 1 << 20
#: the heartbeat line
BEAT = b'{"beat": 1}\n'


def line(message: dict[str, Any]) -> bytes:
    return json.dumps(message).encode() + b"\n"


def parse(raw: bytes) -> dict[str, Any]:
    message = json.loads(raw)
    if not isinstance(message, dict):
        raise ValueError(f"control message must be a JSON object, not {raw[:80]!r}")
    return message


def settle(pending: Mapping[Any, asyncio.Future[Any]], key: Any, message: dict[str, Any], who: str,
           field: str) -> None:
    """Answer the future waiting for ``key`` (if any still waits): with the message's ``field``,
    or with a ``RuntimeError`` naming ``who`` when the ``message`` reports an error."""
    future = pending.get(key)
    if future is None or future.done():
        return
    if "error" in message:
        future.set_exception(RuntimeError(f"{who}: {message['error']}"))
    else:
        future.set_result(message.get(field))


async def next_line(stream: asyncio.StreamReader, what: str) -> bytes:
    """The next line of ``stream`` (``b""`` at its end); a line over the limit is logged, skipped
    and not raised, so one bad line never ends the channel."""
    while True:
        try:
            return await stream.readline()
        except ValueError as exc:  # over the limit: the stream dropped what it had of the line
            log.error("%s: a line over %d bytes skipped (%s)", what, LINE_LIMIT, exc)


async def reader(fd: int) -> asyncio.StreamReader:
    """A stream reader over pipe ``fd`` (owned from now on)."""
    loop = asyncio.get_running_loop()
    stream = asyncio.StreamReader(limit=LINE_LIMIT)
    await loop.connect_read_pipe(lambda: asyncio.StreamReaderProtocol(stream), os.fdopen(fd, "rb", 0))
    return stream


async def writer(fd: int) -> asyncio.WriteTransport:
    """A non-blocking write transport over pipe ``fd`` (owned from now on)."""
    loop = asyncio.get_running_loop()
    transport, _ = await loop.connect_write_pipe(asyncio.Protocol, os.fdopen(fd, "wb", 0))
    return transport
