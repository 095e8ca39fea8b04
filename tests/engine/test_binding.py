"""Binding actions to their owner (``ActionBinder``) and the ``Owner`` interface every owner of
events implements."""

from typing import Any

import pytest

from aiosugar import BaseComponent, Event, EventEngine, Topic
from aiosugar._engine.action import Action, ActionBinder, SystemAction
from aiosugar._engine.owner import Owner
from aiosugar._launch.monitor import Monitor
from aiosugar._procs.remote_runs import RemoteRuns


class _Node:
    """Stands for a ROS node: binding only hands it to ``prepare``."""


def _system_action(prepared: list[Any]) -> SystemAction:
    def prepare(node: Any) -> Any:
        prepared.append(node)

        async def run() -> str:
            return "ran"

        return run

    return SystemAction("probe", prepare)


def test_a_system_action_is_bound_to_the_node_once_per_binder() -> None:
    node, prepared = _Node(), []
    action = _system_action(prepared)
    bind = ActionBinder(node)  # type: ignore[arg-type]
    first, second = bind(action), bind(action)
    assert first is second and prepared == [node]
    assert not isinstance(first, SystemAction) and first.name == "probe"
    ActionBinder(node)(action)  # another owner binds it again, with entities of its own
    assert prepared == [node, node]


def test_other_actions_run_as_declared() -> None:
    action = Action(print)
    assert ActionBinder(_Node())(action) is action  # type: ignore[arg-type]


def test_a_system_action_without_a_node_is_refused() -> None:
    with pytest.raises(TypeError, match="runs on a ROS node"):
        ActionBinder(None)(_system_action([]))


def test_the_owners_rebind_comes_first_and_its_system_actions_are_bound_too() -> None:
    node, prepared = _Node(), []
    replacement = _system_action(prepared)
    declared = Action(print, name="declared")
    seen: list[Action] = []

    def rebind(action: Action) -> Action:
        seen.append(action)
        return replacement if action is declared else action

    bind = ActionBinder(node, rebind)  # type: ignore[arg-type]
    bound = bind(declared)
    assert seen == [declared] and prepared == [node] and bound.name == "probe"
    assert bind(declared) is bound  # the replacement's binding is reused


def test_every_kind_of_owner_implements_the_owner_interface() -> None:
    for kind in (EventEngine, BaseComponent, Monitor, RemoteRuns):
        assert issubclass(kind, Owner), kind
        assert not getattr(kind, "__abstractmethods__", None), kind


async def test_remote_runs_wait_by_event_and_refuse_an_event_they_do_not_run() -> None:
    watched, other = Event(Topic("a", "std_msgs/msg/Bool")), Event(Topic("b", "std_msgs/msg/Bool"))
    runs = RemoteRuns({watched.id: (watched, 1)})
    assert runs.watches(watched) and not runs.watches(other)
    with pytest.raises(ValueError, match="not watched"):
        await runs.wait_for(other, 1)
    with pytest.raises(TimeoutError, match="did not run within"):
        await runs.wait_for(watched, 0.01)
