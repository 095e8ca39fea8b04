"""Exceptions raised by the ROS bridge at the caller, on the loop (the whole tree of aiosugar's
errors is drawn in :mod:`aiosugar.errors`)."""

from __future__ import annotations

from .._core.exceptions import AiosugarError


class BridgeError(AiosugarError):
    """Base class of every error the bridge raises."""


class BridgeClosedError(BridgeError, RuntimeError):
    """The bridge is not running (not started yet, or already closed)."""


class UnknownTypeError(BridgeError, ValueError):
    """A message, service or action type name that resolves to no installed interface."""


class TopicTypeError(BridgeError, TypeError):
    """A subscription or publisher of one message type on a topic that this process already has
    as another type (one process takes one type per topic): ``topic`` (resolved), ``ours`` and
    ``theirs`` (``pkg/msg/Name``) and the ``nodes`` of the other endpoints."""

    def __init__(self, message: str, topic: str, ours: str, theirs: list[str], nodes: list[str]) -> None:
        super().__init__(message)
        self.topic = topic
        self.ours = ours
        self.theirs = theirs
        self.nodes = nodes


class GraphTimeoutError(BridgeError, TimeoutError):
    """A state of the ROS graph that was waited for (``aiosugar.ros.graph``) did not come
    before the deadline."""


class ServiceUnavailableError(GraphTimeoutError):
    """No server answered for a service or action name before the deadline."""


class CallTimeoutError(BridgeError, TimeoutError):
    """A request was sent but its response did not arrive before the deadline."""


class ServerLostError(BridgeError):
    """Every server that had the request left the ROS graph before answering: the answer cannot
    come (its process died, or was replaced by one that never saw the request)."""


class GoalLostError(ServerLostError):
    """The action server that accepted the goal left the ROS graph before the goal ended: its
    result cannot come (a respawned server does not know the goal)."""


class GoalRejectedError(BridgeError):
    """The action server refused the goal."""


class GoalFailedError(BridgeError):
    """The goal ended without success (aborted or canceled); ``status`` and ``result`` say how."""

    def __init__(self, action: str, status: int, result: object) -> None:
        self.action = action
        self.status = status
        self.result = result
        super().__init__(f"goal on '{action}' ended with status {_STATUS_NAMES.get(status, status)}")


_STATUS_NAMES = {0: "UNKNOWN", 1: "ACCEPTED", 2: "EXECUTING", 3: "CANCELING", 4: "SUCCEEDED",
                 5: "CANCELED", 6: "ABORTED"}
