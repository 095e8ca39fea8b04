"""Liveness: a component process that stops answering (hung, stopped) is found within a deadline.

Every component publishes its health status as a heartbeat (``config.status_rate``, 1 Hz by
default) for as long as its process serves, and a component process reports each heartbeat to
its launcher over its private control pipe. The launcher counts those reports only (``beat``):
another process publishing on the component's ``<name>/status`` topic (a second system with the
same names, a forged peer) never keeps a stopped process alive. Each watched component has one
forward-only ``Deadline`` (``aiosugar._core.deadline``) that its heartbeats push: when nothing
arrived for ``deadline`` seconds while the process runs, the component is declared unresponsive
(``on_silent(name)``, once). A launcher whose own loop was held up past the deadline reads the
heartbeats that came meanwhile before it judges (the deadline's ``late`` margin).
"""

from __future__ import annotations

import functools
from collections.abc import Callable

from aiosugar._core.deadline import Deadline

#: a deadline check that runs this much later than due (this process's loop was held up) looks
#: again this much later, once the heartbeats that came meanwhile are read
_LATE_S = 0.1


class Liveness:
    """Watches the heartbeats of component processes (fed to ``beat``); runs on the loop."""

    def __init__(self, deadline: float, on_silent: Callable[[str], None]) -> None:
        self.deadline = deadline
        self._on_silent = on_silent
        self._deadlines: dict[str, Deadline] = {}

    def watch(self, name: str) -> None:
        """Expect heartbeats from ``name`` from now on (its process just attached)."""
        self.unwatch(name)
        self._deadlines[name] = Deadline(self.deadline, functools.partial(self._silent, name), late=_LATE_S)
        self._deadlines[name].push()

    def unwatch(self, name: str) -> None:
        """Stop expecting heartbeats from ``name`` (its process is ending or ended)."""
        deadline = self._deadlines.pop(name, None)
        if deadline is not None:
            deadline.cancel()

    def close(self) -> None:
        for name in list(self._deadlines):
            self.unwatch(name)

    def beat(self, name: str) -> None:
        """A heartbeat of ``name``'s current process (ignored when it is not watched)."""
        deadline = self._deadlines.get(name)
        if deadline is not None:
            deadline.push()

    def _silent(self, name: str) -> None:
        self.unwatch(name)
        self._on_silent(name)
