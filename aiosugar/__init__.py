"""aiosugar: asyncio-native event-driven orchestration for ROS 2.

The public names are imported on first use (PEP 562), so a component process, which needs the
component side only, does not load the launcher side (its Monitor, process supervision, routing):
less memory and a faster start per process.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from aiosugar import actions, ros
    from aiosugar._component.component import BaseComponent
    from aiosugar._component.config import ComponentConfig
    from aiosugar._component.decorators import component_action, component_fallback
    from aiosugar._component.fallbacks import ComponentFallbacks, Fallback
    from aiosugar._core.signals import run
    from aiosugar._engine.action import Action
    from aiosugar._engine.conditions import Condition, MsgPath, SilentFor
    from aiosugar._engine.engine import EventEngine
    from aiosugar._engine.events import Event
    from aiosugar._engine.outcomes import ActionOutcome, EventRun, EventStats, Trigger
    from aiosugar._engine.topics import Topic
    from aiosugar._launch.launcher import Launcher
    from aiosugar._launch.monitor import Monitor
    from aiosugar.errors import (
        AiosugarError,
        BringupError,
        ComponentStateError,
        ConfigError,
        EngineStoppedError,
        MissingTriggerData,
        NameConflictError,
        ProcessExitedError,
        RemoteActionError,
    )
    from aiosugar.ros import Bridge

#: public name -> the module that defines it (relative to this package)
_EXPORTS = {
    "Action": "._engine.action",
    "AiosugarError": ".errors",
    "ActionOutcome": "._engine.outcomes",
    "BaseComponent": "._component.component",
    "BringupError": ".errors",
    "Bridge": ".ros",
    "ComponentConfig": "._component.config",
    "ComponentStateError": ".errors",
    "ConfigError": ".errors",
    "ComponentFallbacks": "._component.fallbacks",
    "Condition": "._engine.conditions",
    "EngineStoppedError": ".errors",
    "Event": "._engine.events",
    "EventEngine": "._engine.engine",
    "EventRun": "._engine.outcomes",
    "EventStats": "._engine.outcomes",
    "Fallback": "._component.fallbacks",
    "Launcher": "._launch.launcher",
    "MissingTriggerData": ".errors",
    "Monitor": "._launch.monitor",
    "MsgPath": "._engine.conditions",
    "NameConflictError": ".errors",
    "ProcessExitedError": ".errors",
    "RemoteActionError": ".errors",
    "SilentFor": "._engine.conditions",
    "Topic": "._engine.topics",
    "Trigger": "._engine.outcomes",
    "component_action": "._component.decorators",
    "component_fallback": "._component.decorators",
    "run": "._core.signals",
}
#: public submodules
_SUBMODULES = ("actions", "errors", "ros", "routing", "testing")

__all__ = [
    "Action",
    "ActionOutcome",
    "AiosugarError",
    "BaseComponent",
    "Bridge",
    "BringupError",
    "ComponentConfig",
    "ComponentFallbacks",
    "ComponentStateError",
    "Condition",
    "ConfigError",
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
