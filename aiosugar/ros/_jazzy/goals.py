"""Action goals on the loop: send, await the result, stream feedback, cancel."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator
from typing import Any

from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from rclpy.action.client import ClientGoalHandle

from ..._core.mailbox import Mailbox
from ..abc import GoalHandle as GoalHandleABC
from ..errors import CallTimeoutError, GoalFailedError, GoalLostError, GoalRejectedError
from .futures import adopt
from .inbox import Inbox
from .services import Servers, answer, wait_for_server

log = logging.getLogger("aiosugar.ros")

_FEEDBACK_BUFFER = 100


class GoalHandle(GoalHandleABC):
    """An accepted goal. Feedback is buffered (newest ``_FEEDBACK_BUFFER``, drops logged) until
    read; ``feedback()`` is one stream, ended when the goal ends.

    ``result()`` waits as long as the goal runs on a server that is on the graph; once the
    server that accepted it has left the graph (see ``services.Servers`` for how soon that is
    known) it raises ``GoalLostError``.
    """

    def __init__(self, action: str, inbox: Inbox) -> None:
        self.action = action
        self.status = GoalStatus.STATUS_UNKNOWN
        self._inbox = inbox
        self._rcl: ClientGoalHandle | None = None
        self._result: asyncio.Future[Any] | None = None
        self._rcl_result: Any = None
        self._servers: Servers | None = None
        self._lost_error: GoalLostError | None = None
        self._feedback: Mailbox[Any] = Mailbox(
            _FEEDBACK_BUFFER, log, f"goal on '{action}': feedback buffer full (%d), %d oldest dropped")
        self._cancelling: asyncio.Task[None] | None = None

    def on_feedback(self, feedback_msg: Any) -> None:
        """Executor-thread feedback callback."""
        self._inbox.post(self._feedback.push, feedback_msg.feedback)

    def accepted(self, rcl_handle: ClientGoalHandle, servers: Servers) -> None:
        self._rcl = rcl_handle
        self._servers = servers
        self.status = GoalStatus.STATUS_ACCEPTED
        self._rcl_result = rcl_handle.get_result_async()
        self._result = adopt(self._rcl_result, self._inbox)
        self._result.add_done_callback(self._end)

    def _end(self, _: asyncio.Future[Any]) -> None:
        self._feedback.close()

    async def result(self) -> Any:
        assert self._result is not None and self._servers is not None
        if self._lost_error is not None:
            raise self._lost_error
        try:
            response = await answer(self._result, self._servers, None, self._lost, self._lost)
        except GoalLostError as exc:
            self._lost_error = exc
            self._result.cancel()  # ends the feedback stream too
            self._rcl_result.cancel()  # withdraws the result request from the client
            raise
        except asyncio.CancelledError:
            if not self._result.done():
                log.info("task awaiting goal on '%s' was cancelled: cancelling the goal", self.action)
                self._cancelling = asyncio.get_running_loop().create_task(self._cancel_unobserved())
            raise
        self.status = response.status
        if response.status != GoalStatus.STATUS_SUCCEEDED:
            raise GoalFailedError(self.action, response.status, response.result)
        return response.result

    def _lost(self) -> GoalLostError:
        log.warning("goal on '%s': its action server left the ROS graph before the goal ended",
                    self.action)
        return GoalLostError(f"goal on '{self.action}' is lost: the action server that accepted it "
                             "left the ROS graph before the goal ended (its process ended?)")

    async def _cancel_unobserved(self) -> None:
        """Cancel on behalf of a task that stopped awaiting; the outcome can only be logged."""
        try:
            if not await self.cancel():
                log.warning("server of '%s' refused to cancel the abandoned goal", self.action)
        except Exception:
            log.exception("cancelling the abandoned goal on '%s' failed", self.action)

    def feedback(self) -> AsyncIterator[Any]:
        return self._feedback

    async def cancel(self, *, timeout: float | None = 5.0) -> bool:
        try:
            assert self._rcl is not None
            async with asyncio.timeout(timeout):
                response = await adopt(self._rcl.cancel_goal_async(), self._inbox)
        except TimeoutError:
            raise CallTimeoutError(
                f"cancel of goal on '{self.action}' not answered within {timeout} s") from None
        return len(response.goals_canceling) > 0


async def send_goal(client: ActionClient, goal: Any, inbox: Inbox, timeout: float | None) -> GoalHandle:
    """Send ``goal`` and return its handle once accepted (deadline covers finding the server)."""
    loop = asyncio.get_running_loop()
    start = loop.time()
    name = client._action_name
    await wait_for_server(client.server_is_ready, f"action server '{name}'", timeout)
    servers = Servers(client._node, f"{name}/_action/get_result")
    handle = GoalHandle(name, inbox)
    rcl_future = client.send_goal_async(goal, feedback_callback=handle.on_feedback)
    acceptance = adopt(rcl_future, inbox)
    remaining = None if timeout is None else max(0.0, timeout - (loop.time() - start))
    try:
        async with asyncio.timeout(remaining):
            rcl_handle = await asyncio.shield(acceptance)
    except (TimeoutError, asyncio.CancelledError) as exc:
        # The goal may still be accepted later: cancel it then, so nothing runs unobserved.
        acceptance.add_done_callback(_cancel_if_accepted)
        if isinstance(exc, TimeoutError):
            raise CallTimeoutError(
                f"action server '{name}' did not answer the goal within {timeout} s") from None
        raise
    if not rcl_handle.accepted:
        raise GoalRejectedError(f"action server '{name}' rejected the goal")
    servers.note()
    handle.accepted(rcl_handle, servers)
    return handle


def _cancel_if_accepted(acceptance: asyncio.Future[Any]) -> None:
    if not acceptance.cancelled() and acceptance.exception() is None and acceptance.result().accepted:
        acceptance.result().cancel_goal_async()
