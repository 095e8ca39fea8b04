"""The one thread per process that runs rclpy: it waits and takes, the loop does the rest."""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import threading
from typing import Literal

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.publisher import Publisher
from std_msgs.msg import Empty

from ..._log import RateLimitedLog

log = logging.getLogger("aiosugar.ros")
_limited = RateLimitedLog(log)

ExecutorKind = Literal["events", "single"]

# ``spin()`` of EventsExecutor is broken in rclpy 7.1.6 (100 % CPU, no callbacks); a loop of
# ``spin_once`` with a timeout works. Its ``wake()`` does not end a ``spin_once`` (a stop waited
# out the timeout: ~1 s per bridge at every shutdown), so ``stop`` also sends the thread a message
# of its own (ends it in ~1 ms); the timeout only bounds a stop whose message is lost. It costs
# no CPU while idle.
_SPIN_TIMEOUT_S = 1.0
_ERROR_BACKOFF_S = 0.01


class ExecutorThread:
    """Runs an rclpy executor until stopped; callbacks it runs only post to the loop's Inbox.

    An exception escaping ``spin_once`` (a broken entity, a bug in rclpy) is logged and the thread
    keeps serving the other entities.
    """

    def __init__(self, context: Context, kind: ExecutorKind, loop: asyncio.AbstractEventLoop) -> None:
        if kind == "events":
            self.executor = EventsExecutor(context=context)
        elif kind == "single":
            self.executor = SingleThreadedExecutor(context=context)
        else:
            raise ValueError(f"executor must be 'events' or 'single', not {kind!r}")
        self._context = context
        self._loop = loop
        self._stopping = threading.Event()
        self._stopped: asyncio.Future[None] = loop.create_future()
        self._thread = threading.Thread(target=self._run, name="aiosugar-ros-executor", daemon=True)
        self._waker: Publisher | None = None

    def start(self) -> None:
        self._thread.start()

    def wake_through(self, node: rclpy.node.Node) -> None:
        """Spin ``node`` too, with a subscription that ``stop`` publishes to (a hidden topic of
        this thread's own)."""
        topic = f"~/_wake_{os.getpid()}_{id(self):x}"
        node.create_subscription(Empty, topic, lambda _: None, 1)
        self._waker = node.create_publisher(Empty, topic, 1)
        self.add_node(node)

    def add_node(self, node: rclpy.node.Node) -> None:
        self.executor.add_node(node)

    def remove_node(self, node: rclpy.node.Node) -> None:
        self.executor.remove_node(node)

    async def stop(self, timeout: float) -> None:
        """Stop spinning and join the thread without blocking the loop."""
        self._stopping.set()
        self.executor.wake()
        if self._waker is not None:
            self._waker.publish(Empty())
        try:
            await asyncio.wait_for(asyncio.shield(self._stopped), timeout)
        except TimeoutError:
            raise TimeoutError(f"ROS executor thread did not stop within {timeout} s") from None
        self._thread.join()  # it has signalled its exit: this returns at once

    def _run(self) -> None:
        try:
            while not self._stopping.is_set() and self._context.ok():
                try:
                    self.executor.spin_once(timeout_sec=_SPIN_TIMEOUT_S)
                except ExternalShutdownException:
                    break
                except Exception as exc:
                    if self._stopping.is_set():
                        break
                    _limited.log(logging.ERROR, "spin", "rclpy executor raised %r; the executor thread keeps "
                                 "running", exc, exc_info=exc)
                    self._stopping.wait(_ERROR_BACKOFF_S)  # a persistent fault must not spin hot
        finally:
            with contextlib.suppress(RuntimeError):  # a closed loop has nobody waiting
                self._loop.call_soon_threadsafe(self._stopped.set_result, None)
