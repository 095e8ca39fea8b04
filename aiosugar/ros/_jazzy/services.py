"""Service clients awaited on the loop, and service servers answered on the loop."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from typing import Any

from rclpy.client import Client
from rclpy.node import Node
from rclpy.service import Service

from ..._core.callables import handler_runs_inline
from ..abc import ServiceHandler
from ..errors import CallTimeoutError, ServerLostError, ServiceUnavailableError
from ..graph import GraphPoll, wait_for_graph
from .futures import adopt
from .inbox import Inbox

log = logging.getLogger("aiosugar.ros")

#: while an answer is pending: its servers are noted after 50 ms (a quick answer costs no graph
#: query), then the graph is asked every 500 ms whether they are gone
_DEPARTURE = GraphPoll(first=0.05, longest=0.5, growth=10.0, at_once=False)


class Servers:
    """The servers of one service (the writers of its reply topic) that had a request.

    ``note()`` records those on the graph (the caller does it once the request is sent: a server
    that left stays listed until its discovery lease runs out, so a note taken a moment later
    still holds every server that got the request). ``gone()`` is True once every noted server
    has left the ROS graph: a server process that died leaves it when its lease runs out (5 s
    with ``FAST_DISCOVERY_PROFILE``, 20 s with Fast DDS defaults), which bounds how long a lost
    answer is waited for. A server that appears later (a respawn) never received the request
    and does not count.
    """

    def __init__(self, node: Node, service: str) -> None:
        self._node = node
        self._topic = f"rr{node.resolve_service_name(service)}Reply"
        self._gids: set[bytes] | None = None

    def _now(self) -> set[bytes]:
        return {bytes(info.endpoint_gid)
                for info in self._node.get_publishers_info_by_topic(self._topic, no_mangle=True)}

    def note(self) -> None:
        if not self._gids:
            self._gids = self._now()

    def gone(self) -> bool:
        if not self._gids:  # none noted yet, or the graph did not list the server yet
            self.note()
            return False
        return not self._gids & self._now()


async def answer(future: asyncio.Future[Any], servers: Servers, timeout: float | None,
                 lost: Callable[[], Exception], late: Callable[[], Exception]) -> Any:
    """``future``'s result; ``late()`` raised after ``timeout`` s, ``lost()`` once ``servers``
    are gone. ``future`` is left pending on either error (the caller withdraws it)."""
    if await wait_for_graph(servers.gone, timeout, "the servers leaving", poll=_DEPARTURE,
                            unless=future, error=late):
        raise lost()
    return future.result()


async def wait_for_server(is_ready: Callable[[], bool], what: str, timeout: float | None) -> None:
    """Return once ``is_ready()``; raise :class:`ServiceUnavailableError` after ``timeout``."""
    await wait_for_graph(is_ready, timeout, what, error=lambda: ServiceUnavailableError(
        f"{what} is not available (waited {timeout} s)"))


async def call(node: Node, client: Client, request: Any, inbox: Inbox, timeout: float | None) -> Any:
    """Send ``request`` on ``client`` and await the response within ``timeout`` seconds overall
    (``CallTimeoutError``); ``ServerLostError`` when every server that got it left the graph."""
    if not isinstance(request, client.srv_type.Request):
        raise TypeError(f"service '{client.srv_name}' takes a {client.srv_type.Request.__name__}, "
                        f"not {type(request).__name__}")
    loop = asyncio.get_running_loop()
    start = loop.time()
    await wait_for_server(client.service_is_ready, f"service '{client.srv_name}'", timeout)
    servers = Servers(node, client.srv_name)
    rcl_future = client.call_async(request)
    remaining = None if timeout is None else max(0.0, timeout - (loop.time() - start))
    response = adopt(rcl_future, inbox)
    try:
        return await answer(
            response, servers, remaining,
            lambda: ServerLostError(f"the server of service '{client.srv_name}' left the ROS graph "
                                    "before answering (its process ended?)"),
            lambda: CallTimeoutError(f"service '{client.srv_name}' did not answer within {timeout} s"))
    finally:
        response.cancel()
        if not rcl_future.done():
            client.remove_pending_request(rcl_future)


class _Deferred:
    """Returned by the executor-thread callback instead of a response: the loop will answer."""

    __slots__ = ("request",)

    def __init__(self, request: Any, _response: Any = None) -> None:
        self.request = request


class LoopService(Service):
    """An rclpy ``Service`` whose requests are answered by a handler on the loop.

    The executor calls ``callback`` then ``send_response`` on its thread; here the callback only
    wraps the request and ``send_response`` hands it, with its header, to the loop. The handler's
    response is sent from the loop when it is ready, so an ``async def`` handler never holds the
    executor thread. A handler that raises is logged and answered with a default response, so the
    client is not left waiting for its deadline.
    """

    def __init__(self, service_impl: Any, srv_type: Any, srv_name: str, handler: ServiceHandler,
                 callback_group: Any, qos_profile: Any, inbox: Inbox) -> None:
        super().__init__(service_impl, srv_type, srv_name, _Deferred, callback_group, qos_profile)
        self._handler = handler
        self._inbox = inbox
        self._tasks: set[asyncio.Task[None]] = set()

    def send_response(self, response: Any, header: Any) -> None:
        if isinstance(response, _Deferred):
            self._inbox.post(self._answer, response.request, header)
        else:
            super().send_response(response, header)

    def _answer(self, request: Any, header: Any) -> None:
        if not handler_runs_inline(self._handler):
            task = asyncio.get_running_loop().create_task(
                self._answer_async(request, header), name=f"aiosugar-srv:{self.srv_name}")
            self._tasks.add(task)
            task.add_done_callback(self._tasks.discard)
            return
        try:
            response = self._handler(request)
        except Exception:
            response = self._handler_failed()
        self._respond(response, header)

    async def _answer_async(self, request: Any, header: Any) -> None:
        try:
            response = await self._handler(request)  # type: ignore[misc]
        except Exception:
            response = self._handler_failed()
        self._respond(response, header)

    def _handler_failed(self) -> Any:
        log.exception("handler of service '%s' raised; sending a default response", self.srv_name)
        return self.srv_type.Response()

    def _respond(self, response: Any, header: Any) -> None:
        if not isinstance(response, self.srv_type.Response):
            log.error("handler of service '%s' returned %r, not a %s; sending a default response",
                      self.srv_name, response, self.srv_type.Response.__name__)
            response = self.srv_type.Response()
        super().send_response(response, header)

    def cancel_pending(self) -> None:
        """Cancel handlers still running (the node is being destroyed)."""
        for task in list(self._tasks):
            task.cancel()
