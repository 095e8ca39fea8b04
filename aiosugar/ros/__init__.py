"""The rclpy <-> asyncio bridge: ROS I/O on one executor thread, everything else on the loop.

``Bridge`` is today's backend (Jazzy: rclpy executor thread + batched hand-off); code should
depend on the interfaces in :mod:`aiosugar.ros.abc`.
"""

from __future__ import annotations

from pathlib import Path

from ._jazzy.bridge import JazzyBridge as Bridge
from ._jazzy.lifecycle import JazzyLifecycleNode as LifecycleNode
from ._jazzy.node import JazzyNode as Node
from .abc import GoalHandle, RosBridge, RosNode, Subscription, Timer
from .errors import (
    BridgeClosedError,
    BridgeError,
    CallTimeoutError,
    GoalFailedError,
    GoalLostError,
    GoalRejectedError,
    GraphTimeoutError,
    ServerLostError,
    ServiceUnavailableError,
    TopicTypeError,
    UnknownTypeError,
)
from .types import resolve_type, type_name

#: Fast DDS profile that cuts cross-process discovery from ~2.5 s worst case to ~0.4 s; point
#: ``FASTRTPS_DEFAULT_PROFILES_FILE`` at it before ROS starts.
FAST_DISCOVERY_PROFILE = Path(__file__).with_name("profiles") / "fast_discovery.xml"

__all__ = [
    "FAST_DISCOVERY_PROFILE",
    "Bridge",
    "BridgeClosedError",
    "BridgeError",
    "CallTimeoutError",
    "GoalFailedError",
    "GoalHandle",
    "GoalLostError",
    "GoalRejectedError",
    "GraphTimeoutError",
    "LifecycleNode",
    "Node",
    "RosBridge",
    "RosNode",
    "ServerLostError",
    "ServiceUnavailableError",
    "Subscription",
    "Timer",
    "TopicTypeError",
    "UnknownTypeError",
    "resolve_type",
    "type_name",
]
