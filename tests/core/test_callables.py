"""The rules for calling ``def`` and ``async def`` callbacks (``aiosugar._core.callables``)."""

import asyncio
import functools
import threading
from typing import Any

import anyio
import pytest

from aiosugar._core.callables import call_hook, call_work, handler_runs_inline, is_async, is_pending


async def _coroutine_function(x: int = 0) -> int:
    return x


def _function(x: int = 0) -> int:
    return x


class _AsyncCallable:
    async def __call__(self) -> None: ...


class _SyncCallable:
    def __call__(self) -> None: ...


class _Methods:
    async def coroutine(self) -> None: ...

    def plain(self) -> None: ...


def test_is_async_sees_through_partials_methods_and_callable_objects() -> None:
    methods = _Methods()
    assert is_async(_coroutine_function)
    assert is_async(functools.partial(functools.partial(_coroutine_function), 1))
    assert is_async(methods.coroutine)
    assert is_async(_AsyncCallable())
    assert not is_async(_function)
    assert not is_async(functools.partial(_function, 1))
    assert not is_async(methods.plain)
    assert not is_async(_SyncCallable())
    assert not is_async(lambda: None)
    assert not is_async(print)


async def test_is_pending_is_true_for_awaitables_only() -> None:
    coroutine = _coroutine_function()
    future = asyncio.get_running_loop().create_future()
    assert is_pending(coroutine) and is_pending(future)
    assert not is_pending(None) and not is_pending(1) and not is_pending(_coroutine_function)
    coroutine.close()
    future.cancel()


def test_handlers_run_inline_when_def() -> None:
    assert handler_runs_inline(_function)
    assert handler_runs_inline(functools.partial(_function, 1))
    assert not handler_runs_inline(_coroutine_function)
    assert not handler_runs_inline(_AsyncCallable())


async def test_a_hook_runs_on_the_loop_thread_and_its_awaitable_result_is_awaited() -> None:
    loop_thread = threading.get_ident()
    seen: list[int] = []

    def sync_hook(value: int) -> int:
        seen.append(threading.get_ident())
        return value + 1

    async def async_hook(value: int) -> int:
        seen.append(threading.get_ident())
        return value + 2

    def returns_awaitable(value: int) -> Any:
        seen.append(threading.get_ident())
        return _coroutine_function(value + 3)

    assert await call_hook(sync_hook, 1) == 2
    assert await call_hook(async_hook, 1) == 3
    assert await call_hook(returns_awaitable, 1) == 4
    assert seen == [loop_thread] * 3


async def test_a_hook_that_raises_raises_to_the_caller() -> None:
    def hook() -> None:
        raise ValueError("hook failed")

    with pytest.raises(ValueError, match="hook failed"):
        await call_hook(hook)


async def test_work_runs_def_in_a_worker_thread_and_async_def_on_the_loop() -> None:
    loop_thread = threading.get_ident()
    threads: dict[str, int] = {}

    def sync_work(a: int, *, b: int) -> int:
        threads["sync"] = threading.get_ident()
        return a + b

    async def async_work(a: int, *, b: int) -> int:
        threads["async"] = threading.get_ident()
        return a * b

    assert await call_work(sync_work, (2,), {"b": 3}) == 5
    assert await call_work(async_work, (2,), {"b": 3}) == 6
    assert threads["async"] == loop_thread
    assert threads["sync"] != loop_thread


async def test_work_takes_a_keyword_argument_named_limiter() -> None:
    def work(limiter: str) -> str:
        return limiter

    assert await call_work(work, kwargs={"limiter": "theirs"}) == "theirs"


async def test_the_awaitable_a_def_work_returns_is_awaited_on_the_loop() -> None:
    loop_thread = threading.get_ident()
    ran_on: list[int] = []

    async def later() -> str:
        ran_on.append(threading.get_ident())
        return "done"

    def work() -> Any:
        return later()

    assert await call_work(work) == "done"
    assert ran_on == [loop_thread]


async def test_def_work_respects_the_limiter() -> None:
    limiter = anyio.CapacityLimiter(1)
    running = 0
    most = 0
    lock = threading.Lock()
    release = threading.Event()

    def work() -> None:
        nonlocal running, most
        with lock:
            running += 1
            most = max(most, running)
        release.wait(5)
        with lock:
            running -= 1

    tasks = [asyncio.ensure_future(call_work(work, limiter=limiter)) for _ in range(3)]
    await asyncio.sleep(0.05)
    release.set()
    await asyncio.wait_for(asyncio.gather(*tasks), 5)
    assert most == 1


async def test_cancelling_def_work_abandons_its_thread_at_once() -> None:
    started = threading.Event()
    release = threading.Event()
    finished = threading.Event()

    def work() -> None:
        started.set()
        release.wait(5)
        finished.set()

    task = asyncio.ensure_future(call_work(work))
    await asyncio.wait_for(asyncio.get_running_loop().run_in_executor(None, started.wait, 5), 5)
    task.cancel()
    with pytest.raises(asyncio.CancelledError):
        await asyncio.wait_for(task, 1)
    assert not finished.is_set()  # the thread still runs: it was abandoned, not waited for
    release.set()
    await asyncio.wait_for(asyncio.get_running_loop().run_in_executor(None, finished.wait, 5), 5)


async def test_work_errors_raise_to_the_caller_from_either_kind() -> None:
    def sync_work() -> None:
        raise KeyError("sync")

    async def async_work() -> None:
        raise KeyError("async")

    with pytest.raises(KeyError, match="sync"):
        await call_work(sync_work)
    with pytest.raises(KeyError, match="async"):
        await call_work(async_work)
