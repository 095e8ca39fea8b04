"""Errors a recipe can catch from the engine, the launcher and components in other processes.

Defined in :mod:`aiosugar._core.exceptions`, where the whole hierarchy is drawn.
"""

from ._core.exceptions import (
    BringupError,
    EngineStoppedError,
    NameConflictError,
    ProcessExitedError,
    RemoteActionError,
)

__all__ = [
    "BringupError",
    "EngineStoppedError",
    "NameConflictError",
    "ProcessExitedError",
    "RemoteActionError",
]
