"""Fan-out of completed runs to ``engine.runs()`` iterators, bounded and collectable."""

from __future__ import annotations

import logging
import weakref
from collections.abc import AsyncIterator

from aiosugar._core.mailbox import Mailbox
from aiosugar._engine.outcomes import EventRun

log = logging.getLogger("aiosugar.engine")

#: runs kept for an iterator that does not keep up; older ones are dropped (and logged)
BUFFER = 10_000


class RunListeners:
    """The iterators of one engine. They are held weakly: an iterator the caller dropped (even one
    never started) is garbage-collected instead of buffering runs forever."""

    def __init__(self) -> None:
        self._listeners: weakref.WeakSet[Mailbox[EventRun]] = weakref.WeakSet()

    def listen(self) -> AsyncIterator[EventRun]:
        mailbox: Mailbox[EventRun] = Mailbox(BUFFER, log,
                                             "a runs() iterator is %d runs behind: %d oldest dropped")
        self._listeners.add(mailbox)
        return _iterate(mailbox)

    def publish(self, run: EventRun) -> None:
        if not len(self._listeners):  # the hot path: nobody iterates
            return
        for mailbox in list(self._listeners):
            mailbox.push(run)

    def close(self) -> None:
        for mailbox in list(self._listeners):
            mailbox.close()
        self._listeners = weakref.WeakSet()


async def _iterate(mailbox: Mailbox[EventRun]) -> AsyncIterator[EventRun]:
    """Holds the only strong reference to ``mailbox``: dropping the iterator frees it."""
    async for run in mailbox:
        yield run
