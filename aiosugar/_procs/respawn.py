"""Bringing crashed component processes back: retries with exponential backoff and a budget.

A process that exits non-zero or is killed by a signal (SIGKILL and the OOM killer included) is
spawned again after ``backoff``, ``2 * backoff``, ``4 * backoff`` ... seconds, at most
``max_retries`` times in a row; a process that then ran for ``stable_period`` seconds has its
budget back. When the budget is spent the launcher gives up on it and says so (see
``Launcher.PROCESS_GIVEUP``).
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass

import anyio

from aiosugar._core.checks import is_positive_finite

log = logging.getLogger("aiosugar.launcher")


@dataclass(frozen=True)
class RespawnPolicy:
    max_retries: int = 3
    #: seconds before the first respawn; doubled for each further one in a row
    backoff: float = 0.5
    #: seconds of running after which a respawned process has its whole budget again
    stable_period: float = 30.0

    def __post_init__(self) -> None:
        retries = self.max_retries
        if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
            raise ValueError(f"max_retries must be an int >= 0, not {self.max_retries!r}")
        if not is_positive_finite(self.backoff, zero=True):
            raise ValueError(f"backoff must be >= 0 seconds, not {self.backoff!r}")
        if not is_positive_finite(self.stable_period):
            raise ValueError(f"stable_period must be a positive number of seconds, "
                             f"not {self.stable_period!r}")

    def delay(self, attempt: int) -> float:
        return float(self.backoff * 2 ** (attempt - 1))


class Respawner:
    """Schedules respawns by ``policy``: ``spawn(name)`` brings a process back, ``give_up(name,
    why)`` is called once its budget is spent."""

    def __init__(self, policy: RespawnPolicy, spawn: Callable[[str], Awaitable[None]],
                 give_up: Callable[[str, str], None]) -> None:
        self.policy = policy
        self._spawn = spawn
        self._give_up = give_up
        self._attempts: dict[str, int] = {}
        self._started: dict[str, float] = {}
        self._tasks: set[asyncio.Task[None]] = set()
        self._closed = False

    def started(self, name: str) -> None:
        """``name``'s process is up (its budget decays from now)."""
        self._started[name] = time.monotonic()

    def attempts(self, name: str) -> int:
        return self._attempts.get(name, 0)

    def failed(self, name: str, why: str) -> None:
        """``name``'s process ended badly: respawn it, or give up."""
        if self._closed:
            return
        started = self._started.pop(name, None)
        if started is not None and time.monotonic() - started >= self.policy.stable_period:
            self._attempts[name] = 0  # it ran long enough: a new failure, not a crash loop
        attempt = self._attempts.get(name, 0) + 1
        if attempt > self.policy.max_retries:
            log.error("component '%s' %s; giving up after %d respawn(s)", name, why, attempt - 1)
            self._give_up(name, why)
            return
        self._attempts[name] = attempt
        task = asyncio.get_running_loop().create_task(self._respawn(name, attempt, why),
                                                      name=f"aiosugar-respawn:{name}")
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    async def _respawn(self, name: str, attempt: int, why: str) -> None:
        delay = self.policy.delay(attempt)
        log.warning("component '%s' %s; respawning in %.2f s (attempt %d of %d)", name, why, delay, attempt,
                    self.policy.max_retries)
        await anyio.sleep(delay)
        try:
            await self._spawn(name)
        except Exception as exc:
            log.error("respawning component '%s' failed: %s", name, exc)
            self.failed(name, f"could not be respawned ({exc})")
            return
        self.started(name)

    async def aclose(self) -> None:
        """No more respawns; those under way are cancelled."""
        self._closed = True
        for task in list(self._tasks):
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
