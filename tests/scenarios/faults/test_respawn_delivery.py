"""Triggers the Monitor forwards to a component process survive its respawn.

A callable event polled by the Monitor (5 triggers a second, 15 in all, the last 3 once it is
back) runs a component action in a component process (flow 5 of the seed). The process is
SIGKILLed while triggers keep firing (mid-run, with triggers queued in it), respawned, and every
trigger is accounted for: with
``busy="queue"`` each runs exactly once, in order, after the component is back (the one whose run
the kill cut short runs again from its start); with ``drop`` and ``latest`` those the policy
discards while it is down are counted in the Monitor's stats of the event; a component given up on
has its triggers counted as dropped. The action writes ``start N`` / ``end N`` lines (N: the
trigger's sequence number, read from the bridge message) to a file, which outlives the process.

Routed topic events need none of this: the component evaluates them itself, so a trigger exists
only in its own process; a message published while it is dead fires nothing, and the event
fires again once it is back (``test_faults.py::test_sigkill_mid_run_respawns_and_routed_events_fire_again``).
"""

import asyncio
import os
import signal
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from std_msgs.msg import UInt64

import aiosugar._component.relay as delivery
from aiosugar import Action, BaseComponent, ComponentConfig, Event, Launcher, Topic, component_action
from aiosugar._launch.routing import bridge_topic
from tests._support.waiting import until

TRIGGERS = 15
RATE_HZ = 5.0
NAME = "ledger"


class Ledger(BaseComponent):
    """Writes ``start N`` and ``end N`` around each run of its action (``hold`` seconds apart)."""

    def __init__(self, name: str = NAME) -> None:
        super().__init__(name, config=ComponentConfig(run_type="event"))

    @component_action
    async def note(self, path: str, number: int, hold: float) -> int:
        _append(path, f"start {number}")
        if hold:
            await asyncio.sleep(hold)
        _append(path, f"end {number}")
        return number

    @component_action
    def counts(self) -> dict[str, int]:
        """Drops and coalesced triggers of its bridge events, in this process."""
        engine = self.engine
        totals = {"dropped": 0, "coalesced": 0}
        if engine is None:
            return totals
        for event, _ in self._routed:
            stats = engine.stats(event)
            totals["dropped"] += stats.dropped
            totals["coalesced"] += stats.coalesced
        return totals


def _append(path: str, line: str) -> None:
    with open(path, "a") as ledger:
        ledger.write(line + "\n")


class Firing:
    """A callable that is True ``limit`` times once armed (one trigger per poll)."""

    def __init__(self, limit: int = TRIGGERS) -> None:
        self.armed = False
        self.fired = 0
        self.limit = limit

    def __call__(self) -> bool:
        if not self.armed or self.fired >= self.limit:
            return False
        self.fired += 1
        return True


def lines(path: Path, kind: str) -> list[int]:
    if not path.exists():
        return []
    return [int(line.split()[1]) for line in path.read_text().splitlines() if line.startswith(kind + " ")]


@pytest.fixture(params=["fork", "exec"])
def spawn_mode(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    monkeypatch.setenv("AIOSUGAR_SPAWN", request.param)
    yield request.param


def system(busy: str, path: Path, hold: float, multiprocessing: bool = True, max_retries: int = 3,
           backoff: float = 0.1) -> tuple[Launcher, Event, Firing, Ledger]:
    """``backoff``: how long the process stays dead before its respawn (at least 3 triggers fire
    while it is down with 0.6 s)."""
    firing = Firing()
    event = Event(firing, check_rate=RATE_HZ, busy=busy, name=f"tick_{busy}")
    ledger = Ledger()
    number = Topic(bridge_topic(event, NAME), UInt64).msg.data  # the trigger's sequence number
    launcher = Launcher()
    launcher.add_pkg([ledger], multiprocessing=multiprocessing,
                     events_actions={event: Action(ledger.note, args=(str(path), number, hold))})
    if multiprocessing:
        launcher.on_process_fail(max_retries=max_retries, backoff=backoff)
    return launcher, event, firing, ledger


#: triggers kept for after the respawn (so some fire after it whatever the respawn takes)
AFTER = 3


async def kill_when(launcher: Launcher, check: Callable[[], bool], what: str) -> tuple[object, float]:
    await until(check, 30, what)
    old = launcher._processes[NAME]
    os.kill(old.pid, signal.SIGKILL)
    await asyncio.wait_for(old.exited(), 10)
    return old, time.monotonic()


async def back_and_fire_the_rest(launcher: Launcher, old: object, firing: Firing) -> None:
    """Once it is ACTIVE again, the last ``AFTER`` triggers may fire."""
    await back(launcher, old)
    firing.limit = TRIGGERS


async def first_run_after(path: Path, killed: float, before: int) -> float:
    """Seconds from the kill until the new process starts a forwarded trigger's run (``before``:
    the runs started when it was killed)."""
    await until(lambda: len(lines(path, "start")) > before, 30, "a run in the new process")
    return time.monotonic() - killed


async def back(launcher: Launcher, old: object) -> None:
    """Until the new process is ACTIVE and the Monitor knows it has a process again."""
    await until(lambda: launcher._processes[NAME] is not old
                and launcher._processes[NAME].lifecycle_state == "active"
                and all(link.state != "down" for link in launcher.monitor.links[NAME]), 20, "ACTIVE again")


@pytest.mark.slow
async def test_queue_every_forwarded_trigger_runs_once_in_order_across_a_respawn(
        spawn_mode: str, tmp_path: Path, record) -> None:
    path = tmp_path / "ledger.txt"
    launcher, event, firing, _ = system("queue", path, hold=0.5)
    firing.limit = TRIGGERS - AFTER

    def mid_run_with_a_queue() -> bool:  # a run in progress and two more triggers behind it
        starts, ends = lines(path, "start"), lines(path, "end")
        return len(starts) > len(ends) and firing.fired - len(ends) >= 4

    async with launcher:
        link = launcher.monitor.links[NAME][0]
        firing.armed = True
        old, killed = await kill_when(launcher, mid_run_with_a_queue, "a run under way, triggers queued")
        assert firing.fired < TRIGGERS, "the kill came after the last trigger"
        started = len(lines(path, "start"))
        interrupted = set(lines(path, "start")) - set(lines(path, "end"))
        received = link._sent - set(link._unreceived)  # in the process when it died: run or queued
        assert len(received - interrupted) >= 1, (received, interrupted)  # received, not started
        await back_and_fire_the_rest(launcher, old, firing)
        recovery = await first_run_after(path, killed, started)
        await until(lambda: len(lines(path, "end")) >= TRIGGERS, 30, f"{TRIGGERS} runs ended")
        await until(lambda: link.pending == 0, 10, "every trigger acknowledged")  # nothing resent after
        stats = launcher.monitor.engine.stats(event)
    ends, starts = lines(path, "end"), lines(path, "start")
    assert ends == list(range(1, TRIGGERS + 1)), ends
    assert interrupted and all(starts.count(n) == 2 for n in interrupted), (interrupted, starts)
    assert sorted(set(starts)) == ends and len(starts) == TRIGGERS + len(interrupted)
    assert (stats.triggers, stats.dropped, stats.coalesced) == (TRIGGERS, 0, 0)
    record(f"yes: {TRIGGERS} of {TRIGGERS} ran once, in order; 0 lost", recovery)


@pytest.mark.slow
async def test_drop_triggers_fired_while_it_is_down_are_counted_dropped(tmp_path: Path, record) -> None:
    path = tmp_path / "ledger.txt"
    launcher, event, firing, ledger = system("drop", path, hold=0.0, backoff=0.6)
    firing.limit = TRIGGERS - AFTER
    async with launcher:
        firing.armed = True
        link = launcher.monitor.links[NAME][0]  # killed between runs (a run it could not report runs again)
        old, killed = await kill_when(launcher, lambda: len(lines(path, "end")) >= 3 and link.pending == 0,
                                      "3 runs acknowledged")
        started = len(lines(path, "start"))
        fired_before = firing.fired
        stats = launcher.monitor.engine.stats(event)
        await back_and_fire_the_rest(launcher, old, firing)
        recovery = await first_run_after(path, killed, started)
        await until(lambda: stats.runs >= TRIGGERS and link.pending == 0, 30, "every trigger forwarded, done")
        here = await launcher.execute(Action(ledger.counts))
    ends = lines(path, "end")
    assert fired_before < TRIGGERS
    assert len(ends) == len(set(ends)), ends  # none twice
    assert stats.dropped > 0  # fired while it was down
    assert len(ends) + stats.dropped + here["dropped"] == TRIGGERS, (ends, stats, here)
    record("yes: each ran once or was counted dropped; 0 lost", recovery)


@pytest.mark.slow
async def test_latest_only_the_newest_trigger_fired_while_down_runs(tmp_path: Path, record) -> None:
    path = tmp_path / "ledger.txt"
    launcher, event, firing, ledger = system("latest", path, hold=0.0, backoff=0.6)
    firing.limit = TRIGGERS - AFTER
    async with launcher:
        firing.armed = True
        link = launcher.monitor.links[NAME][0]  # killed between runs (a run it could not report runs again)
        old, killed = await kill_when(launcher, lambda: len(lines(path, "end")) >= 3 and link.pending == 0,
                                      "3 runs acknowledged")
        started = len(lines(path, "start"))
        stats = launcher.monitor.engine.stats(event)
        await back_and_fire_the_rest(launcher, old, firing)
        recovery = await first_run_after(path, killed, started)
        await until(lambda: stats.runs >= TRIGGERS and link.pending == 0, 30, "every trigger forwarded, done")
        here = await launcher.execute(Action(ledger.counts))
    ends = lines(path, "end")
    assert ends == sorted(set(ends)), ends  # in order, none twice
    assert stats.coalesced > 0 and stats.dropped == 0
    assert ends[-1] == TRIGGERS  # the newest always runs
    assert len(ends) + stats.coalesced + here["coalesced"] + here["dropped"] == TRIGGERS, (ends, stats, here)
    record("yes: the newest ran, the others ran once or were counted coalesced; 0 lost", recovery)


@pytest.mark.slow
async def test_a_component_given_up_on_has_its_triggers_counted_dropped(tmp_path: Path, record) -> None:
    path = tmp_path / "ledger.txt"
    launcher, event, firing, _ = system("queue", path, hold=0.5, max_retries=0)
    async with launcher:
        firing.armed = True
        _, killed = await kill_when(launcher, lambda: len(lines(path, "start")) >= 3, "3 runs started")
        stats = launcher.monitor.engine.stats(event)
        counted = killed + await until(lambda: stats.dropped > 0, 10, "its pending triggers counted")
        seconds = counted - killed
        await until(lambda: stats.runs >= TRIGGERS, 30, "every trigger forwarded")
    ends = lines(path, "end")
    assert stats.dropped > 0
    assert len(ends) + stats.dropped == TRIGGERS, (ends, stats)
    record("gave up, as specified: each ran once or was counted dropped; 0 lost", seconds)


@pytest.mark.parametrize("busy", ["queue", "drop", "latest"])
async def test_in_process_parity_every_trigger_accounted_for(busy: str, tmp_path: Path) -> None:
    """In-process components are not respawned: the same counts without a kill (quick actions:
    the component is never busy, so every trigger runs)."""
    path = tmp_path / "ledger.txt"
    launcher, event, firing, _ = system(busy, path, hold=0.0, multiprocessing=False)
    async with launcher:
        firing.armed = True
        await until(lambda: len(lines(path, "end")) >= TRIGGERS, 30, f"{TRIGGERS} runs")
        link = launcher.monitor.links[NAME][0]
        await until(lambda: link.pending == 0, 10, "every trigger acknowledged")
        stats = launcher.monitor.engine.stats(event)
    assert lines(path, "end") == list(range(1, TRIGGERS + 1))
    assert (stats.triggers, stats.dropped, stats.coalesced) == (TRIGGERS, 0, 0)


@pytest.mark.parametrize("multiprocessing", [False, True], ids=["in-process", "multiprocess"])
async def test_triggers_forwarded_while_it_is_inactive_run_once_when_it_is_active_again(
        multiprocessing: bool, tmp_path: Path) -> None:
    """Alive but not active (stopped): the Monitor sees nothing received, probes until it is
    active again, then sends every trigger in order; none is lost, none runs twice."""
    path = tmp_path / "ledger.txt"
    launcher, event, firing, ledger = system("queue", path, hold=0.0, multiprocessing=multiprocessing)
    async with launcher:
        link = launcher.monitor.links[NAME][0]
        firing.armed = True
        await until(lambda: len(lines(path, "end")) >= 2 and link.pending == 0, 30, "2 runs acknowledged")
        assert await launcher.execute(Action(ledger.stop)) is True
        stopped_at = len(lines(path, "end"))
        await until(lambda: firing.fired >= stopped_at + 3, 30, "3 triggers while inactive")
        assert len(lines(path, "end")) == stopped_at
        assert await launcher.execute(Action(ledger.start)) is True
        await until(lambda: len(lines(path, "end")) >= TRIGGERS and link.pending == 0, 30,
                    f"{TRIGGERS} runs acknowledged")
        stats = launcher.monitor.engine.stats(event)
    assert lines(path, "end") == list(range(1, TRIGGERS + 1))
    assert (stats.dropped, stats.coalesced) == (0, 0)


async def test_a_trigger_nobody_takes_is_counted_dropped_after_the_wait_and_the_backlog_is_bounded(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture) -> None:
    """A component that never becomes active: beyond the backlog a trigger is dropped at once;
    the ones held are dropped when the wait for the component ends. Each is counted and logged."""
    monkeypatch.setattr(delivery, "BRIDGE_MATCH_TIMEOUT_S", 1.0)
    monkeypatch.setattr(delivery, "BRIDGE_BACKLOG", 4)
    path = tmp_path / "ledger.txt"
    firing = Firing()
    event = Event(firing, check_rate=50.0, busy="queue", name="unheard")
    ledger = Ledger()
    launcher = Launcher()
    launcher.add_pkg([ledger], activate_all_components_on_start=False,
                     events_actions={event: Action(ledger.note, args=(str(path), 0, 0.0))})
    async with launcher:
        link = launcher.monitor.links[NAME][0]
        stats = launcher.monitor.engine.stats(event)
        firing.armed = True
        await until(lambda: stats.runs >= TRIGGERS, 10, "every trigger forwarded")
        assert stats.dropped == TRIGGERS - 4 and link.pending == 4  # beyond the backlog: at once
        await until(lambda: link.pending == 0, 10, "the wait for the component over")
    assert stats.dropped == TRIGGERS and not path.exists()
    assert "did not take them within 1.0 s" in caplog.text
    assert "4 triggers are already waiting" in caplog.text
