"""Errors a recipe can catch from the engine, the launcher and components in other processes."""

from __future__ import annotations


class EngineStoppedError(RuntimeError):
    """The engine is not running (``wait_for`` outside ``async with``, or it stopped meanwhile)."""


class RemoteActionError(RuntimeError):
    """An action that failed in another process (``kind`` is the exception's type name there)."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(f"{kind}: {message}" if message else kind)
        self.kind = kind


class ProcessExitedError(RuntimeError):
    """A component's process ended while the launcher still needed it."""


class NameConflictError(RuntimeError):
    """Nodes of the names a launcher would create already run in its ROS domain (``names``: their
    fully qualified names): two systems with the same names answer for each other."""

    def __init__(self, message: str, names: list[str]) -> None:
        super().__init__(message)
        self.names = names
