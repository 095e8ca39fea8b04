"""The message types the ROS graph knows each subscribed topic by, checked against ours.

A subscription of one type on a topic that another endpoint has as another type receives
nothing from that endpoint, and says nothing: the middleware matches by type, silently. Two
places report it here, for every subscription of the bridge's nodes:

- at subscription time, when the middleware refuses it (one process, one DDS participant,
  takes one type per topic: a publisher or subscription of this process has it as another
  type), ``clash_error`` makes the refusal a ``TopicTypeError`` naming both types and the
  endpoints' nodes (``rclpy`` raises ``RCLError: invalid allocator`` then);
- afterwards, ``TypeWatch`` looks at the graph's types of every subscribed topic (one graph
  query per look, at once after a subscription, then with growing intervals up to
  ``LONGEST_S``) and warns once per publishing node and type naming the topic, both types and
  that node.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections import Counter
from typing import Any

from ..errors import TopicTypeError

log = logging.getLogger("aiosugar.ros")

#: seconds between two looks at the graph once nothing changed for a while
LONGEST_S = 2.0
#: seconds from a new subscription to the first look (discovery takes a few hundred ms)
FIRST_S = 0.05


def _fqn(info: Any) -> str:
    namespace = info.node_namespace.rstrip("/")
    return f"{namespace}/{info.node_name}"


def clash_error(rcl: Any, topic: str, ours: str, kind: str) -> TopicTypeError | None:
    """Why the middleware refused a ``kind`` (``subscription``/``publisher``) of type ``ours`` on
    ``topic`` by node ``rcl``: a ``TopicTypeError`` when the graph has the topic as another type,
    None when it does not (the refusal has another cause)."""
    try:
        resolved = rcl.resolve_topic_name(topic)
        endpoints = [*rcl.get_publishers_info_by_topic(resolved),
                     *rcl.get_subscriptions_info_by_topic(resolved)]
    except Exception:  # a name rcl cannot resolve: not a type clash
        return None
    others: dict[str, list[str]] = {}
    for info in endpoints:
        if info.topic_type != ours:
            others.setdefault(info.topic_type, [])
            node = _fqn(info)
            if node not in others[info.topic_type]:
                others[info.topic_type].append(node)
    if not others:
        return None
    theirs = ", ".join(f"{kind_} (by {', '.join(nodes)})" for kind_, nodes in others.items())
    return TopicTypeError(
        f"topic '{resolved}': {rcl.get_fully_qualified_name()} cannot create a {kind} of type {ours}: this "
        f"process already has the topic as {theirs}, and one process takes one type per topic",
        resolved, ours, sorted(others), sorted({node for nodes in others.values() for node in nodes}))


class TypeWatch:
    """Warns once per (topic, our type, publishing node, its type) when a publisher on the graph
    has a subscribed topic as another type than a subscription of this bridge has it (see the
    module docstring). Runs on the loop; ``query`` is an rclpy node of the bridge's context."""

    def __init__(self, query: Any) -> None:
        self._query = query
        #: (resolved topic, our type, subscribing node) → how many subscriptions
        self._subscribed: Counter[tuple[str, str, str]] = Counter()
        self._warned: set[tuple[str, str, str, str]] = set()
        self._task: asyncio.Task[None] | None = None
        self._soon: asyncio.Event | None = None

    def add(self, topic: str, ours: str, node: str) -> None:
        """A subscription of type ``ours`` on the resolved ``topic`` by ``node`` (fully qualified)."""
        self._subscribed[(topic, ours, node)] += 1
        if self._task is None:
            try:
                loop = asyncio.get_running_loop()
            except RuntimeError:  # subscribed from outside the loop: looked at by the next one made on it
                return
            self._soon = asyncio.Event()
            self._task = loop.create_task(self._watch(), name="aiosugar-topic-types")
        assert self._soon is not None
        self._soon.set()

    def remove(self, topic: str, ours: str, node: str) -> None:
        key = (topic, ours, node)
        self._subscribed[key] -= 1
        if self._subscribed[key] <= 0:
            del self._subscribed[key]

    async def close(self) -> None:
        task, self._task = self._task, None
        if task is not None:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task

    async def _watch(self) -> None:
        assert self._soon is not None
        interval = FIRST_S
        while True:
            try:
                async with asyncio.timeout(interval):
                    await self._soon.wait()
                self._soon.clear()
                interval = FIRST_S  # a new subscription: look soon, and again as discovery goes on
                await asyncio.sleep(FIRST_S)
            except TimeoutError:
                interval = min(interval * 2, LONGEST_S)
            try:
                self.check()
            except Exception:  # the graph of a context shutting down; never the end of the watch
                log.debug("topic type check failed", exc_info=True)

    def check(self) -> None:
        """One look at the graph: warn about each publisher of another type not warned about yet."""
        if not self._subscribed:
            return
        known = dict(self._query.get_topic_names_and_types())
        for topic, ours, node in list(self._subscribed):
            if all(kind == ours for kind in known.get(topic, ())):
                continue
            for info in self._query.get_publishers_info_by_topic(topic):
                publisher = _fqn(info)
                key = (topic, ours, publisher, info.topic_type)
                if info.topic_type == ours or key in self._warned:
                    continue
                self._warned.add(key)
                log.warning("topic '%s': %s subscribes to it as %s, but %s publishes it as %s: none of "
                            "those messages arrive (the types must match)", topic, node, ours, publisher,
                            info.topic_type)
