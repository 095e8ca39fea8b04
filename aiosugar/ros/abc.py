"""The bridge interface: what the rest of aiosugar may ask of ROS, on the loop.

Everything here is called from the process's asyncio loop and returns loop-side objects. One
backend implements it today (``_jazzy``: an rclpy executor thread handing work to the loop); a
future rclpy ``AsyncNode`` backend can replace it without touching callers.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import AsyncIterator, Awaitable, Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

from .._core.log import LOG_LEVELS
from .._core.resources import AsyncResource

#: A message handler run on the loop: ``def`` (called inline) or ``async def`` (awaited in order).
MessageHandler = Callable[[Any], Awaitable[None] | None]
#: A service handler run on the loop: takes the request, returns the response (``def`` or ``async def``).
ServiceHandler = Callable[[Any], Awaitable[Any] | Any]
#: A QoS profile or a history depth, as rclpy accepts.
QoS = Any


class Subscription(ABC):
    """Messages of one topic, delivered on the loop (async iterator unless a handler was given)."""

    topic: str
    #: messages dropped because the loop-side buffer of an unread iterator was full
    dropped: int

    @abstractmethod
    def __aiter__(self) -> AsyncIterator[Any]: ...

    @abstractmethod
    async def __anext__(self) -> Any: ...

    @abstractmethod
    def close(self) -> None:
        """Stop delivery and destroy the ROS subscription."""


class GoalHandle(ABC):
    """An accepted action goal: result, feedback and cancellation are awaitable."""

    action: str
    #: last known ``action_msgs/msg/GoalStatus`` code
    status: int

    @abstractmethod
    async def result(self) -> Any:
        """The result message; raises ``GoalFailedError`` if aborted or canceled, and
        ``GoalLostError`` once the server that accepted the goal has left the ROS graph (its
        result cannot come). A goal on a live server is waited for without a deadline.

        Cancelling the task that awaits this cancels the goal on the server.
        """

    @abstractmethod
    def feedback(self) -> AsyncIterator[Any]:
        """Feedback messages until the goal ends."""

    @abstractmethod
    async def cancel(self, *, timeout: float | None = 5.0) -> bool:
        """Ask the server to cancel; True when it accepted the request."""


class Timer(ABC):
    """A periodic callback running as a loop task."""

    period: float

    @abstractmethod
    def cancel(self) -> None:
        """Stop now, cancelling a callback in progress."""

    @abstractmethod
    def stop(self) -> None:
        """No further ticks; a callback in progress finishes first."""

    @abstractmethod
    def retime(self, period: float) -> None:
        """Tick every ``period`` s from now on (a callback in progress finishes first)."""


class Publisher(Protocol):
    """A publisher made by ``RosNode.publisher``."""

    def publish(self, msg: Any) -> None:
        """Send ``msg`` (of the publisher's type); never blocks the loop."""

    def get_subscription_count(self) -> int:
        """How many subscriptions are matched with this publisher now (a message published
        before a subscription is matched does not reach it)."""


@dataclass(frozen=True)
class Endpoint:
    """A publisher or a subscription of a topic, as the ROS graph shows it: the fully qualified
    name of its ``node``, its message ``type`` (``pkg/msg/Name``) and its QoS: ``reliable``
    (False: best effort) and ``transient_local`` (False: volatile)."""

    node: str
    type: str
    reliable: bool
    transient_local: bool


class ServiceClient(Protocol):
    """A service client made by ``RosNode.client``: pass it to ``RosNode.call``."""

    def service_is_ready(self) -> bool:
        """Whether a server of its service is discovered now."""


class ServiceServer(Protocol):
    """A service made by ``RosNode.serve``: pass it to ``RosNode.unserve``."""

    @property
    def srv_name(self) -> str: ...


class ActionClient(Protocol):
    """An action client made by ``RosNode.action_client``: pass it to ``RosNode.send_goal``."""

    def server_is_ready(self) -> bool:
        """Whether a server of its action is discovered now."""


class ActionServer(Protocol):
    """An action server made by ``RosNode.action_server``."""

    async def aclose(self) -> None:
        """Stop taking goals, cancel the running ones and destroy the server."""

    async def close(self) -> None:
        """Alias of ``aclose`` (the name the README documents)."""


class LifecycleState(Protocol):
    """A lifecycle state: ``label`` (``unconfigured``, ``inactive``, ``active``, ``finalized``,
    or a transition state such as ``activating``) and its ``lifecycle_msgs/State`` id."""

    @property
    def label(self) -> str: ...

    @property
    def state_id(self) -> int: ...


#: ``set_log_level`` names, lowest first (rclpy's ``LoggingSeverity`` names, lower case)
LOG_LEVEL_NAMES = tuple(LOG_LEVELS)


class Parameters(ABC):
    """A node's ROS parameters, with plain Python values (bool, int, float, str and lists of them).

    The standard parameter services of the node (``list/get/set_parameters``) answer on the
    bridge's executor thread: the hooks given to ``on_set`` run there, not on the loop, and must
    not touch loop state. Not guaranteed: the order of hooks registered by two callers.
    """

    @abstractmethod
    def declare(self, name: str, value: Any) -> None:
        """Declare ``name`` with ``value``; its type may change on later sets (dynamic typing).
        ``ValueError`` if it is declared already or the name or value is invalid."""

    @abstractmethod
    def get(self, name: str) -> Any:
        """The value of a declared parameter; ``KeyError`` if it is not declared."""

    @abstractmethod
    def set(self, values: Mapping[str, Any]) -> None:
        """Set declared parameters at once, through the hooks of ``on_set`` (which see the
        set as any other); ``ValueError`` with the reason if it is refused."""

    @abstractmethod
    def on_set(self, *, normalise: Callable[[dict[str, Any]], dict[str, Any]],
               check: Callable[[dict[str, Any]], str | None],
               stored: Callable[[dict[str, Any]], None]) -> None:
        """Hooks for every set, by any caller, in this order: ``normalise`` returns the values to
        store instead of those requested; ``check`` returns None to accept them or the reason to
        refuse (the request is answered with it); ``stored`` sees what was stored, before the
        request is answered."""


class RosNode(ABC):
    """A ROS node whose entities deliver to the loop."""

    name: str
    namespace: str

    @property
    @abstractmethod
    def fully_qualified_name(self) -> str: ...

    @abstractmethod
    def subscribe(self, topic: str, msg_type: Any, qos: QoS = 10, *,
                  handler: MessageHandler | None = None, buffer: int = 1000) -> Subscription: ...

    @abstractmethod
    def publisher(self, topic: str, msg_type: Any, qos: QoS = 10) -> Publisher:
        """A publisher whose ``publish(msg)`` may be called from the loop (it does not block)."""

    @abstractmethod
    async def acknowledged(self, publisher: Publisher, timeout: float) -> bool:
        """Whether every message ``publisher`` sent is acknowledged by the subscriptions matched
        with it, waited for up to ``timeout`` s on the loop (True at once for a best-effort
        publisher); what a process that publishes and then exits awaits before it goes."""

    @abstractmethod
    def unpublish(self, publisher: Publisher) -> None:
        """Destroy a publisher made by ``publisher`` (publishing on it afterwards raises)."""

    @abstractmethod
    def client(self, srv_type: Any, name: str, qos: QoS | None = None) -> ServiceClient: ...

    @abstractmethod
    async def call(self, client: ServiceClient, request: Any, *, timeout: float | None = 5.0) -> Any:
        """Send ``request`` and await the response; the deadline covers finding the server too.
        ``ServerLostError`` once every server that got the request has left the ROS graph."""

    @abstractmethod
    def serve(self, srv_type: Any, name: str, handler: ServiceHandler,
              qos: QoS | None = None) -> ServiceServer:
        """Answer a service on the loop; the response is sent when the handler returns."""

    @abstractmethod
    def unserve(self, service: ServiceServer) -> None:
        """Stop answering a service made by ``serve`` (handlers still running are cancelled)."""

    @abstractmethod
    def action_client(self, action_type: Any, name: str) -> ActionClient: ...

    @abstractmethod
    def action_server(self, action_type: Any, name: str, execute: Callable[[Any], Any]) -> ActionServer:
        """Serve an action whose goals run ``execute(goal_handle)`` on the loop; ``await
        server.aclose()`` ends it."""

    @abstractmethod
    async def send_goal(self, client: ActionClient, goal: Any, *, timeout: float | None = 5.0) -> GoalHandle:
        """Send ``goal``; returns once accepted, raises ``GoalRejectedError`` if refused."""

    @abstractmethod
    def timer(self, period: float, callback: Callable[[], Awaitable[None] | None]) -> Timer: ...

    @abstractmethod
    def node_names(self) -> list[str]:
        """Fully qualified names of the nodes in the ROS graph as this process has discovered it
        so far (its own included; a name once per node that bears it). Discovery takes time: a
        node of another process may not be listed yet."""

    @abstractmethod
    def topic_names_and_types(self) -> list[tuple[str, list[str]]]:
        """Every topic of the ROS graph as this process has discovered it so far, by name, with
        the message types (``pkg/msg/Name``) its endpoints use (more than one when they
        disagree); hidden topics included."""

    @abstractmethod
    def service_names_and_types(self, node: str | None = None) -> list[tuple[str, list[str]]]:
        """Every service discovered so far (``node``: only those the node of that fully
        qualified name serves), by name, with its types (``pkg/srv/Name``)."""

    @abstractmethod
    def publishers_of(self, topic: str) -> list[Endpoint]:
        """The publishers of the fully qualified ``topic`` discovered so far (none when the
        graph knows no such topic)."""

    @abstractmethod
    def subscribers_of(self, topic: str) -> list[Endpoint]:
        """The subscriptions of the fully qualified ``topic`` discovered so far."""

    @abstractmethod
    async def node_answers(self, fully_qualified_name: str, timeout: float, *,
                           discover: bool = False) -> bool | None:
        """Whether a node of that name answers a request on its parameter services within
        ``timeout`` s: True; False when none answered (a process that ended without leaving the
        graph is listed until its discovery lease ends); None when none is known to serve them
        (at once; with ``discover``, after waiting ``timeout`` s for one to be discovered)."""

    @property
    @abstractmethod
    def parameters(self) -> Parameters:
        """This node's ROS parameters."""

    @abstractmethod
    def set_log_level(self, level: str) -> None:
        """Set this node's ROS logger level (one of ``LOG_LEVEL_NAMES``, any case); ``ValueError``
        for another name."""

    @abstractmethod
    def stamp(self) -> Any:
        """The current time of this node's clock as a ``builtin_interfaces/Time`` message."""

    @abstractmethod
    def close(self) -> None:
        """Destroy the node and its entities (sync: nothing to await); its subscriptions end and
        handlers still running are cancelled."""

    def destroy(self) -> None:
        """Alias of ``close`` (the name the README documents)."""
        self.close()


class LifecycleNode(RosNode):
    """A managed (lifecycle) node whose transitions run on the loop.

    Transitions are serialised; each runs the owner's hook for it and ends in the state the hook's
    result selects. The standard ``change_state`` service drives the same machine.
    """

    #: called on the loop with the state's label when a transition starts (its transition state)
    #: and when it ends (the new primary state)
    state_listeners: list[Callable[[str], None]]

    @property
    @abstractmethod
    def state(self) -> LifecycleState:
        """The current state."""

    @abstractmethod
    async def change_state(self, transition: int | str) -> bool:
        """Run one transition (by id or label); False when it is not valid now or its hook fails."""

    async def configure(self) -> bool:
        return await self.change_state("configure")

    async def activate(self) -> bool:
        return await self.change_state("activate")

    async def deactivate(self) -> bool:
        return await self.change_state("deactivate")

    async def cleanup(self) -> bool:
        return await self.change_state("cleanup")

    async def shutdown(self) -> bool:
        return await self.change_state("shutdown")


class RosBridge(AsyncResource):
    """One per process: owns the ROS context and the executor thread, hands work to the loop."""

    @abstractmethod
    async def start(self) -> None:
        """Init ROS and start delivering to the running loop."""

    @abstractmethod
    async def aclose(self) -> None:
        """Stop the executor thread, destroy every node, shut the context down."""

    @abstractmethod
    def create_node(self, name: str, namespace: str = "") -> RosNode: ...

    @abstractmethod
    def create_lifecycle_node(self, name: str, namespace: str = "", hooks: Any = None) -> LifecycleNode:
        """A lifecycle node; ``hooks`` has the transition hooks (``on_configure``, ``on_activate``,
        ``on_deactivate``, ``on_cleanup``, ``on_shutdown``, ``on_error``; ``def`` or ``async def``)."""
