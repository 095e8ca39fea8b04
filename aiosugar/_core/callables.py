"""Calling user code that may be ``def`` or ``async def``: one test, one rule per kind of callback.

``is_async`` is the one test of which a callable is. aiosugar calls three kinds of callbacks, and
each kind has one rule, stated and implemented by one function here:

- **handlers** (``handler_runs_inline``): message handlers (``RosNode.subscribe``) and service
  handlers (``RosNode.serve``). A ``def`` handler is called inline on the loop, in the bridge's
  hand-off; an ``async def`` handler is awaited on the loop in a task the bridge owns.
- **hooks** (``call_hook``): a lifecycle node's transition hooks, callable event conditions and
  loop timer callbacks (``RosNode.timer``). The hook is called inline on the loop; an awaitable
  it returns is awaited on the loop.
- **work** (``call_work``): actions (of events, fallbacks and ``execute``), a component's user
  methods (``custom_on_*``, the ``timed`` step, ``_execute_once``, ``execute_method`` calls, the
  main service callback) and action server goals. ``async def`` is awaited on the loop; ``def``
  runs in a worker thread and an awaitable it returns is awaited on the loop.

Why a ``def`` runs inline for handlers and hooks but in a thread for work: handlers and hooks are
on the paths every message and every tick takes, where a thread hand-off would cost more than the
callback, and they are documented as not blocking; work is user code that may block (a driver
call, a model to load), and in a thread it keeps the loop running, the health heartbeat included.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Awaitable, Callable, Mapping
from typing import Any, TypeGuard

import anyio


def is_async(fn: Callable[..., Any]) -> bool:
    """Whether calling ``fn`` gives a coroutine to await: an ``async def`` function or method, a
    ``functools.partial`` of one (at any depth), or an object whose ``__call__`` is ``async def``."""
    while isinstance(fn, functools.partial):
        fn = fn.func
    if inspect.iscoroutinefunction(fn):
        return True
    return not inspect.isroutine(fn) and inspect.iscoroutinefunction(type(fn).__call__)


def is_pending(value: Any) -> TypeGuard[Awaitable[Any]]:
    """Whether a callback's result is still to be awaited (an awaitable: a coroutine, a future)."""
    return inspect.isawaitable(value)


def handler_runs_inline(handler: Callable[..., Any]) -> bool:
    """The rule for handlers (message and service handlers): True for a ``def`` handler, which the
    caller calls inline on the loop (its result is the answer, it must not block); False for an
    ``async def`` handler, which the caller awaits on the loop in a task of its own (one task in
    arrival order for messages, one per request for services)."""
    return not is_async(handler)


async def call_hook(hook: Callable[..., Any], *args: Any) -> Any:
    """The rule for hooks (lifecycle transition hooks, callable event conditions, loop timer
    callbacks): ``hook(*args)`` is called inline on the loop, and an awaitable it returns is
    awaited on the loop.

    A caller on a hot path may do the same without this coroutine: call the hook, and await the
    result only when ``is_pending(result)``.
    """
    result = hook(*args)
    if is_pending(result):
        result = await result
    return result


async def call_work(fn: Callable[..., Any], args: tuple[Any, ...] = (),
                    kwargs: Mapping[str, Any] | None = None, *,
                    limiter: anyio.CapacityLimiter | None = None) -> Any:
    """The rule for work (actions, a component's user methods, action server goals): an
    ``async def`` ``fn(*args, **kwargs)`` is awaited on the loop; a ``def`` one runs in a worker
    thread (at most ``limiter``'s tokens at a time; anyio's default limiter without one), and an
    awaitable it returns is awaited on the loop.

    A ``def`` cannot be interrupted: when the caller is cancelled its thread is abandoned (it
    finishes on its own, its result is dropped) and the cancellation propagates at once.
    """
    kwargs = kwargs or {}
    if is_async(fn):
        return await fn(*args, **kwargs)
    result = await anyio.to_thread.run_sync(functools.partial(fn, *args, **kwargs), limiter=limiter,
                                            abandon_on_cancel=True)
    if is_pending(result):
        result = await result
    return result
