"""``@component_action`` and ``@component_fallback``: the methods a component exposes.

One rule, wherever the component runs: a component's method is an action only when it is
decorated. Only decorated methods are executed through a component's ``execute_method``
service, run by ``Launcher.execute``, routed to the component from events, or added with
``add_event``; any other method is refused where it is declared (``Launcher.on`` /
``add_pkg``, ``add_event``, routing) or executed, with a ``TypeError`` naming the decorator to
add (``check_exposed``). Both decorators work bare or with arguments, on ``def`` and ``async
def`` methods.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, TypeVar

from aiosugar._core.callables import is_async
from aiosugar._core.exceptions import ComponentStateError

F = TypeVar("F", bound=Callable[..., Any])


@dataclass(frozen=True)
class ActionInfo:
    """What a decorator records on the method (``method.__aiosugar_action__``)."""

    kind: Literal["action", "fallback"]
    description: str
    #: lifecycle state labels the method may run in (empty: any)
    states: tuple[str, ...]


def component_action(fn: F | None = None, *, description: str | None = None, active: bool = False) -> Any:
    """Mark a component method as an action; ``active=True`` refuses calls unless the component is ACTIVE."""
    return _decorate(fn, "action", description, ("active",) if active else ())


def component_fallback(fn: F | None = None, *, description: str | None = None) -> Any:
    """Mark a component method as a fallback; it runs while the component is (in)active or activating.

    Use it in the component's ``ComponentFallbacks`` (``Fallback(Action(self.method))``); a call in
    another state raises ``ComponentStateError``, which counts as a failed attempt."""
    return _decorate(fn, "fallback", description, ("active", "inactive", "activating"))


def action_info(method: Any) -> ActionInfo | None:
    return getattr(method, "__aiosugar_action__", None)


def check_exposed(method: Any, where: str) -> None:
    """``TypeError`` naming the component, the method and the decorator to add when ``method``
    is a bound method of a component that is not decorated with ``@component_action`` /
    ``@component_fallback``; anything else (a decorated method, a function, another object's
    method) passes. ``where`` says what was being done (``"execute"``, ``"event 'low'"``)."""
    owner = getattr(method, "__self__", None)
    if not getattr(type(owner), "__aiosugar_component__", False):
        return
    name = getattr(method, "__name__", "")
    if action_info(getattr(type(owner), name, None)) is not None:
        return
    raise TypeError(f"{where}: {type(owner).__name__}.{name} of component '{owner.node_name}' is not a "
                    "component action: only methods decorated with @component_action (or "
                    "@component_fallback) run as actions of a component, in its process or in the "
                    f"launcher's; decorate '{name}' with @component_action")


def _decorate(fn: F | None, kind: Literal["action", "fallback"], description: str | None,
              states: tuple[str, ...]) -> Any:
    def mark(method: F) -> F:
        info = ActionInfo(kind, description or inspect.getdoc(method) or "", states)
        wrapped = _guarded(method, states) if states else method
        wrapped.__aiosugar_action__ = info  # type: ignore[attr-defined]
        return wrapped

    return mark(fn) if fn is not None else mark


def _guarded(method: F, states: tuple[str, ...]) -> F:
    def check(self: Any) -> None:
        state = self.lifecycle_state
        if state not in states:
            raise ComponentStateError(f"{type(self).__name__}.{method.__name__} runs only in state "
                                      f"{' / '.join(states)}; the component is {state}")

    if is_async(method):
        @functools.wraps(method)
        async def guarded_async(self: Any, *args: Any, **kwargs: Any) -> Any:
            check(self)
            return await method(self, *args, **kwargs)
        return guarded_async  # type: ignore[return-value]

    @functools.wraps(method)
    def guarded(self: Any, *args: Any, **kwargs: Any) -> Any:
        check(self)
        return method(self, *args, **kwargs)
    return guarded  # type: ignore[return-value]
