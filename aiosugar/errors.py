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
