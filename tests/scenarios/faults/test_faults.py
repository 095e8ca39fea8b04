"""Fault injection with real processes: kill, stop, bad requests, bursts, hung shutdown."""

import asyncio
import json
import os
import signal
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from aiosugar_interfaces.msg import ComponentStatus
from aiosugar_interfaces.srv import ExecuteMethod
from lifecycle_msgs.msg import State
from lifecycle_msgs.srv import GetState

from aiosugar import Action, ComponentFallbacks, Event, Fallback, Launcher, RemoteActionError, Topic
from aiosugar._procs.fork_client import UNKNOWN_EXIT
from aiosugar._procs.fork_server import TEMPLATE_NAME
from tests._support.processes import children, process_name
from tests._support.waiting import until
from tests.scenarios.faults.components import Crasher, Fragile, Victim

LEVEL = Topic("level", "Float32")
BURST_SIZE = 100_000
#: reliable, and deep enough at both ends that no message is overwritten before it is taken
BURST = Topic("burst", "Float64", qos_profile=BURST_SIZE)


def vm_kib(pid: int, field: str) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise KeyError(field)


async def test_sigkill_mid_run_respawns_and_routed_events_fire_again(peer, record) -> None:
    victim = Victim()
    low = Event(LEVEL.msg.data < 10.0, name="low")
    launcher = Launcher()
    launcher.add_pkg([victim], multiprocessing=True,
                     events_actions={low: Action(victim.on_value, args=(LEVEL.msg.data,))})
    launcher.on_process_fail(max_retries=3, backoff=0.1)
    async with launcher:
        level = peer("level.py", "/level", "3.0")
        assert (await launcher.wait_for(low, 30, owner="victim")).results == [3.0]
        old = launcher._processes["victim"]
        os.kill(old.pid, signal.SIGKILL)
        await old.exited()
        killed = time.monotonic()
        await until(lambda: launcher._processes["victim"] is not old
                    and launcher._processes["victim"].lifecycle_state == "active", 20, "ACTIVE again")
        recovery = time.monotonic() - killed
        assert (await launcher.wait_for(low, 30, owner="victim")).results == [3.0]  # after recovery
        assert launcher._processes["victim"].pid != old.pid and old.how_it_ended == "was killed by SIGKILL"
        # The killed child never released the ports it used, so their owners cannot delete them:
        # the peer and then the launcher sweep them once nobody maps them, peer first (it maps
        # the launcher's ports, the launcher maps the peer's).
        level.stop()
    record(True, recovery)


async def test_a_killed_fork_server_leaves_its_children_serving_and_is_started_again(record) -> None:
    victim = Victim()
    launcher = Launcher()
    launcher.add_pkg([victim], multiprocessing=True)
    launcher.on_process_fail(max_retries=3, backoff=0.1)
    async with launcher:
        servers = [pid for pid in children(os.getpid()) if process_name(pid) == TEMPLATE_NAME]
        assert len(servers) == 1
        os.kill(servers[0], signal.SIGKILL)
        assert await launcher.execute(Action(victim.seen)) == []  # its child serves on
        old = launcher._processes["victim"]
        os.kill(old.pid, signal.SIGKILL)
        assert await asyncio.wait_for(old.exited(), 10) == UNKNOWN_EXIT  # nobody left to report how
        killed = time.monotonic()
        await until(lambda: launcher._processes["victim"] is not old
                    and launcher._processes["victim"].lifecycle_state == "active", 20, "ACTIVE again")
        recovery = time.monotonic() - killed
        assert await launcher.execute(Action(victim.seen)) == []
        assert {process_name(pid) for pid in children(os.getpid())} >= {TEMPLATE_NAME}  # a new one
    record(True, recovery)


async def test_sigstop_is_detected_by_liveness_within_the_deadline(record) -> None:
    deadline = 2.0
    victim = Victim(status_rate=2.0)
    launcher = Launcher()
    launcher.add_pkg([victim], multiprocessing=True)
    launcher.on_process_fail(max_retries=1, backoff=0.1, liveness_timeout=deadline)
    async with launcher:
        old = launcher._processes["victim"]
        os.kill(old.pid, signal.SIGSTOP)
        stopped = time.monotonic()
        await asyncio.wait_for(old.exited(), deadline + 10)  # found unresponsive and killed
        detection = time.monotonic() - stopped
        await until(lambda: launcher._processes["victim"].lifecycle_state == "active", 20, "respawned")
        assert await launcher.execute(Action(victim.seen)) == []
    assert detection <= deadline + 0.5, f"liveness took {detection:.2f} s (deadline {deadline} s)"
    record(True, detection)


async def test_invalid_lifecycle_requests_from_another_process_leave_it_serving(peer, record) -> None:
    victim = Victim()
    launcher = Launcher()
    launcher.add_pkg([victim], multiprocessing=True, activate_all_components_on_start=False)
    async with launcher:
        poker = peer("lifecycle_poker.py", "victim")
        await asyncio.to_thread(poker.wait_for_line, "done")
        assert poker.lines[1:] == ["id=99 success=False", "label=fly success=False",
                                   "id=activate success=False", "id=configure success=True",
                                   f"state={State.PRIMARY_STATE_INACTIVE}", "done"]
        assert await launcher.execute(Action(victim.start)) is True
        assert launcher._processes["victim"].lifecycle_state == "active"
    record(True, None)


async def test_bad_execute_method_requests_are_refused_and_it_keeps_serving(ros, record) -> None:
    probe = ros.create_node("probe")
    client = probe.client(ExecuteMethod, "/victim/execute_method")
    states = probe.client(GetState, "/victim/get_state")
    victim = Victim()
    launcher = Launcher()
    launcher.add_pkg([victim], multiprocessing=True)

    async def call(name: str, kwargs_json: str) -> ExecuteMethod.Response:
        return await probe.call(client, ExecuteMethod.Request(name=name, kwargs_json=kwargs_json), timeout=20)

    async with launcher:
        refusals = {("on_value", "{'value': 1}"): "invalid kwargs_json",       # malformed JSON
                    ("on_value", "[1, 2]"): "expected a JSON object",
                    ("does_not_exist", "{}"): "does not have a method",
                    ("attach", "{}"): "decorated with @component_action",     # not an action
                    ("on_value", '{"volume": 3}'): "TypeError",
                    ("on_value", json.dumps({"value": 1.0, "padding": "x" * 1_000_000})): "padding"}  # 1 MB
        for (name, kwargs_json), reason in refusals.items():
            response = await call(name, kwargs_json)
            assert not response.success and reason in response.error_msg, (name, response.error_msg)
        assert (await call("on_value", '{"value": 2.0}')).response_json == "2.0"
        assert await launcher.execute(Action(victim.seen)) == [2.0]
        state = await probe.call(states, GetState.Request(), timeout=10)
        assert state.current_state.id == State.PRIMARY_STATE_ACTIVE
    record(True, None)


@pytest.mark.timeout(300)
async def test_a_burst_of_100k_messages_loses_no_queued_trigger_and_bounds_memory(peer, record) -> None:
    victim = Victim()
    burst = Event(BURST, busy="queue", queue_size=BURST_SIZE, name="burst")  # the whole burst may wait
    launcher = Launcher()
    launcher.add_pkg([victim], multiprocessing=True, events_actions={burst: Action(victim.on_burst)})
    async with launcher:
        pid = launcher._processes["victim"].pid
        rss_before = vm_kib(pid, "VmRSS")
        talker = peer("talker.py", "/burst", str(BURST_SIZE), str(BURST_SIZE))
        await asyncio.to_thread(talker.wait_for_line, "sent", 120)
        seconds = await until_count(launcher, victim, BURST_SIZE, 120)
        peak_growth_mib = (vm_kib(pid, "VmHWM") - rss_before) / 1024
    print(f"burst: {BURST_SIZE} triggers in {seconds:.1f} s, peak RSS growth {peak_growth_mib:.1f} MiB")
    assert peak_growth_mib < 100
    record(True, seconds)


async def until_count(launcher: Launcher, victim: Victim, expected: int, timeout: float) -> float:
    start = time.monotonic()
    count = 0
    try:
        async with asyncio.timeout(timeout):
            while (count := await launcher.execute(Action(victim.counted))) < expected:
                await asyncio.sleep(0.2)
    except TimeoutError:
        raise AssertionError(f"{count} of {expected} triggers ran within {timeout} s") from None
    assert count == expected
    return time.monotonic() - start


async def test_shutdown_with_a_hung_sync_action_reaps_every_process(tmp_path: Path, record) -> None:
    victim = Victim()
    launcher = Launcher()
    launcher.add_pkg([victim], multiprocessing=True)
    marker = tmp_path / "hanging"
    async with launcher:
        pid = launcher._processes["victim"].pid
        hanging = asyncio.ensure_future(launcher.execute(Action(victim.hang, args=(str(marker),))))
        await until(marker.exists, 20, "the sync action started")
        started = time.monotonic()
    seconds = time.monotonic() - started
    hanging.cancel()
    assert not Path(f"/proc/{pid}").exists() or "zombie" in Path(f"/proc/{pid}/status").read_text()
    assert seconds < 10.0, f"shutdown took {seconds:.1f} s"  # within the launcher's grace period
    record(True, seconds)


async def test_a_crash_loop_is_given_up_after_max_retries_with_a_launcher_event(record) -> None:
    crasher = Crasher()
    gave_up: list[list[str]] = []

    async def note(components: list[str]) -> None:
        gave_up.append(list(components))

    giveup = Event(Launcher.PROCESS_GIVEUP, handle_once=True, name="given up")
    named = Action(note, args=(Launcher.PROCESS_GIVEUP.msg.src_components,))
    launcher = Launcher()
    launcher.add_pkg([crasher], multiprocessing=True, events_actions={giveup: named})
    launcher.on_process_fail(max_retries=2, backoff=0.05)
    async with launcher:
        started = time.monotonic()
        run = await launcher.wait_for(giveup, 30)
        seconds = time.monotonic() - started
        assert launcher._processes.attempts("crasher") == 2
    assert run.ok and gave_up == [["crasher"]]
    record(True, seconds)


async def report_when(launcher: Launcher, fragile: Fragile, done: Callable[[dict], bool]) -> dict:
    """The component's report once ``done(report)`` holds (20 s at most)."""
    async with asyncio.timeout(20):
        while not done(report := await launcher.execute(Action(fragile.report))):
            await asyncio.sleep(0.05)
    return report


async def test_an_action_that_raises_is_an_error_outcome_a_failure_then_healed(peer, record) -> None:
    fragile = Fragile()
    fragile.fallbacks = ComponentFallbacks(on_algorithm_fail=Fallback(Action(fragile.heal)))
    low = Event(LEVEL.msg.data < 10.0, handle_once=True, name="low")
    launcher = Launcher()
    launcher.add_pkg([fragile], multiprocessing=True,
                     events_actions={low: Action(fragile.explode, args=(LEVEL.msg.data,))})
    async with launcher:
        statuses = launcher.monitor.node.subscribe("/fragile/status", ComponentStatus, 10)
        run = asyncio.ensure_future(launcher.wait_for(low, 30, owner="fragile"))
        await asyncio.sleep(0)
        peer("level.py", "/level", "3.0")
        (outcome,) = (await run).outcomes
        assert isinstance(outcome.error, RemoteActionError) and outcome.error.kind == "ValueError"
        failed = time.monotonic()
        async with asyncio.timeout(20):
            async for status in statuses:
                if status.status == ComponentStatus.STATUS_FAILURE_ALGORITHM_LEVEL:
                    assert list(status.src_algorithms) == [outcome.action]
                    break
        report = await report_when(launcher, fragile, lambda r: r["healthy"] and r["calls"])
        healed = time.monotonic() - failed
    assert report["calls"] == ["heal"]
    record(True, healed)


async def test_a_fallback_that_always_fails_runs_its_exact_sequence_then_gives_up(record) -> None:
    fragile = Fragile()
    fragile.fallbacks = ComponentFallbacks(
        on_component_fail=Fallback([Action(fragile.fail_a), Action(fragile.fail_b)], max_retries=2),
        on_giveup=Action(fragile.give_up), rate=20.0)
    launcher = Launcher()
    launcher.add_pkg([fragile], multiprocessing=True)
    async with launcher:
        started = time.monotonic()
        await launcher.execute(Action(fragile.break_component))
        report = await report_when(launcher, fragile, lambda r: r["gave_up"] and "giveup" in r["calls"])
        seconds = time.monotonic() - started
        assert report["calls"] == ["a", "a", "b", "b", "giveup"] and not report["healthy"]
    record("gave up, as specified", seconds)  # the failure is never healed
