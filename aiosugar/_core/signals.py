"""Clean SIGINT/SIGTERM handling for a recipe's main coroutine: ``aiosugar.run(main())``.

A signal cancels the main task once; whatever it is in (``async with launcher`` among them)
unwinds as on any cancellation, so every component is shut down and every process reaped
before the program ends. Further signals during that shutdown are ignored (every step of it has
a deadline of its own).
"""

from __future__ import annotations

import asyncio
import logging
import signal
from collections.abc import Coroutine
from typing import Any, TypeVar

from aiosugar._core.logs import configure_default_logging

log = logging.getLogger("aiosugar.launcher")

T = TypeVar("T")
#: the signals that stop a recipe cleanly
SIGNALS = (signal.SIGINT, signal.SIGTERM)


async def until_signalled(main: Coroutine[Any, Any, T]) -> T | None:
    """Await ``main`` in the current task; SIGINT or SIGTERM cancels it. Returns its result, or
    None when a signal stopped it (its cancellation is then not raised)."""
    task = asyncio.current_task()
    assert task is not None
    loop = asyncio.get_running_loop()
    signalled: list[int] = []

    def on_signal(signum: int) -> None:
        if not signalled:
            log.info("%s: shutting down", signal.Signals(signum).name)
            task.cancel()
        signalled.append(signum)

    for signum in SIGNALS:
        loop.add_signal_handler(signum, on_signal, signum)
    try:
        return await main
    except asyncio.CancelledError:
        if not signalled:
            raise
        task.uncancel()
        return None
    finally:
        for signum in SIGNALS:
            loop.remove_signal_handler(signum)


def run(main: Coroutine[Any, Any, T], *, debug: bool | None = None) -> T | None:
    """``asyncio.run(main)`` for a recipe: uvloop when installed, and SIGINT or SIGTERM stops
    ``main`` cleanly (see the module docstring). Returns ``main``'s result, or None when a
    signal stopped it; raises what ``main`` raises. Must be called from the main thread."""
    configure_default_logging()
    try:
        import uvloop

        runner = asyncio.Runner(debug=debug, loop_factory=uvloop.new_event_loop)
    except ImportError:
        runner = asyncio.Runner(debug=debug)
    with runner:
        return runner.run(until_signalled(main))
