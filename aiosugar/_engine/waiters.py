"""Waiters for the runs of an event: what every owner's ``wait_for`` is built on.

A ``wait`` returns the next run given to ``resolve`` for its key after the call, with one rule
that makes a loop of waits lossless: a task that waited on the same key before gets the run
that came right after the one it got last, even when that run came while the task was busy
between two waits. Why this holds: ``resolve`` keeps a run for a key as long as some live task
has a cursor on that key behind it (a task's cursor is the number of the last run it got for
the key, held weakly by the task), so the next ``wait`` of that task finds it kept and returns
it at once; a task with no cursor (its first wait) gets only runs resolved after it registered.

Not guaranteed: a task more than ``BACKLOG`` runs behind on a key loses the oldest of them
(counted in ``skipped`` and logged); a task whose first wait on a key comes after runs it cared
about does not get them (``runs()`` iterators exist for that).
"""

from __future__ import annotations

import asyncio
import collections
import logging
import weakref
from collections.abc import Callable, Hashable

import anyio

from aiosugar._engine.outcomes import EventRun

log = logging.getLogger("aiosugar.engine")

#: runs kept per key for tasks that wait on it again (the oldest beyond it are skipped, logged)
BACKLOG = 1_000


class RunWaiters:
    """Futures waiting for the completed runs of events, keyed (an event id, or any hashable
    the owner picks), with a cursor per task and key (see the module's docstring)."""

    def __init__(self, backlog: int = BACKLOG) -> None:
        self._backlog = backlog
        self._waiting: dict[Hashable, list[asyncio.Future[tuple[int, EventRun]]]] = {}
        #: key → (its run number, run) of the runs kept for tasks behind on it, oldest first
        self._kept: dict[Hashable, collections.deque[tuple[int, EventRun]]] = {}
        #: key → the number of the last run resolved for it
        self._numbers: dict[Hashable, int] = {}
        self._cursors: weakref.WeakKeyDictionary[asyncio.Task[object], dict[Hashable, int]] = (
            weakref.WeakKeyDictionary())
        #: runs a task behind by more than the backlog did not get
        self.skipped = 0

    async def wait(self, key: Hashable, timeout: float | None, describe: Callable[[], str]) -> EventRun:
        """The next run of ``key`` (see the module's docstring); ``TimeoutError`` with
        ``describe()`` when none within ``timeout`` seconds (None: no limit)."""
        task = asyncio.current_task()
        cursors = None if task is None else self._cursors.setdefault(task, {})
        last = None if cursors is None else cursors.get(key)
        if last is not None and (kept := self._next_kept(key, last)) is not None:
            assert cursors is not None
            cursors[key] = kept[0]
            return kept[1]
        future: asyncio.Future[tuple[int, EventRun]] = asyncio.get_running_loop().create_future()
        waiters = self._waiting.setdefault(key, [])
        waiters.append(future)
        if cursors is not None:  # from now on, what comes for this key is kept for this task
            cursors[key] = self._numbers.get(key, 0)
        try:
            with anyio.fail_after(timeout):
                number, run = await future
        except TimeoutError:
            raise TimeoutError(describe()) from None
        finally:
            if future in waiters:
                waiters.remove(future)
        if cursors is not None:
            cursors[key] = number
        return run

    def _next_kept(self, key: Hashable, last: int) -> tuple[int, EventRun] | None:
        """The first run kept for ``key`` after run ``last`` (counting those a task so far
        behind lost), or None when none came since."""
        kept = self._kept.get(key)
        if not kept or kept[-1][0] <= last:
            return None
        for number, run in kept:
            if number > last:
                if number > last + 1:
                    lost = number - last - 1
                    self.skipped += lost
                    log.warning("a wait_for loop fell %d runs behind: %d runs of it skipped (%d in all)",
                                self._backlog, lost, self.skipped)
                return number, run
        return None  # pragma: no cover - the last kept one is newer than ``last``

    def resolve(self, run: EventRun, *keys: Hashable) -> None:
        """``run`` completed: the next run of each of ``keys`` (the run's event id by default)."""
        for key in keys or (run.event.id,):
            number = self._numbers[key] = self._numbers.get(key, 0) + 1
            for future in self._waiting.pop(key, ()):
                if not future.done():
                    future.set_result((number, run))
            self._keep(key, number, run)

    def _keep(self, key: Hashable, number: int, run: EventRun) -> None:
        """Keep ``run`` while a live task's cursor on ``key`` is behind it."""
        if not self._cursors:  # the hot path: no task waits on anything
            self._kept.pop(key, None)
            return
        behind = [cursors[key] for cursors in self._cursors.values() if key in cursors]
        kept = self._kept.get(key)
        if not behind:
            if kept is not None:
                del self._kept[key]
            return
        if kept is None:
            kept = self._kept[key] = collections.deque(maxlen=self._backlog)
        oldest = min(behind)
        while kept and kept[0][0] <= oldest:  # every task got it already
            kept.popleft()
        kept.append((number, run))

    def fail_all(self, error: BaseException) -> None:
        for waiters in self._waiting.values():
            for future in waiters:
                if not future.done():
                    future.set_exception(error)
        self._kept.clear()
