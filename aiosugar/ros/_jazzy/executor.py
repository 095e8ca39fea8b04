"""The one thread per process that runs rclpy: it waits and takes, the loop does the rest."""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.task import Future

from ..._log import RateLimitedLog
from ..executors import ExecutorKind, check_executor_kind
from .waitset import WaitSetExecutor

log = logging.getLogger("aiosugar.ros")
_limited = RateLimitedLog(log)

# "events" and "single" run ``spin_until_future_complete``: it stays in rclpy between callbacks
# until its future is done or the timeout passes; ``stop`` completes the future, which ends the
# spin at once (``wake()`` does not end a spin of EventsExecutor in rclpy 7.1.6; its ``spin()`` is
# broken there: full CPU, no callbacks), and so does a context shut down. ``timeout_sec=None`` is
# no option (EventsExecutor 7.1.6 then holds the GIL and every other thread stops), so a spin ends
# after an hour and starts again. "waitset" runs ``WaitSetExecutor.serve`` until ``stop``.
_SPIN_TIMEOUT_S = 3600.0
_ERROR_BACKOFF_S = 0.01


class ExecutorThread:
    """Runs an rclpy executor until stopped; callbacks it runs only post to the loop's Inbox.

    ``kind``: ``"waitset"`` (:class:`WaitSetExecutor`, the thread owns one rcl wait set: entity
    churn cannot crash it), ``"events"`` (rclpy's C++ EventsExecutor, which in rclpy 7.1.6 is known
    to crash the process with SIGSEGV when entities or peers come and go) or ``"single"``
    (``SingleThreadedExecutor``). An exception escaping a spin (a broken entity, a bug in rclpy) is
    logged and the thread keeps serving the other entities.
    """

    def __init__(self, context: Context, kind: ExecutorKind, loop: asyncio.AbstractEventLoop) -> None:
        check_executor_kind(kind)
        self.executor: Executor
        if kind == "waitset":
            self.executor = WaitSetExecutor(context=context)
        elif kind == "events":
            self.executor = EventsExecutor(context=context)
        else:
            self.executor = SingleThreadedExecutor(context=context)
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
        if isinstance(self.executor, WaitSetExecutor):
            self.executor.stop()
        else:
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
                    if isinstance(self.executor, WaitSetExecutor):
                        self.executor.serve()
                    else:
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
            if isinstance(self.executor, WaitSetExecutor):
                self.executor.shutdown(timeout_sec=0)  # its guard condition goes before the context
            with contextlib.suppress(RuntimeError):  # a closed loop has nobody waiting
                self._loop.call_soon_threadsafe(self._stopped.set_result, None)
