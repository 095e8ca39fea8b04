"""Action servers whose goals execute on the loop.

rclpy runs an action server's execute callback as a task of its executor, on the executor
thread. Here the accepted goal is handed to the loop instead, and ``execute(goal_handle)``
(``async def`` on the loop, ``def`` in a worker thread) runs there, so a long goal never holds
the executor. The policy is the original component's: every goal is accepted and a new goal
aborts the one executing; cancel requests are accepted (``execute`` sees
``goal_handle.is_cancel_requested`` and calls ``goal_handle.canceled()``). A callback that
returns a result with the goal still active succeeds it; one that raises aborts it.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from typing import Any

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.node import Node

from ..._core.callables import call_work
from .inbox import Inbox

log = logging.getLogger("aiosugar.ros")


class LoopActionServer(ActionServer):
    """An rclpy ``ActionServer`` whose accepted goals run ``execute`` on the loop, one at a time."""

    def __init__(self, node: Node, action_type: Any, name: str,
                 execute: Callable[[ServerGoalHandle], Any], inbox: Inbox) -> None:
        super().__init__(node, action_type, name, execute_callback=execute,
                         goal_callback=lambda _goal: GoalResponse.ACCEPT,
                         cancel_callback=lambda _request: CancelResponse.ACCEPT)
        self._execute = execute
        self._inbox = inbox
        self._current: asyncio.Task[None] | None = None

    def notify_execute(self, goal_handle: ServerGoalHandle, execute_callback: Any) -> None:
        """Called on the executor thread when a goal is accepted: hand it to the loop."""
        self._inbox.post(self._start, goal_handle)

    def _start(self, goal_handle: ServerGoalHandle) -> None:
        previous = self._current
        self._current = asyncio.get_running_loop().create_task(
            self._run(goal_handle, previous), name=f"aiosugar-goal:{bytes(goal_handle.goal_id.uuid).hex()}")

    async def _run(self, goal_handle: ServerGoalHandle, previous: asyncio.Task[None] | None) -> None:
        if previous is not None and not previous.done():
            previous.cancel()  # the newer goal wins: the one executing is aborted
            await asyncio.gather(previous, return_exceptions=True)
        result = None
        try:
            result = await call_work(self._execute, (goal_handle,))
        except asyncio.CancelledError:
            log.info("goal %s aborted: a newer goal arrived or the server closed",
                     bytes(goal_handle.goal_id.uuid).hex())
        except Exception:
            log.exception("action goal execution raised; the goal is aborted")
        if goal_handle.is_active:
            if isinstance(result, self.action_type.Result):
                goal_handle.succeed()
            else:
                goal_handle.abort()
        self._finish(goal_handle, result)

    def _finish(self, goal_handle: ServerGoalHandle, result: Any) -> None:
        """What rclpy's ``_execute_goal`` does after the callback: send the result."""
        response = self.action_type.Impl.GetResultService.Response()
        response.status = goal_handle.status
        if not isinstance(result, self.action_type.Result):
            result = self.action_type.Result()
        response.result = result
        future = self._result_futures.get(bytes(goal_handle.goal_id.uuid))
        if future is not None and not future.done():
            future.set_result(response)

    async def aclose(self) -> None:
        """Abort the executing goal and destroy the server (the node stays)."""
        if self._current is not None:
            self._current.cancel()
            await asyncio.gather(self._current, return_exceptions=True)
        self.destroy()  # rclpy's ActionServer.destroy

    async def close(self) -> None:
        """Alias of ``aclose`` (the name the README documents)."""
        await self.aclose()
