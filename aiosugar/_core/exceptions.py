"""The classes of aiosugar's errors (importable, and their tree drawn, in :mod:`aiosugar.errors`)."""

from __future__ import annotations


class AiosugarError(Exception):
    """Base class of every error aiosugar raises on purpose."""


class EngineStoppedError(AiosugarError, RuntimeError):
    """The engine is not running (``wait_for`` outside ``async with``, or it stopped meanwhile)."""


class MissingTriggerData(AiosugarError, LookupError):
    """A dynamic argument's topic had no valid message in the trigger's data."""


class ConfigError(AiosugarError, ValueError, TypeError):
    """A configuration value refused: of another type than its field's, outside a ``Literal``, an
    unknown key, or refused by an attrs validator. The message names every wrong value by its
    key path (``limits.speed: expected float, got 'fast'``), and ``errors`` holds them as
    ``(key path, reason)`` pairs; both ``except ValueError`` and ``except TypeError`` catch it."""

    def __init__(self, message: str, errors: list[tuple[str, str]] | None = None) -> None:
        super().__init__(message)
        self.errors = errors if errors is not None else [("", message)]


class ComponentStateError(AiosugarError, RuntimeError):
    """A component method was called in a lifecycle state it does not run in."""


class RemoteActionError(AiosugarError, RuntimeError):
    """An action that failed in another process, whatever the channel it came back on (the
    ``execute_method`` service, the control pipe, a run report): ``kind`` is the exception's type
    name there (or what went wrong on the way back, such as ``ExecuteMethodError`` for a refused
    request), the message says what and where."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(f"{kind}: {message}" if message else kind)
        self.kind = kind


class ResultNotSendableError(RemoteActionError, TypeError):
    """A component's action returned a value that cannot cross a process (see the results rule
    of ``aiosugar._component.results``): raised, or made the run's outcome, in every placement,
    in the launcher's process as in a component process, so a recipe fails the same way
    wherever the component runs."""


class ProcessExitedError(AiosugarError, RuntimeError):
    """A component's process ended while the launcher still needed it."""


class BringupError(AiosugarError, RuntimeError):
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
