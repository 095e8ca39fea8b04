"""What a component process receives from the launcher, and how it travels (not through argv).

A spec is two frames on the child's stdin, each an 8-byte big-endian length and a payload: a JSON
header (the launcher's ``sys.path``, how to import its ``__main__`` and, for a respawn, the
configuration state its predecessor last reported) and a pickle of the ``ProcessSpec``. The
pickle carries the component as its class (by import path), its constructor arguments and what
was set on it since (see ``BaseComponent.__reduce__``); the component's bound methods in the
routed actions resolve to the instance constructed in the child. A class defined in the recipe
file works: the child imports that file as ``__mp_main__`` (guarded by ``if __name__ ==
"__main__"``, as with ``multiprocessing``) and makes it its ``__main__`` before unpickling. So
does a class of a module loaded from a file under a name that cannot be imported (``aiosugar
run recipe.py`` loads the recipe as ``__aiosugar_recipe__``): once ``add_file_module`` names it,
each spec that refers to it has the child load that file under the same name first (not as
``__main__``: its ``if __name__ == "__main__":`` block does not run there either).
"""

from __future__ import annotations

import base64
import binascii
import importlib.util
import json
import os
import pickle
import runpy
import sys
import types
from dataclasses import dataclass
from typing import Any

from aiosugar._engine.action import Action
from aiosugar._engine.events import Event

_LENGTH_BYTES = 8
#: modules loaded from a file under a name that cannot be imported: name → the file's path
_file_modules: dict[str, str] = {}
#: a header or spec larger than this is refused (a corrupt length, not a recipe)
_MAX_FRAME = 1 << 30


@dataclass
class ProcessSpec:
    """Everything a child needs to run one component."""

    component: Any
    #: events routed to the component, with the actions it runs for each (bridge events included)
    routed: list[tuple[Event, list[Action]]]
    namespace: str = ""
    #: ``debug`` / ``info`` / ``warn`` / ``error`` / ``fatal``, or None for the defaults
    log_level: str | None = None
    #: the component's current configuration (``config_state``) when it differs from the one it
    #: was declared with: a respawn carries the configuration its predecessor last reported
    config: str | None = None
    #: the executor kind of the child's bridge (see ``aiosugar.ros.executors``)
    executor: str = "waitset"
    #: the level and format aiosugar logs with in the launcher's process (``_core.logs``)
    logging_level: int = 20
    log_format: str | None = None


def add_file_module(name: str, path: str) -> None:
    """Component processes load the file ``path`` as module ``name`` (before unpickling a spec
    that names it): for a module this process loaded from that file under a name that
    ``import`` does not find, such as a recipe loaded by the command line."""
    _file_modules[name] = os.path.abspath(path)


def file_modules() -> tuple[str, ...]:
    """The names given to ``add_file_module``."""
    return tuple(_file_modules)


def _files_named(payload: bytes) -> dict[str, str]:
    return {name: path for name, path in _file_modules.items() if name.encode() in payload}


def config_state(component: Any) -> str:
    """``component``'s configuration, config file and the unknown keys of config files it warned
    about, as the text a respawned process restores (a pickle, base64: it travels in a JSON
    control line and back in the next spec). A config that cannot be pickled raises ``ValueError``."""
    warned = getattr(component, "_config_warnings", set())
    try:
        payload = pickle.dumps((component.config, component.config_file, warned),
                               protocol=pickle.HIGHEST_PROTOCOL)
    except (pickle.PicklingError, TypeError, AttributeError) as exc:
        raise ValueError(f"the config of component '{component.node_name}' cannot be sent: {exc}") from exc
    return base64.b64encode(payload).decode("ascii")


def restore_config(component: Any, state: str) -> None:
    """Give ``component`` the configuration ``state`` (from ``config_state``) holds; ``ValueError``
    when it is not such a state."""
    try:
        config, config_file, warned = pickle.loads(base64.b64decode(state, validate=True))
    except (binascii.Error, pickle.UnpicklingError, EOFError, ValueError, TypeError) as exc:
        raise ValueError(f"not a component configuration state: {exc}") from exc
    component.config, component.config_file = config, config_file
    if hasattr(component, "_config_warnings"):  # each unknown key is warned about once
        component._config_warnings |= warned


def encode(spec: ProcessSpec) -> bytes:
    """The frames to write to the child's stdin; ``ValueError`` naming what cannot be sent."""
    try:
        payload = pickle.dumps(spec, protocol=pickle.HIGHEST_PROTOCOL)
    except (pickle.PicklingError, TypeError, AttributeError) as exc:
        check_serialisable(spec)  # names the culprit; only when the whole spec does not pickle
        raise ValueError(f"the spec of component '{getattr(spec.component, 'node_name', spec.component)}' "
                         f"cannot be sent to its process: {exc}") from exc
    # a config state reported by a child names the recipe's classes by its ``__mp_main__``
    needs_main = b"__main__" in payload or (spec.config is not None and b"__mp_main__" in
                                            base64.b64decode(spec.config))
    header = {"sys_path": list(sys.path), "main": _main_reference() if needs_main else {},
              "files": _files_named(payload)}
    return _frame(json.dumps(header).encode()) + _frame(payload)


def with_config(encoded: bytes, config: str) -> bytes:
    """The spec ``encoded`` (from ``encode``) carrying configuration state ``config`` instead of
    its own: the same component frame, byte for byte (a respawn runs the component as it was
    first sent), and the state in the header."""
    length = int.from_bytes(encoded[:_LENGTH_BYTES], "big")
    header = json.loads(encoded[_LENGTH_BYTES:_LENGTH_BYTES + length])
    header["config"] = config
    state = base64.b64decode(config)
    if not header["main"] and b"__mp_main__" in state:
        header["main"] = _main_reference()  # the state names the recipe's classes
    header["files"] = {**header.get("files", {}), **_files_named(state)}
    return _frame(json.dumps(header).encode()) + encoded[_LENGTH_BYTES + length:]


def check_serialisable(spec: ProcessSpec) -> None:
    """Refuse, with the culprit named, a spec whose component or actions cannot be pickled."""
    name = getattr(spec.component, "node_name", spec.component)
    if problem := _unpicklable(spec.component):
        raise ValueError(f"component '{name}' cannot be sent to its process: its constructor arguments, "
                         f"config or added events are not serialisable ({problem})")
    for event, actions in spec.routed:
        for action in actions:
            for value in (*action.args, *action.kwargs.values()):
                if problem := _unpicklable(value):
                    raise ValueError(f"event '{event.name}': action '{action.name}' runs in the process of "
                                     f"component '{name}', but its argument {value!r} is not serialisable "
                                     f"({problem})")


def _unpicklable(value: Any) -> str:
    """Why ``value`` cannot be pickled ("" when it can)."""
    try:
        pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
    except (pickle.PicklingError, TypeError, AttributeError) as exc:
        return str(exc)
    return ""


def _frame(payload: bytes) -> bytes:
    return len(payload).to_bytes(_LENGTH_BYTES, "big") + payload


def _main_reference() -> dict[str, str]:
    """How the child imports the launcher's ``__main__`` (where recipe classes may live)."""
    main = sys.modules.get("__main__")
    module_spec = getattr(main, "__spec__", None)
    if module_spec is not None and module_spec.name != "__main__":
        # ``python -m package``: a package's __main__ is rarely guarded; multiprocessing skips it too
        return {} if module_spec.name.endswith(".__main__") else {"module": module_spec.name}
    path = getattr(main, "__file__", None)
    return {"path": os.path.abspath(path)} if path else {}


def read(fd: int) -> ProcessSpec:
    """Read a spec from ``fd`` (the child's stdin), importing what it needs first."""
    header = json.loads(_read_frame(fd))
    sys.path[:] = header["sys_path"]
    main = header["main"]
    if main:
        _import_main(main)
    for name, path in header.get("files", {}).items():
        _load_file_module(name, path)
    spec = pickle.loads(_read_frame(fd))
    if not isinstance(spec, ProcessSpec):
        raise ValueError(f"expected a ProcessSpec on stdin, got {type(spec).__name__}")
    if header.get("config") is not None:  # a respawn's (``with_config``)
        spec.config = header["config"]
    return spec


_importing_main = False


def importing_main() -> bool:
    """True while a component process imports the launcher's ``__main__`` (which must not launch)."""
    return _importing_main


def _import_main(main: dict[str, str]) -> None:
    global _importing_main
    _importing_main = True
    try:
        if "module" in main:
            namespace = runpy.run_module(main["module"], run_name="__mp_main__", alter_sys=False)
        else:
            namespace = runpy.run_path(main["path"], run_name="__mp_main__")
    finally:
        _importing_main = False
    module = types.ModuleType("__mp_main__")
    module.__dict__.update(namespace)
    sys.modules["__main__"] = sys.modules["__mp_main__"] = module


def _load_file_module(name: str, path: str) -> None:
    """Load ``path`` as module ``name`` (once: a module of that name already here is kept);
    what it raises is raised (the child reports it and exits)."""
    global _importing_main
    if name in sys.modules:
        return
    module_spec = importlib.util.spec_from_file_location(name, path)
    if module_spec is None or module_spec.loader is None:
        raise ImportError(f"cannot load {path} as module {name}", name=name, path=path)
    module = importlib.util.module_from_spec(module_spec)
    sys.modules[name] = module
    _importing_main = True
    try:
        module_spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(name, None)
        raise
    finally:
        _importing_main = False
    _file_modules[name] = path


def _read_frame(fd: int) -> bytes:
    length = int.from_bytes(_read_exact(fd, _LENGTH_BYTES), "big")
    if length > _MAX_FRAME:
        raise ValueError(f"spec frame of {length} bytes refused (corrupt stream?)")
    return _read_exact(fd, length)


def _read_exact(fd: int, size: int) -> bytes:
    chunks: list[bytes] = []
    while size:
        chunk = os.read(fd, min(size, 1 << 20))
        if not chunk:
            raise EOFError("stdin closed before the whole spec arrived")
        chunks.append(chunk)
        size -= len(chunk)
    return b"".join(chunks)
