"""The one thread per process that runs rclpy: it waits and takes, the loop does the rest."""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
from typing import Literal

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.task import Future

from ..._log import RateLimitedLog

log = logging.getLogger("aiosugar.ros")
_limited = RateLimitedLog(log)

ExecutorKind = Literal["events", "single"]

# ``spin()`` of EventsExecutor is broken in rclpy 7.1.6 (100 % CPU, no callbacks). A loop of
# ``spin_once`` went back to Python after every callback, taking the GIL again just as the loop,
# woken for the message, wanted it (post → the loop's drain: median 33 µs, 16 µs without, on a
# 2-core VM). ``spin_until_future_complete`` stays in rclpy between callbacks until its future is
# done or the timeout passes; ``stop`` completes the future, which ends the spin at once (``wake()``
# does not end a spin of EventsExecutor in rclpy 7.1.6), and so does a context shut down. A spin
# that times out costs a wake-up of the thread (~0.3 ms of CPU on this VM: 0.03 % of a core, in
# every process, at one a second), so the timeout is an hour; ``timeout_sec=None`` is no
# option: EventsExecutor 7.1.6 then holds the GIL and every other thread of the process stops.
_SPIN_TIMEOUT_S = 3600.0
_ERROR_BACKOFF_S = 0.01


class ExecutorThread:
    """Runs an rclpy executor until stopped; callbacks it runs only post to the loop's Inbox.

    An exception escaping a spin (a broken entity, a bug in rclpy) is logged and the thread keeps
    serving the other entities.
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
        #: what the current spin runs until: ``stop`` completes it (a new one per spin, so done
        #: callbacks do not pile up on one future)
        self._spin_until = Future()

    def start(self) -> None:
        self._thread.start()

    def add_node(self, node: rclpy.node.Node) -> None:
        self.executor.add_node(node)

    def remove_node(self, node: rclpy.node.Node) -> None:
        self.executor.remove_node(node)

    async def stop(self, timeout: float) -> None:
        """Stop spinning and join the thread without blocking the loop."""
        self._stopping.set()  # before completing the future: a spin that starts after sees it set
        self._spin_until.set_result(None)
        try:
            await asyncio.wait_for(asyncio.shield(self._stopped), timeout)
        except TimeoutError:
            raise TimeoutError(f"ROS executor thread did not stop within {timeout} s") from None
        self._thread.join()  # it has signalled its exit: this returns at once

    def _run(self) -> None:
        try:
            while True:
                # the future of this spin is in place before the check: ``stop`` completes either
                # this one (the spin returns at once) or the previous one after setting the flag
                self._spin_until = until = Future()
                if self._stopping.is_set() or not self._context.ok():
                    break
                try:
                    self.executor.spin_until_future_complete(until, timeout_sec=_SPIN_TIMEOUT_S)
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
