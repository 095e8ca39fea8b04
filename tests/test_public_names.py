"""The public names: one list per public module, checked against the imports and the manual.

For each public module, every name it exports (its ``__all__``) imports from it, starts with no
underscore, and is named on some page of the API reference (``docs/reference/``). Modules that
define public names but no ``__all__`` are held to the names they define. ``DOCUMENTED`` lists
every name the documentation has promised at a given path: those are a contract and must keep
importing from there, wherever their code moves. No ROS is started (importing rclpy is enough).
The check of ``__all__`` against what a module defines follows anyio's ``test_all_attributes``.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import logging
import re
from pathlib import Path
from types import ModuleType

import pytest

REFERENCE = Path(__file__).resolve().parent.parent / "docs" / "reference"

PUBLIC_MODULES = (
    "aiosugar",
    "aiosugar.actions",
    "aiosugar.errors",
    "aiosugar.routing",
    "aiosugar.testing",
    "aiosugar.ros",
    "aiosugar.ros.abc",
    "aiosugar.ros.domain",
    "aiosugar.ros.errors",
    "aiosugar.ros.executors",
    "aiosugar.ros.timers",
    "aiosugar.ros.types",
)

#: Every name the README documented, at the path it documented (before the manual moved to docs/),
#: and the members of its classes that it described. A contract: each must keep importing.
DOCUMENTED = (
    # the bridge: aiosugar.ros
    "aiosugar.ros.Bridge",
    "aiosugar.ros.Bridge.start",
    "aiosugar.ros.Bridge.aclose",
    "aiosugar.ros.Bridge.executor",
    "aiosugar.ros.Bridge.create_node",
    "aiosugar.ros.Bridge.create_lifecycle_node",
    "aiosugar.ros.Node",
    "aiosugar.ros.Node.subscribe",
    "aiosugar.ros.Node.publisher",
    "aiosugar.ros.Node.client",
    "aiosugar.ros.Node.call",
    "aiosugar.ros.Node.serve",
    "aiosugar.ros.Node.unserve",
    "aiosugar.ros.Node.action_server",
    "aiosugar.ros.Node.action_client",
    "aiosugar.ros.Node.send_goal",
    "aiosugar.ros.Node.timer",
    "aiosugar.ros.Node.fully_qualified_name",
    "aiosugar.ros.Node.destroy",
    "aiosugar.ros.LifecycleNode",
    "aiosugar.ros.LifecycleNode.configure",
    "aiosugar.ros.LifecycleNode.activate",
    "aiosugar.ros.LifecycleNode.deactivate",
    "aiosugar.ros.LifecycleNode.cleanup",
    "aiosugar.ros.LifecycleNode.shutdown",
    "aiosugar.ros.LifecycleNode.change_state",
    "aiosugar.ros.LifecycleNode.state",
    "aiosugar.ros.resolve_type",
    "aiosugar.ros.type_name",
    "aiosugar.ros.types.SHORT_NAME_PACKAGES",
    "aiosugar.ros.BridgeError",
    "aiosugar.ros.BridgeClosedError",
    "aiosugar.ros.UnknownTypeError",
    "aiosugar.ros.ServiceUnavailableError",
    "aiosugar.ros.CallTimeoutError",
    "aiosugar.ros.ServerLostError",
    "aiosugar.ros.GoalLostError",
    "aiosugar.ros.GoalRejectedError",
    "aiosugar.ros.GoalFailedError",
    "aiosugar.ros.abc.RosBridge",
    "aiosugar.ros.abc.RosNode",
    "aiosugar.ros.abc.Subscription",
    "aiosugar.ros.abc.Subscription.close",
    "aiosugar.ros.abc.GoalHandle",
    "aiosugar.ros.abc.GoalHandle.result",
    "aiosugar.ros.abc.GoalHandle.feedback",
    "aiosugar.ros.abc.GoalHandle.cancel",
    "aiosugar.ros.abc.Timer",
    "aiosugar.ros.abc.Timer.cancel",
    "aiosugar.ros.abc.Timer.stop",
    "aiosugar.ros.FAST_DISCOVERY_PROFILE",
    "aiosugar.ros.domain.claim_domain",
    "aiosugar.ros.domain.isolated_ros_env",
    "aiosugar.ros.domain.DomainClaim",
    "aiosugar.ros.domain.DomainLockError",
    "aiosugar.ros.executors.EXECUTOR_KINDS",
    # the event engine: aiosugar
    "aiosugar.Bridge",
    "aiosugar.Topic",
    "aiosugar.Topic.key",
    "aiosugar.Topic.msg",
    "aiosugar.Topic.silent_for",
    "aiosugar.MsgPath",
    "aiosugar.SilentFor",
    "aiosugar.Condition",
    "aiosugar.Condition.to_json",
    "aiosugar.Condition.from_json",
    "aiosugar.Event",
    "aiosugar.Event.to_json",
    "aiosugar.Event.from_json",
    "aiosugar.Action",
    "aiosugar.MissingTriggerData",
    "aiosugar.EventEngine",
    "aiosugar.EventEngine.add",
    "aiosugar.EventEngine.feed",
    "aiosugar.EventEngine.runs",
    "aiosugar.EventEngine.wait_for",
    "aiosugar.EventEngine.execute",
    "aiosugar.EventEngine.stats",
    "aiosugar.EngineStoppedError",
    "aiosugar.EventRun",
    "aiosugar.Trigger",
    "aiosugar.ActionOutcome",
    "aiosugar.EventStats",
    # system actions: aiosugar.actions
    "aiosugar.actions",
    "aiosugar.actions.publish_message",
    "aiosugar.actions.send_srv_request",
    "aiosugar.actions.send_action_goal",
    "aiosugar.actions.log",
    "aiosugar.actions.trigger_service",
    "aiosugar.actions.trigger_action_server",
    "aiosugar.actions.update_parameter",
    "aiosugar.actions.update_parameters",
    "aiosugar.actions.reconfigure",
    "aiosugar.actions.SystemAction",
    "aiosugar.actions.SystemAction.on",
    "aiosugar.actions.LifecycleAction",
    "aiosugar.actions.start",
    "aiosugar.actions.stop",
    "aiosugar.actions.restart",
    "aiosugar.actions.shutdown",
    # routing: aiosugar.routing
    "aiosugar.routing.route",
    "aiosugar.routing.RoutingPlan",
    "aiosugar.routing.RoutingPlan.describe",
    "aiosugar.routing.Route",
    "aiosugar.routing.BridgeRoute",
    # components: aiosugar
    "aiosugar.BaseComponent",
    "aiosugar.BaseComponent.attach",
    "aiosugar.BaseComponent.add_event",
    "aiosugar.BaseComponent.start",
    "aiosugar.BaseComponent.stop",
    "aiosugar.BaseComponent.restart",
    "aiosugar.BaseComponent.set_param",
    "aiosugar.BaseComponent.set_params",
    "aiosugar.BaseComponent.reconfigure",
    "aiosugar.BaseComponent.safe_restart",
    "aiosugar.BaseComponent.wait_for",
    "aiosugar.BaseComponent.lifecycle_state",
    "aiosugar.BaseComponent.fallbacks_state",
    "aiosugar.BaseComponent.max_restart_wait",
    "aiosugar.BaseComponent.max_request_bytes",
    "aiosugar.BaseComponent.max_json_depth",
    "aiosugar.BaseComponent.custom_on_configure",
    "aiosugar.BaseComponent.custom_on_activate",
    "aiosugar.BaseComponent.custom_on_deactivate",
    "aiosugar.BaseComponent.main_service_callback",
    "aiosugar.BaseComponent.main_action_callback",
    "aiosugar.ComponentConfig",
    "aiosugar.ComponentConfig.from_file",
    "aiosugar.component_action",
    "aiosugar.component_fallback",
    "aiosugar.ComponentFallbacks",
    "aiosugar.Fallback",
    # the launch side: aiosugar
    "aiosugar.Launcher",
    "aiosugar.Launcher.add_pkg",
    "aiosugar.Launcher.on",
    "aiosugar.Launcher.routing",
    "aiosugar.Launcher.on_process_fail",
    "aiosugar.Launcher.wait_for",
    "aiosugar.Launcher.execute",
    "aiosugar.Launcher.bringup",
    "aiosugar.Launcher.request_shutdown",
    "aiosugar.Launcher.monitor",
    "aiosugar.Launcher.PROCESS_GIVEUP",
    "aiosugar.Monitor",
    "aiosugar.run",
    "aiosugar.BringupError",
    "aiosugar.NameConflictError",
    "aiosugar.ProcessExitedError",
    "aiosugar.RemoteActionError",
)


def _defined_names(module: ModuleType) -> list[str]:
    """The public names a module without ``__all__`` defines itself (not those it imports);
    module loggers are not API."""
    tree = ast.parse(inspect.getsource(module))
    names: list[str] = []
    for node in tree.body:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            names.append(node.name)
        elif isinstance(node, ast.Assign):
            names += [target.id for target in node.targets if isinstance(target, ast.Name)]
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.append(node.target.id)
    return [name for name in dict.fromkeys(names)
            if not name.startswith("_") and not isinstance(getattr(module, name, None), logging.Logger)]


def _exported(module_name: str) -> list[str]:
    module = importlib.import_module(module_name)
    exported = getattr(module, "__all__", None)
    return list(exported) if exported is not None else _defined_names(module)


def _reference_text() -> str:
    pages = sorted(REFERENCE.rglob("*.md"))
    assert pages, f"no reference pages under {REFERENCE}"
    return "\n".join(page.read_text(encoding="utf-8") for page in pages)


def _resolve(path: str) -> object:
    """The object at a dotted path: the longest importable module prefix, then attributes."""
    parts = path.split(".")
    for cut in range(len(parts), 0, -1):
        module_name = ".".join(parts[:cut])
        try:
            obj: object = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name is not None and module_name.startswith(exc.name):
                continue  # not a module: look the rest up as attributes
            raise
        for attribute in parts[cut:]:
            obj = getattr(obj, attribute)
        return obj
    raise ImportError(path)


@pytest.mark.parametrize("module_name", PUBLIC_MODULES)
def test_exported_names_import(module_name: str) -> None:
    module = importlib.import_module(module_name)
    missing = [name for name in _exported(module_name) if not hasattr(module, name)]
    assert not missing, f"{module_name} exports names it does not have: {missing}"


@pytest.mark.parametrize("module_name", PUBLIC_MODULES)
def test_exported_names_are_public(module_name: str) -> None:
    private = [name for name in _exported(module_name) if name.startswith("_")]
    assert not private, f"{module_name}.__all__ lists private names: {private}"


@pytest.mark.parametrize("module_name", PUBLIC_MODULES)
def test_defined_names_are_exported(module_name: str) -> None:
    """anyio's rule: a public class or function defined in a public module is in its ``__all__``."""
    module = importlib.import_module(module_name)
    exported = getattr(module, "__all__", None)
    if exported is None:
        return  # held to what it defines, above
    defined = [name for name, value in vars(module).items()
               if not name.startswith("_") and (inspect.isclass(value) or inspect.isfunction(value))
               and value.__module__ == module_name]
    missing = sorted(set(defined) - set(exported))
    assert not missing, f"{module_name} defines public names missing from __all__: {missing}"


@pytest.mark.parametrize("module_name", PUBLIC_MODULES)
def test_exported_names_are_documented(module_name: str) -> None:
    text = _reference_text()
    undocumented = [name for name in _exported(module_name)
                    if not re.search(rf"(?<!\w){re.escape(name)}(?!\w)", text)]
    assert not undocumented, (f"{module_name}: names on no page of docs/reference/: {undocumented}")


@pytest.mark.parametrize("path", DOCUMENTED)
def test_documented_path_imports(path: str) -> None:
    _resolve(path)  # raises ImportError or AttributeError if the documented path is gone


def test_documented_paths_are_unique() -> None:
    assert len(DOCUMENTED) == len(set(DOCUMENTED))


def test_the_package_keeps_one_list_of_its_names() -> None:
    """``aiosugar/__init__.py`` names each public name once (``_EXPORTS``, ``_SUBMODULES``); its
    ``TYPE_CHECKING`` imports, for type checkers, import exactly those names from where they live."""
    import ast

    import aiosugar

    tree = ast.parse(Path(aiosugar.__file__).read_text())
    checked = next(node for node in tree.body if isinstance(node, ast.If)
                   and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING")
    imported = {alias.asname or alias.name for node in checked.body
                if isinstance(node, ast.ImportFrom) for alias in node.names}
    assert imported == set(aiosugar.__all__)
    for name, module in aiosugar._EXPORTS.items():
        assert getattr(importlib.import_module(module, "aiosugar"), name) is getattr(aiosugar, name)
