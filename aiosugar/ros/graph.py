"""Waiting on the ROS graph: a predicate looked at with backoff, bounded by a deadline.

Jazzy's rclpy exposes no graph-change event to Python, so a state of the graph (a server
discovered, the servers that had a request gone) can only be found by asking again. Every such
wait of the bridge is ``wait_for_graph``: it looks at the predicate on a schedule (``GraphPoll``)
that starts short and grows, so a state that comes at once is seen at once and a long wait costs
few graph queries. Plain asyncio: any backend may use it.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .errors import GraphTimeoutError


@dataclass(frozen=True)
class GraphPoll:
    """When to look: at once (``at_once``), then after ``first`` seconds, each interval
    ``growth`` times the previous one, at most ``longest``."""

    first: float
    longest: float
    growth: float = 2.0
    at_once: bool = True


#: finding a server: looked for at once, then after 5 ms, the interval doubling up to 100 ms
DISCOVERY = GraphPoll(first=0.005, longest=0.1)


async def wait_for_graph(holds: Callable[[], bool], timeout: float | None, what: str, *,
                         poll: GraphPoll = DISCOVERY, unless: asyncio.Future[Any] | None = None,
                         error: Callable[[], Exception] | None = None) -> bool:
    """Return True once ``holds()`` (a query of the graph, called on the loop) is true.

    ``unless``: a future whose completion ends the wait first: False is returned (the future is
    left as it is, and is never cancelled here). ``timeout`` (seconds, None: no deadline): once
    it has passed and ``holds()``, looked at once more, is still false, ``error()`` is raised,
    or a :class:`GraphTimeoutError` that names ``what``. Cancelling the caller cancels the wait.
    """
    loop = asyncio.get_running_loop()
    deadline = None if timeout is None else loop.time() + timeout
    if poll.at_once and holds():
        return True
    interval = poll.first
    while True:
        wait = interval if deadline is None else min(interval, max(0.0, deadline - loop.time()))
        if unless is None:
            await asyncio.sleep(wait)
        else:
            done, _ = await asyncio.wait({unless}, timeout=wait)
            if done:
                return False
        if holds():
            return True
        if deadline is not None and loop.time() >= deadline:
            raise error() if error is not None else GraphTimeoutError(
                f"{what}: not within {timeout} s")
        interval = min(interval * poll.growth, poll.longest)
