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


class BringupError(RuntimeError):
    """The launcher could not bring the system up (what ``async with launcher`` raises then, once
    everything it started is shut down again): ``components`` names those that failed, and the
    message says, in one line, which and why (the full cause is the ``__cause__``)."""

    def __init__(self, components: tuple[str, ...], reason: str) -> None:
        names = ", ".join(f"'{name}'" for name in components)
        label = "component" if len(components) == 1 else "components"
        super().__init__(f"bringup failed: {label} {names}: {reason}")
        self.components = components
        self.reason = reason


class NameConflictError(BringupError):
    """Nodes of the names a launcher would create already run in its ROS domain (``names``: their
    fully qualified names): two systems with the same names answer for each other."""

    def __init__(self, message: str, names: list[str]) -> None:
        RuntimeError.__init__(self, message)
        self.components = tuple(names)
        self.reason = message
        self.names = names
