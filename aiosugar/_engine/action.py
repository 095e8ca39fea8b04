"""Actions: what an event runs — a sync or ``async def`` callable with static and dynamic arguments."""

from __future__ import annotations

import functools
import inspect
from collections.abc import Awaitable, Callable, Mapping
from typing import Any

from aiosugar._core.callables import is_async
from aiosugar._core.checks import is_positive_finite
from aiosugar._core.exceptions import MissingTriggerData
from aiosugar._engine.conditions import MsgPath, resolve_path
from aiosugar._engine.topics import Topic
from aiosugar.ros.abc import RosNode


class Action:
    """``method(*args, **kwargs)`` run when an event fires.

    Arguments that are message paths (``Action(notify, args=(battery.msg.data,))``) are dynamic:
    each run fills them from the trigger's data (the latest valid message of that topic when the
    event fired). If that topic has no valid message, the run is an error outcome
    (``MissingTriggerData``); the arguments are never shifted. ``timeout`` (seconds) bounds one run.
    The argument list is checked against the method's signature at build time.
    """

    def __init__(self, method: Callable[..., Any], args: Any = (), kwargs: Mapping[str, Any] | None = None,
                 *, timeout: float | None = None, name: str | None = None) -> None:
        if not callable(method):
            raise TypeError(f"an action needs a callable, not {method!r}")
        self.method = method
        self.args: tuple[Any, ...] = tuple(args) if isinstance(args, list | tuple) else (args,)
        self.kwargs: dict[str, Any] = dict(kwargs or {})
        self.name = name or _qualified_name(method)
        if timeout is not None and not is_positive_finite(timeout):
            raise ValueError(f"action '{self.name}': timeout must be a positive number of seconds, "
                             f"not {timeout!r}")
        self.timeout = timeout
        self.is_async = is_async(method)
        #: the dynamic arguments, in argument order: (position or keyword, topic name, path, the
        #: MsgPath), resolved once here rather than per run
        self._fills: tuple[tuple[int | str, str, tuple[str | int, ...], MsgPath], ...] = tuple(
            (slot, value.topic_.name, value.path_, value)
            for slot, value in (*enumerate(self.args), *self.kwargs.items()) if isinstance(value, MsgPath))
        self._check_signature()

    def topics(self) -> tuple[Topic, ...]:
        """Topics the dynamic arguments read."""
        paths = [value for value in (*self.args, *self.kwargs.values()) if isinstance(value, MsgPath)]
        return tuple(dict.fromkeys(path.topic_ for path in paths))

    def bind(self, data: Mapping[str, Any]) -> tuple[tuple[Any, ...], dict[str, Any]]:
        """Arguments for one run; ``data`` maps topic names to the trigger's messages."""
        if not self._fills:
            return self.args, self.kwargs
        args, kwargs = list(self.args), dict(self.kwargs)
        for slot, topic, path, source in self._fills:  # one loop, no call per argument: a hot path
            msg = data.get(topic)
            found, value = (False, None) if msg is None else resolve_path(msg, path)
            if not found:
                raise MissingTriggerData(f"action '{self.name}': no valid message on '{topic}' for "
                                         f"argument {source!r}")
            if isinstance(slot, int):
                args[slot] = value
            else:
                kwargs[slot] = value
        return tuple(args), kwargs

    def _check_signature(self) -> None:
        try:
            signature = inspect.signature(self.method)
        except (TypeError, ValueError):
            return
        try:
            signature.bind(*self.args, **self.kwargs)
        except TypeError as exc:
            raise TypeError(f"action '{self.name}': arguments do not match {signature}: {exc}") from None

    def __repr__(self) -> str:
        return f"Action({self.name})"


def _qualified_name(method: Callable[..., Any]) -> str:
    while isinstance(method, functools.partial):
        method = method.func
    return getattr(method, "__qualname__", None) or getattr(method, "__name__", None) or repr(method)


class SystemAction(Action):
    """An action that needs a ROS node: ``prepare(node)`` creates its entities and returns the
    coroutine function to run (``ActionBinder`` does this once per owner)."""

    def __init__(self, name: str, prepare: Callable[[RosNode], Callable[..., Awaitable[Any]]],
                 *, timeout: float | None = None) -> None:
        self._prepare = prepare
        super().__init__(self._unbound, timeout=timeout, name=name)

    def on(self, node: RosNode | None) -> Action:
        """This action bound to ``node``; ``TypeError`` without one."""
        if node is None:
            raise TypeError(f"system action '{self.name}' runs on a ROS node: give the engine a node")
        return Action(self._prepare(node), timeout=self.timeout, name=self.name)

    async def _unbound(self) -> None:
        raise TypeError(f"system action '{self.name}' was run without being bound to a node")


class ActionBinder:
    """Binds the actions one owner runs to that owner: the one place an action meets its owner.

    Actions are declared without an owner (in a recipe, in a component's fallbacks); whoever runs
    one binds it first. ``rebind`` (optional) is the owner's own binding, applied first: the
    launcher's binds ``shutdown`` to itself and a component process's lifecycle actions and
    method calls to that process; it returns the action unchanged when it has nothing to bind.
    Then a ``SystemAction`` is bound to the owner's ``node`` (``SystemAction.on``), once per
    action: its ROS entities are created at that first binding and every later binding, and so
    every run, reuses them. Any other action runs as declared.
    """

    def __init__(self, node: RosNode | None, rebind: Callable[[Action], Action] | None = None) -> None:
        self._node = node
        self._rebind = rebind
        self._bound: dict[SystemAction, Action] = {}

    def __call__(self, action: Action) -> Action:
        """``action`` as this owner runs it; ``TypeError`` for a system action without a node."""
        if self._rebind is not None:
            action = self._rebind(action)
        if not isinstance(action, SystemAction):
            return action
        bound = self._bound.get(action)
        if bound is None:
            bound = self._bound[action] = action.on(self._node)
        return bound
