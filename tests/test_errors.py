"""One error hierarchy: every exception class aiosugar defines derives from AiosugarError and
imports from aiosugar.errors (or, for test support, aiosugar.testing); the tree in the module's
docstring names every class."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import aiosugar
import aiosugar.errors as errors
from aiosugar.testing import DomainLockError


def _defined_exceptions() -> set[type[BaseException]]:
    found = set()
    for info in pkgutil.walk_packages(aiosugar.__path__, "aiosugar."):
        module = importlib.import_module(info.name)
        for _, value in inspect.getmembers(module, inspect.isclass):
            # the command line's own exit signal (CliError) ends a command, never reaches a caller
            if (issubclass(value, BaseException) and value.__module__.startswith("aiosugar")
                    and not value.__module__.startswith("aiosugar._cli")):
                found.add(value)
    return found


def test_every_aiosugar_exception_is_in_the_hierarchy_and_exported() -> None:
    exported = {getattr(errors, name) for name in errors.__all__}
    for cls in _defined_exceptions():
        assert issubclass(cls, errors.AiosugarError), cls
        assert cls in exported or cls is DomainLockError, f"{cls.__qualname__} is not in aiosugar.errors"


def test_the_docstring_draws_every_class() -> None:
    for name in errors.__all__:
        assert name in (errors.__doc__ or ""), name


def test_built_in_bases_are_kept() -> None:
    assert issubclass(errors.CallTimeoutError, TimeoutError)
    assert issubclass(errors.ServiceUnavailableError, TimeoutError)
    assert issubclass(errors.UnknownTypeError, ValueError)
    assert issubclass(errors.MissingTriggerData, LookupError)
    for name in ("EngineStoppedError", "RemoteActionError", "ProcessExitedError", "BringupError",
                 "ComponentStateError", "BridgeClosedError"):
        assert issubclass(getattr(errors, name), RuntimeError), name
    assert issubclass(errors.NameConflictError, errors.BringupError)
    assert issubclass(errors.GoalLostError, errors.ServerLostError)


def test_the_same_classes_import_from_every_documented_place() -> None:
    assert aiosugar.MissingTriggerData is errors.MissingTriggerData
    assert aiosugar.ComponentStateError is errors.ComponentStateError
    assert aiosugar.ros.CallTimeoutError is errors.CallTimeoutError
    assert aiosugar.ros.BridgeError is errors.BridgeError
