"""How a command finds a recipe's launcher: ``RECIPE`` is ``path/to/recipe.py[:NAME]`` or
``package.module[:NAME]``.

- A file is loaded as a module named ``RECIPE_MODULE`` (not ``__main__``), so its
  ``if __name__ == "__main__":`` block does not run; its directory comes first on ``sys.path``,
  as with ``python recipe.py``; its component classes work in component processes too (each
  loads the file under the same name, see ``aiosugar._procs.spec``). A module is imported by
  name, the current directory on ``sys.path``, as with ``python -m``.
- ``NAME`` (default ``launcher``) is a module attribute: a ``Launcher``, or a function called
  without arguments (``def`` or ``async def``) that returns one.
- What the recipe prints while it loads goes to stderr, so that stdout carries only the
  command's output (its JSON, for instance).
- Loading declares; it starts nothing: no bridge, no rclpy context, no process. A recipe that
  starts its system at import (outside its ``__main__`` block) would run on; loading is given
  ``timeout`` seconds (``DEFAULT_LOAD_TIMEOUT_S``), after which it is interrupted and reported
  with where it was.

A file or module that is not there, a missing attribute (the module's Launchers named as close
matches) or an attribute that is not a launcher is a ``CliError`` of ``EXIT_USAGE``; a recipe that
raises while it loads (or its function while it builds the launcher) is one of ``EXIT_FAILURE``
carrying the recipe's traceback.
"""

from __future__ import annotations

import asyncio
import contextlib
import importlib
import importlib.util
import inspect
import os
import reprlib
import signal
import sys
import threading
import traceback
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

from aiosugar._cli.app import EXIT_FAILURE, EXIT_USAGE, CliError, close_matches

if TYPE_CHECKING:
    from aiosugar._launch.launcher import Launcher

#: the attribute of a recipe that holds its launcher, unless ``RECIPE`` names another
DEFAULT_ATTRIBUTE = "launcher"
#: the module name a recipe file is loaded under (anything but ``__main__``)
RECIPE_MODULE = "__aiosugar_recipe__"
#: seconds a recipe gets to load (import and build its launcher) unless told otherwise
DEFAULT_LOAD_TIMEOUT_S = 60.0


@dataclass(frozen=True)
class RecipeRef:
    """Where a launcher is: a file or a module, and the attribute that holds it."""

    source: str
    attribute: str
    is_file: bool

    def __str__(self) -> str:
        return f"{self.source}:{self.attribute}"


@dataclass(frozen=True)
class Recipe:
    """A loaded recipe: where it came from, its module and its launcher."""

    ref: RecipeRef
    module: ModuleType
    launcher: Launcher


def parse_recipe(text: str) -> RecipeRef:
    """``path.py``, ``path.py:NAME``, ``pkg.module`` or ``pkg.module:NAME`` as a ``RecipeRef``."""
    source, sep, attribute = text.rpartition(":")
    if not sep or not attribute.isidentifier():
        source, attribute = text, DEFAULT_ATTRIBUTE
    if not source:
        raise CliError(f"no recipe in '{text}': give a file (recipe.py[:NAME]) or a module "
                       "(package.module[:NAME])", EXIT_USAGE)
    is_file = source.endswith(".py") or os.sep in source or Path(source).is_file()
    if not is_file and not all(part.isidentifier() for part in source.split(".")):
        raise CliError(f"recipe '{source}' is neither a file nor a module name", EXIT_USAGE)
    return RecipeRef(source, attribute, is_file)


def load_recipe(text: str, timeout: float | None = DEFAULT_LOAD_TIMEOUT_S) -> Recipe:
    """The recipe ``text`` names, loaded within ``timeout`` seconds (None: no limit), with its
    launcher (see the module docstring)."""
    ref = parse_recipe(text)
    try:
        with _deadline(timeout):
            module = _load_file(ref) if ref.is_file else _import_module(ref)
            return Recipe(ref, module, _launcher_of(module, ref))
    except _LoadTimeout as error:
        where = "".join(["Traceback (most recent call last):\n", *_recipe_stack(error)])
        raise CliError(f"recipe '{ref.source}' did not load within {timeout:g} s (interrupted where the "
                       "traceback shows): does it start its system at import? Start it under "
                       "'if __name__ == \"__main__\":'", EXIT_FAILURE, where) from None


class _LoadTimeout(BaseException):
    """Raised in the main thread when a recipe takes longer than its load timeout (a
    ``BaseException``, so that the recipe's ``except Exception`` does not swallow it)."""


@contextlib.contextmanager
def _deadline(seconds: float | None) -> Iterator[None]:
    """``_LoadTimeout`` in the main thread after ``seconds`` (SIGALRM; nothing off the main thread)."""
    if seconds is None or threading.current_thread() is not threading.main_thread():
        yield
        return

    def expire(signum: int, frame: Any) -> None:
        raise _LoadTimeout()

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _load_file(ref: RecipeRef) -> ModuleType:
    path = Path(ref.source)
    if not path.exists():
        raise CliError(f"recipe file '{ref.source}' does not exist", EXIT_USAGE)
    if not path.is_file():
        raise CliError(f"recipe '{ref.source}' is not a file", EXIT_USAGE)
    module_spec = importlib.util.spec_from_file_location(RECIPE_MODULE, path)
    if module_spec is None or module_spec.loader is None:
        raise CliError(f"recipe file '{ref.source}' cannot be loaded as Python (a .py file?)", EXIT_USAGE)
    module = importlib.util.module_from_spec(module_spec)
    sys.modules[RECIPE_MODULE] = module  # dataclasses, pickle and typing look their module up there
    sys.path.insert(0, str(path.resolve().parent))
    try:
        with contextlib.redirect_stdout(sys.stderr):
            module_spec.loader.exec_module(module)
    except Exception as error:
        sys.modules.pop(RECIPE_MODULE, None)
        raise _failed(ref, "failed to import", error) from None
    except SystemExit as error:
        sys.modules.pop(RECIPE_MODULE, None)
        raise _failed(ref, f"exited while importing (code {error.code!r})", error) from None
    from aiosugar._procs import spec

    spec.add_file_module(RECIPE_MODULE, str(path))
    return module


def _import_module(ref: RecipeRef) -> ModuleType:
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
    try:
        with contextlib.redirect_stdout(sys.stderr):
            return importlib.import_module(ref.source)
    except ModuleNotFoundError as error:
        if error.name is not None and (ref.source == error.name or ref.source.startswith(f"{error.name}.")):
            raise CliError(f"recipe module '{ref.source}' does not exist (no module named '{error.name}')",
                           EXIT_USAGE) from None
        raise _failed(ref, "failed to import", error) from None
    except Exception as error:
        raise _failed(ref, "failed to import", error) from None
    except SystemExit as error:
        raise _failed(ref, f"exited while importing (code {error.code!r})", error) from None


def _launcher_of(module: ModuleType, ref: RecipeRef) -> Launcher:
    from aiosugar._launch.launcher import Launcher

    where = f"recipe '{ref.source}'"
    names = vars(module)
    launchers = [name for name, value in names.items() if isinstance(value, Launcher)]
    if ref.attribute not in names:
        # the close matches: its Launchers (the likeliest first), then its functions of a like name
        factories = [name for name, value in names.items() if inspect.isfunction(value)
                     and value.__module__ == module.__name__ and not name.startswith("_")]
        matches = list(dict.fromkeys([*close_matches(ref.attribute, launchers), *launchers,
                                      *close_matches(ref.attribute, factories)]))
        hint = (f" (close matches: {', '.join(matches)})" if matches
                else " (it defines no Launcher at module level)")
        raise CliError(f"{where} has no '{ref.attribute}'{hint}", EXIT_USAGE)
    value = names[ref.attribute]
    if isinstance(value, Launcher):
        return value
    if not callable(value):
        raise CliError(f"{where}: '{ref.attribute}' ({type(value).__name__}) is not a Launcher nor a "
                       "function that returns one", EXIT_USAGE)
    _check_no_arguments(value, where, ref.attribute)
    try:
        with contextlib.redirect_stdout(sys.stderr):
            built = value()
            if inspect.isawaitable(built):
                built = asyncio.run(_awaited(built))
    except Exception as error:
        raise _failed(ref, f"'{ref.attribute}()' raised", error) from None
    if not isinstance(built, Launcher):
        raise CliError(f"{where}: '{ref.attribute}()' returned {reprlib.repr(built)} "
                       f"({type(built).__name__}), not a Launcher", EXIT_USAGE)
    return built


async def _awaited(awaitable: Any) -> Any:
    return await awaitable


def _check_no_arguments(fn: Any, where: str, attribute: str) -> None:
    try:
        signature = inspect.signature(fn)
    except (TypeError, ValueError):
        return
    required = [p.name for p in signature.parameters.values()
                if p.default is p.empty and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
    if required:
        raise CliError(f"{where}: '{attribute}' is called without arguments to build the launcher, but "
                       f"it requires {', '.join(required)}", EXIT_USAGE)


def _failed(ref: RecipeRef, what: str, error: BaseException) -> CliError:
    """The ``EXIT_FAILURE`` error of a recipe that raised, with its traceback in the recipe's frames."""
    lines = traceback.format_exception_only(type(error), error)
    stack = _recipe_stack(error)
    detail = "".join([*(["Traceback (most recent call last):\n", *stack] if stack else []), *lines])
    return CliError(f"recipe '{ref.source}' {what}: {type(error).__name__}: {error}", EXIT_FAILURE, detail)


def _recipe_stack(error: BaseException) -> list[str]:
    """The frames of ``error``'s traceback, formatted, without those of this module and of the
    import machinery (what is left is the recipe's code and what it called)."""
    frames = [frame for frame in traceback.extract_tb(error.__traceback__)
              if frame.filename != __file__ and not frame.filename.startswith("<frozen importlib")]
    return traceback.StackSummary.from_list(frames).format()
