"""``Owner``: what runs the actions of events and can be waited on for their runs.

Every owner of events implements it: an ``EventEngine``, the launcher's ``Monitor`` (for the
events it and the launcher run), a ``BaseComponent`` in the launcher's process, and the
``RemoteRuns`` of a component process (the runs that process reports). ``Launcher.wait_for``
waits on any of them through this interface alone.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

from aiosugar._engine.events import Event
from aiosugar._engine.outcomes import EventRun


class Owner(ABC):
    """An owner of events: it runs the actions of the events it watches."""

    @abstractmethod
    def watches(self, event: Event) -> bool:
        """True when this owner runs actions of ``event`` (by its id), whether running or not."""

    @abstractmethod
    async def wait_for(self, event: Event, timeout: float | None = None) -> EventRun:
        """The next run of ``event``'s actions this owner completes (for a task that waited on
        it before: the run right after the one it got last, so a loop sees every run).
        ``ValueError`` when it does not watch ``event``; ``TimeoutError`` when none completes
        within ``timeout`` seconds (None: no limit); ``EngineStoppedError`` when the owner stops
        first."""
