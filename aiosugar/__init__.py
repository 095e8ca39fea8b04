"""aiosugar: asyncio-native event-driven orchestration for ROS 2.

The public names are imported on first use (PEP 562), so a component process, which needs the
component side only, does not load the launcher side (its Monitor, process supervision, routing):
less memory and a faster start per process.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from . import actions, ros
    from ._signals import run
    from .action import Action, MissingTriggerData
    from .component import BaseComponent
    from .conditions import Condition, MsgPath, SilentFor
    from .config import ComponentConfig
    from .decorators import component_action, component_fallback
    from .engine import EventEngine
    from .errors import (
        BringupError,
        EngineStoppedError,
        NameConflictError,
        ProcessExitedError,
        RemoteActionError,
    )
    from .events import Event
    from .fallbacks import ComponentFallbacks, Fallback
    from .launcher import Launcher
    from .monitor import Monitor
    from .outcomes import ActionOutcome, EventRun, EventStats, Trigger
    from .ros import Bridge
    from .topics import Topic

#: public name -> the module that defines it (relative to this package)
_EXPORTS = {
    "Action": ".action",
    "ActionOutcome": ".outcomes",
    "BaseComponent": ".component",
    "BringupError": ".errors",
    "Bridge": ".ros",
    "ComponentConfig": ".config",
    "ComponentFallbacks": ".fallbacks",
    "Condition": ".conditions",
    "EngineStoppedError": ".errors",
    "Event": ".events",
    "EventEngine": ".engine",
    "EventRun": ".outcomes",
    "EventStats": ".outcomes",
    "Fallback": ".fallbacks",
    "Launcher": ".launcher",
    "MissingTriggerData": ".action",
    "Monitor": ".monitor",
    "MsgPath": ".conditions",
    "NameConflictError": ".errors",
    "ProcessExitedError": ".errors",
    "RemoteActionError": ".errors",
    "SilentFor": ".conditions",
    "Topic": ".topics",
    "Trigger": ".outcomes",
    "component_action": ".decorators",
    "component_fallback": ".decorators",
    "run": "._signals",
}
#: public submodules
_SUBMODULES = ("actions", "ros")

__all__ = [
    "Action",
    "ActionOutcome",
    "BaseComponent",
    "Bridge",
    "BringupError",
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
    "NameConflictError",
    "ProcessExitedError",
    "RemoteActionError",
    "SilentFor",
    "Topic",
    "Trigger",
    "actions",
    "component_action",
    "component_fallback",
    "ros",
    "run",
]
__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name], __name__), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS, *_SUBMODULES])
