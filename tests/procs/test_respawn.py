"""The respawn policy and its budget, without processes (the fault suite covers real ones)."""

import asyncio

import pytest

from aiosugar._procs.respawn import Respawner, RespawnPolicy


def test_policy_is_validated_and_backs_off_exponentially() -> None:
    policy = RespawnPolicy(max_retries=3, backoff=0.25)
    assert [policy.delay(attempt) for attempt in (1, 2, 3)] == [0.25, 0.5, 1.0]
    for bad in ({"max_retries": -1}, {"max_retries": True}, {"backoff": -1.0}, {"stable_period": 0.0}):
        with pytest.raises(ValueError):
            RespawnPolicy(**bad)


async def test_retries_then_gives_up_once_and_a_stable_run_restores_the_budget() -> None:
    spawned: list[str] = []
    gave_up: list[tuple[str, str]] = []
    respawned = asyncio.Event()

    async def spawn(name: str) -> None:
        spawned.append(name)
        respawned.set()

    respawner = Respawner(RespawnPolicy(max_retries=2, backoff=0.0, stable_period=0.2), spawn,
                          lambda name, why: gave_up.append((name, why)))
    respawner.started("c")
    for _ in range(2):
        respawned.clear()
        respawner.failed("c", "was killed by SIGKILL")
        await asyncio.wait_for(respawned.wait(), 5)
    respawner.failed("c", "was killed by SIGKILL")  # a third failure in a row: the budget is spent
    assert spawned == ["c", "c"] and gave_up == [("c", "was killed by SIGKILL")]
    assert respawner.attempts("c") == 2
    respawner.started("c")
    await asyncio.sleep(0.25)  # longer than stable_period: this is the behaviour under test
    respawned.clear()
    respawner.failed("c", "exited with code 1")
    await asyncio.wait_for(respawned.wait(), 5)
    assert respawner.attempts("c") == 1 and len(spawned) == 3
    await respawner.aclose()
    respawner.failed("c", "exited with code 1")  # closed: nothing more
    assert len(spawned) == 3


async def test_a_respawn_that_fails_counts_as_a_failure() -> None:
    gave_up: list[str] = []

    async def spawn(_name: str) -> None:
        raise RuntimeError("no luck")

    respawner = Respawner(RespawnPolicy(max_retries=2, backoff=0.0), spawn,
                          lambda _name, why: gave_up.append(why))
    respawner.failed("c", "exited with code 1")
    async with asyncio.timeout(5):
        while not gave_up:
            await asyncio.sleep(0.01)
    assert gave_up == ["could not be respawned (no luck)"]
    await respawner.aclose()
