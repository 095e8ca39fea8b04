"""aiosugar: asyncio-native event-driven orchestration for ROS 2.

The public names are imported on first use (PEP 562), so a component process, which needs the
component side only, does not load the launcher side (its Monitor, process supervision, routing):
less memory and a faster start per process.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # for type checkers: the same names as _EXPORTS (a test checks it)
    from aiosugar import actions as actions
    from aiosugar import errors as errors
    from aiosugar import ros as ros
    from aiosugar import routing as routing
    from aiosugar import testing as testing
    from aiosugar._component.component import BaseComponent as BaseComponent
    from aiosugar._component.config import ComponentConfig as ComponentConfig
    from aiosugar._component.decorators import component_action as component_action
    from aiosugar._component.decorators import component_fallback as component_fallback
    from aiosugar._component.fallbacks import ComponentFallbacks as ComponentFallbacks
    from aiosugar._component.fallbacks import Fallback as Fallback
    from aiosugar._component.introspection import ComponentHealth as ComponentHealth
    from aiosugar._component.introspection import ComponentSnapshot as ComponentSnapshot
    from aiosugar._core.logs import configure_logging as configure_logging
    from aiosugar._core.signals import run as run
    from aiosugar._engine.action import Action as Action
    from aiosugar._engine.conditions import Condition as Condition
    from aiosugar._engine.conditions import MsgPath as MsgPath
    from aiosugar._engine.conditions import SilentFor as SilentFor
    from aiosugar._engine.engine import EventEngine as EventEngine
    from aiosugar._engine.events import Event as Event
    from aiosugar._engine.outcomes import ActionOutcome as ActionOutcome
    from aiosugar._engine.outcomes import EventRun as EventRun
    from aiosugar._engine.outcomes import EventStats as EventStats
    from aiosugar._engine.outcomes import Trigger as Trigger
    from aiosugar._engine.topics import Topic as Topic
    from aiosugar._launch.launcher import Launcher as Launcher
    from aiosugar._launch.monitor import Monitor as Monitor
    from aiosugar.errors import AiosugarError as AiosugarError
    from aiosugar.errors import BringupError as BringupError
    from aiosugar.errors import ComponentStateError as ComponentStateError
    from aiosugar.errors import ConfigError as ConfigError
    from aiosugar.errors import EngineStoppedError as EngineStoppedError
    from aiosugar.errors import MissingTriggerData as MissingTriggerData
    from aiosugar.errors import NameConflictError as NameConflictError
    from aiosugar.errors import ProcessExitedError as ProcessExitedError
    from aiosugar.errors import RemoteActionError as RemoteActionError
    from aiosugar.errors import ResultNotSendableError as ResultNotSendableError
    from aiosugar.ros import Bridge as Bridge

#: public name -> the module that defines it (relative to this package)
_EXPORTS = {
    "Action": "._engine.action",
    "AiosugarError": ".errors",
    "ActionOutcome": "._engine.outcomes",
    "BaseComponent": "._component.component",
    "BringupError": ".errors",
    "Bridge": ".ros",
    "ComponentConfig": "._component.config",
    "ComponentHealth": "._component.introspection",
    "ComponentSnapshot": "._component.introspection",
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
    "ResultNotSendableError": ".errors",
    "SilentFor": "._engine.conditions",
    "Topic": "._engine.topics",
    "Trigger": "._engine.outcomes",
    "component_action": "._component.decorators",
    "component_fallback": "._component.decorators",
    "configure_logging": "._core.logs",
    "run": "._core.signals",
}
#: public submodules
_SUBMODULES = ("actions", "errors", "ros", "routing", "testing")

#: the public names: one list, the keys of ``_EXPORTS`` and the submodules (the imports above
#: are for type checkers only; tests/test_public_names.py checks that they name the same things)
__all__ = sorted([*_EXPORTS, *_SUBMODULES])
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
