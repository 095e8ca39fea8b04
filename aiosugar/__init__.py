"""aiosugar: asyncio-native event-driven orchestration for ROS 2."""

from __future__ import annotations

from . import actions, ros
from .action import Action, MissingTriggerData
from .conditions import Condition, MsgPath
from .engine import EngineStoppedError, EventEngine
from .events import Event
from .outcomes import ActionOutcome, EventRun, EventStats, Trigger
from .ros import Bridge
from .topics import Topic

__all__ = [
    "Action",
    "ActionOutcome",
    "Bridge",
    "Condition",
    "EngineStoppedError",
    "Event",
    "EventEngine",
    "EventRun",
    "EventStats",
    "MissingTriggerData",
    "MsgPath",
    "Topic",
    "Trigger",
    "actions",
    "ros",
]
__version__ = "0.1.0"
