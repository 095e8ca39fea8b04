"""Waiting on the ROS graph (``aiosugar.ros.graph.wait_for_graph``): looked at with backoff,
bounded by a deadline with a clear error, ended early by a future. No ROS involved: the
predicate stands for a graph query."""

from __future__ import annotations

import asyncio

import pytest

from aiosugar.ros import BridgeError
from aiosugar.ros.errors import GraphTimeoutError, ServiceUnavailableError
from aiosugar.ros.graph import DISCOVERY, GraphPoll, wait_for_graph


class Looks:
    """A predicate that becomes true at its ``after``-th look, recording when it was looked at."""

    def __init__(self, after: int | None = None) -> None:
        self.after = after
        self.at: list[float] = []

    def __call__(self) -> bool:
        self.at.append(asyncio.get_running_loop().time())
        return self.after is not None and len(self.at) >= self.after


async def test_a_state_that_holds_is_seen_at_once() -> None:
    looks = Looks(after=1)
    assert await wait_for_graph(looks, 1.0, "x") is True
    assert len(looks.at) == 1


async def test_the_interval_grows_from_first_to_longest() -> None:
    looks = Looks(after=7)
    start = asyncio.get_running_loop().time()
    assert await wait_for_graph(looks, 5.0, "x", poll=GraphPoll(first=0.01, longest=0.04))
    gaps = [b - a for a, b in zip([start, *looks.at], looks.at, strict=False)][1:]
    expected = [0.01, 0.02, 0.04, 0.04, 0.04, 0.04]
    assert all(gap >= want - 0.002 for gap, want in zip(gaps, expected, strict=True)), gaps
    assert GraphPoll(first=0.005, longest=0.1) == DISCOVERY


async def test_the_deadline_raises_a_clear_error_after_a_last_look() -> None:
    looks = Looks()
    loop = asyncio.get_running_loop()
    start = loop.time()
    with pytest.raises(GraphTimeoutError, match=r"the server of 'x': not within 0\.1 s"):
        await wait_for_graph(looks, 0.1, "the server of 'x'")
    assert looks.at[-1] - start >= 0.1 - 0.002  # the last look is at or after the deadline
    assert issubclass(GraphTimeoutError, BridgeError) and issubclass(GraphTimeoutError, TimeoutError)
    assert issubclass(ServiceUnavailableError, GraphTimeoutError)


async def test_a_zero_timeout_still_looks_and_the_error_can_be_chosen() -> None:
    looks = Looks()
    with pytest.raises(ServiceUnavailableError, match="nobody"):
        await wait_for_graph(looks, 0.0, "x", error=lambda: ServiceUnavailableError("nobody"))
    assert len(looks.at) == 2  # at once, and after the deadline
    assert await wait_for_graph(Looks(after=2), 0.0, "x") is True


async def test_a_future_ends_the_wait_first_and_is_left_as_it_is() -> None:
    loop = asyncio.get_running_loop()
    answer: asyncio.Future[int] = loop.create_future()
    loop.call_later(0.05, answer.set_result, 7)
    looks = Looks()
    later = GraphPoll(first=0.02, longest=1.0, growth=50.0, at_once=False)
    assert await wait_for_graph(looks, None, "x", poll=later, unless=answer) is False
    assert answer.result() == 7 and len(looks.at) == 1  # looked at 20 ms only, not at once


async def test_a_pending_future_is_not_cancelled_by_the_timeout_nor_by_cancellation() -> None:
    loop = asyncio.get_running_loop()
    answer: asyncio.Future[int] = loop.create_future()
    with pytest.raises(GraphTimeoutError):
        await wait_for_graph(Looks(), 0.05, "x", unless=answer)
    assert not answer.done()
    waiting = asyncio.ensure_future(wait_for_graph(Looks(), None, "x", unless=answer))
    await asyncio.sleep(0.02)
    waiting.cancel()
    with pytest.raises(asyncio.CancelledError):
        await waiting
    assert not answer.done()
