"""The benchmark cases: each one only wires ROS messages to the shared ``Job``'s receiver.

A case runs in a fresh process (see ``worker.py``), so it owns the only rclpy context there.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
import time
import uuid
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Literal

import rclpy
import uvloop
from rclpy.context import Context
from rclpy.executors import Executor, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from std_msgs.msg import Float64

from aiosugar.ros import Bridge
from benchmarks.measure import Job, Plan
from benchmarks.rosenv import QOS, TOPIC

Design = Literal["raw", "threaded", "bridge"]
Where = Literal["same", "cross", "idle"]
_EXECUTORS: dict[str, Callable[..., Executor]] = {
    "events": EventsExecutor, "single": SingleThreadedExecutor, "multi": MultiThreadedExecutor}


@dataclass(frozen=True)
class Case:
    """One configuration: design, executor, asyncio loop, where the publisher is."""

    design: Design
    executor: str
    where: Where
    loop: str = "-"

    @property
    def id(self) -> str:
        return "-".join(part for part in (self.design, self.executor, self.loop, self.where) if part != "-")

    def run(self, plan: Plan) -> dict[str, Any]:
        """Measure this case in the current process."""
        if self.design == "threaded":
            plan = plan.with_low_steps()
        job = Job(plan, cross=self.where == "cross", idle=self.where == "idle")
        if self.design == "raw":
            return run_raw(self.executor, job)
        if self.design == "threaded":
            return run_threaded(job)
        loop_factory = uvloop.new_event_loop if self.loop == "uvloop" else None
        with asyncio.Runner(loop_factory=loop_factory) as runner:
            return runner.run(run_bridge(self.executor, job))


@contextlib.contextmanager
def rclpy_node(executor_kind: str) -> Iterator[tuple[Node, Executor]]:
    """A private context with one node added to a new executor of ``executor_kind``."""
    context = Context()
    rclpy.init(context=context)
    node = Node("bench_sub", context=context)
    executor = _EXECUTORS[executor_kind](context=context)
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        executor.shutdown(timeout_sec=2.0)
        node.destroy_node()
        context.try_shutdown()


@contextlib.contextmanager
def spinning(executor: Executor) -> Iterator[None]:
    """Spin ``executor`` in a daemon thread for the duration of the block.

    A ``spin_once`` loop, as ``Executor.spin`` is, because ``EventsExecutor.spin()`` is broken
    in rclpy 7.1.6.
    """
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            executor.spin_once(timeout_sec=1.0)

    thread = threading.Thread(target=spin, name="bench-executor", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        executor.wake()
        thread.join(timeout=5.0)


@contextlib.contextmanager
def raw_subscriber(executor_kind: str, topics: Iterable[str],
                   on_msg: Callable[[Any], None]) -> Iterator[Node]:
    """The floor's subscriber: a plain rclpy node calling ``on_msg`` in its callback for every
    message on ``topics``, spinning for the duration of the block."""
    with rclpy_node(executor_kind) as (node, executor):
        for topic in topics:
            node.create_subscription(Float64, topic, on_msg, QOS)
        with spinning(executor):
            yield node


def run_raw(executor_kind: str, job: Job) -> dict[str, Any]:
    """(a)/(b) the floor: plain rclpy, latency taken in the rclpy callback."""
    with raw_subscriber(executor_kind, job.topics, job.receiver.on_msg) as node:
        return job.run(lambda: node.create_publisher(Float64, TOPIC, QOS))


def run_threaded(job: Job, output_topic: str | None = None) -> dict[str, Any]:
    """(c) the original Sugarcoat design: MultiThreadedExecutor, dict blackboard, action pool.

    With ``output_topic`` the action also publishes the message there (a publish_message action,
    as the original Monitor runs it).
    """
    blackboard: dict[str, dict[str, Any]] = {}
    pool = ThreadPoolExecutor(10)
    output: list[Any] = []

    def action(msg: Any) -> None:
        job.receiver.on_msg(msg)  # latency is taken at action start
        for publisher in output:
            publisher.publish(msg)

    def on_message(topic: str, msg: Any) -> None:
        blackboard[topic] = {"msg": msg, "time": time.time(), "id": uuid.uuid4()}
        if blackboard[topic]["msg"] is not None:  # the event's (trivial) condition
            pool.submit(action, msg)

    with rclpy_node("multi") as (node, executor):
        if output_topic is not None:
            output.append(node.create_publisher(Float64, output_topic, QOS))
        for topic in job.topics:
            node.create_subscription(Float64, topic, lambda msg, t=topic: on_message(t, msg), QOS)
        try:
            with spinning(executor):
                return job.run(lambda: node.create_publisher(Float64, TOPIC, QOS))
        finally:
            pool.shutdown(wait=False, cancel_futures=True)


async def run_bridge(executor_kind: Any, job: Job) -> dict[str, Any]:
    """(d) aiosugar: a sync handler runs inline on the asyncio loop."""
    async with Bridge(executor=executor_kind) as ros:
        node = ros.create_node("bench_sub")
        for topic in job.topics:
            node.subscribe(topic, Float64, QOS, handler=job.receiver.on_msg)
        return await asyncio.to_thread(job.run, lambda: node.publisher(TOPIC, Float64, QOS))


#: raw rclpy executors (the floor)
EXECUTORS = ("events", "single")
#: bridge executor kinds (``aiosugar.ros.executors``), the default first
BRIDGE_EXECUTORS = ("waitset", "events", "single")
BRIDGE_LOOPS = ("asyncio", "uvloop")


def _bridge_cases(where: Where) -> list[Case]:
    return [Case("bridge", kind, where, loop) for kind in BRIDGE_EXECUTORS for loop in BRIDGE_LOOPS]


def _all_cases() -> list[Case]:
    raw: list[Case] = [Case("raw", kind, where) for where in ("same", "cross") for kind in EXECUTORS]
    return [*raw, Case("threaded", "multi", "cross"), *_bridge_cases("same"), *_bridge_cases("cross"),
            Case("raw", "events", "idle"), *_bridge_cases("idle")]


#: every case, in run order, by id
CASES: dict[str, Case] = {case.id: case for case in _all_cases()}
