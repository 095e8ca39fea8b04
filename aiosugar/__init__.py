"""aiosugar: asyncio-native event-driven orchestration for ROS 2."""

from __future__ import annotations

from . import actions, ros
from .action import Action, MissingTriggerData
from .component import BaseComponent
from .conditions import Condition, MsgPath, SilentFor
from .config import ComponentConfig
from .decorators import component_action, component_fallback
from .engine import EventEngine
from .errors import EngineStoppedError, ProcessExitedError, RemoteActionError
from .events import Event
from .fallbacks import ComponentFallbacks, Fallback
from .launcher import Launcher
from .monitor import Monitor
from .outcomes import ActionOutcome, EventRun, EventStats, Trigger
from .ros import Bridge
from .topics import Topic

__all__ = [
    "Action",
    "ActionOutcome",
    "BaseComponent",
    "Bridge",
    "ComponentConfig",
    "ComponentFallbacks",
    "Condition",
    "EngineStoppedError",
    "Event",
    "EventEngine",
    "EventRun",
    "EventStats",
    "Fallback",
    "Launcher",
    "MissingTriggerData",
    "Monitor",
    "MsgPath",
    "ProcessExitedError",
    "RemoteActionError",
    "SilentFor",
    "Topic",
    "Trigger",
    "actions",
    "component_action",
    "component_fallback",
    "ros",
]
__version__ = "0.1.0"
