"""rclpy futures (completed on the executor thread) as asyncio futures (resolved on the loop)."""

from __future__ import annotations

import asyncio
from typing import Any

from rclpy.task import Future as RclFuture

from .inbox import Inbox


def adopt(rcl_future: RclFuture, inbox: Inbox) -> asyncio.Future[Any]:
    """An asyncio future that takes ``rcl_future``'s outcome, set on the loop via the Inbox."""
    loop_future: asyncio.Future[Any] = asyncio.get_running_loop().create_future()
    inbox.track(loop_future)
    rcl_future.add_done_callback(lambda done: inbox.post(_transfer, done, loop_future))
    return loop_future


def _transfer(done: RclFuture, loop_future: asyncio.Future[Any]) -> None:
    if loop_future.done():  # the awaiting task gave up (timeout or cancellation)
        return
    exc = done.exception()
    if exc is not None:
        loop_future.set_exception(exc)
    elif done.cancelled():
        loop_future.cancel()
    else:
        loop_future.set_result(done.result())
