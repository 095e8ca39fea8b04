"""Liveness: a component process that stops answering (hung, stopped) is found within a deadline.

Every component publishes its health status as a heartbeat (``config.status_rate``, 1 Hz by
default) for as long as its process serves, and a component process reports each heartbeat to
its launcher over its private control pipe. The launcher counts those reports only (``beat``):
another process publishing on the component's ``<name>/status`` topic (a second system with the
same names, a forged peer) never keeps a stopped process alive. When nothing arrived for
``deadline`` seconds while the process runs, the component is declared unresponsive
(``on_silent(name)``); a launcher whose own loop was held up past the deadline reads the
heartbeats that came meanwhile before it judges. A deadline check is one loop timer per
component, moved forward lazily: a heartbeat only records its arrival time.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable

#: a deadline check that runs this much later than due (this process's loop was held up) looks
#: again this much later, once the heartbeats that came meanwhile are read
_LATE_S = 0.1


class Liveness:
    """Watches the heartbeats of component processes (fed to ``beat``)."""

    def __init__(self, deadline: float, on_silent: Callable[[str], None]) -> None:
        self.deadline = deadline
        self._on_silent = on_silent
        self._loop = asyncio.get_running_loop()
        self._last: dict[str, float] = {}
        self._timers: dict[str, asyncio.TimerHandle] = {}

    def watch(self, name: str) -> None:
        """Expect heartbeats from ``name`` from now on (its process just attached)."""
        self._last[name] = self._loop.time()
        self._arm(name, self._last[name] + self.deadline)

    def unwatch(self, name: str) -> None:
        """Stop expecting heartbeats from ``name`` (its process is ending or ended)."""
        timer = self._timers.pop(name, None)
        if timer is not None:
            timer.cancel()
        self._last.pop(name, None)

    def close(self) -> None:
        for name in list(self._timers):
            self.unwatch(name)

    def beat(self, name: str) -> None:
        """A heartbeat of ``name``'s current process (ignored when it is not watched)."""
        if name in self._last:
            self._last[name] = self._loop.time()

    def _arm(self, name: str, when: float) -> None:
        timer = self._timers.pop(name, None)
        if timer is not None:
            timer.cancel()
        self._timers[name] = self._loop.call_at(when, self._check, name, when)

    def _check(self, name: str, when: float) -> None:
        last = self._last.get(name)
        if last is None:
            return
        now = self._loop.time()
        due = last + self.deadline
        if now < due:
            self._arm(name, due)  # a heartbeat came meanwhile
            return
        if now - when > _LATE_S:
            # this loop was held up itself: heartbeats that arrived meanwhile are not read yet
            self._arm(name, now + _LATE_S)
            return
        self.unwatch(name)
        self._on_silent(name)
