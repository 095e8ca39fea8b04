"""``SystemRuns``: every run of every owner of a system, as the launcher sees them.

Each owner hands the launcher each run it completes, once, on the loop: the Monitor (the events
whose actions it or the launcher run), each component in the launcher's process (its run
listeners) and each component process (its run reports, rebuilt by ``RemoteRuns``, numbered so
that a lost report is counted in ``gaps``). Here they feed ``Launcher.runs()`` iterators and
``Launcher.wait_for`` by one path, so the two see the same runs in the same order: per owner,
the order it completed them.

Not guaranteed: an order between the runs of two owners beyond the order they reached the
launcher; a ``runs()`` iterator more than ``aiosugar._engine.listeners.BUFFER`` runs behind loses
the oldest (counted in its ``dropped`` and logged).
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Callable

from aiosugar._core.exceptions import EngineStoppedError
from aiosugar._engine.listeners import RunListeners
from aiosugar._engine.outcomes import EventRun
from aiosugar._engine.waiters import RunWaiters


class SystemRuns:
    """The runs of every owner of one system: ``ran`` takes them, ``runs`` and ``wait`` give them."""

    def __init__(self) -> None:
        self._listeners = RunListeners()
        self._waiters = RunWaiters()
        #: the id of an event as an owner knows it → the recipe's event id (a callable event's
        #: component side is its bridge event)
        self._recipe_ids: dict[str, str] = {}
        #: what counts the reports lost on the way here (a component process's ``RemoteRuns``)
        self._gap_counters: list[Callable[[], int]] = []
        self.closed = False

    def alias(self, owner_event_id: str, recipe_event_id: str) -> None:
        """Runs of ``owner_event_id`` are runs of the recipe's event ``recipe_event_id``."""
        self._recipe_ids[owner_event_id] = recipe_event_id

    def count_gaps(self, counter: Callable[[], int]) -> None:
        self._gap_counters.append(counter)

    @property
    def gaps(self) -> int:
        """Run reports known lost on their way to the launcher (a report number skipped)."""
        return sum(counter() for counter in self._gap_counters)

    def ran(self, owner: str, run: EventRun) -> None:
        """``owner`` (a component's name, or ``monitor``) completed ``run``."""
        event_id = self._recipe_ids.get(run.event.id, run.event.id)
        self._listeners.publish(run)
        self._waiters.resolve(run, (event_id, None), (event_id, owner))

    def runs(self) -> AsyncIterator[EventRun]:
        return self._listeners.listen()

    async def wait(self, event_id: str, owner: str | None, timeout: float | None,
                   describe: Callable[[], str]) -> EventRun:
        if self.closed:
            raise EngineStoppedError("the launcher is not running")
        return await self._waiters.wait((event_id, owner), timeout, describe)

    def close(self) -> None:
        """The system stopped: iterators end, waiters raise ``EngineStoppedError``."""
        self.closed = True
        self._listeners.close()
        self._waiters.fail_all(EngineStoppedError("the launcher stopped"))
