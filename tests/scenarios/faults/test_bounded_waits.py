"""Every wait ends: a goal or service call whose server process dies, a restart with an absurd
wait from a peer, a component process that stops answering lifecycle commands."""

import asyncio
import os
import signal
import time
from pathlib import Path

import pytest
from std_srvs.srv import Trigger
from test_msgs.action import Fibonacci

from aiosugar import Event, Launcher, Topic, actions
from aiosugar.ros import CallTimeoutError, GoalLostError, ServerLostError, ServiceUnavailableError
from tests._support.waiting import until
from tests.scenarios.faults.bounded_components import StuckOnce
from tests.scenarios.faults.components import Victim

LEVEL = Topic("level", "Float32")
#: a dead server leaves the graph when its discovery lease (5 s, FAST_DISCOVERY_PROFILE) has run
#: out, which Fast DDS checks about once per lease; the bridge looks every 0.5 s
LOST_BOUND_S = 12.0


async def kill_when(marker: Path, launcher: Launcher, name: str) -> float:
    """SIGKILL ``name``'s process once ``marker`` exists (its server holds the request)."""
    await until(marker.exists, 30, "the request reaching the server")
    process = launcher._processes[name]
    os.kill(process.pid, signal.SIGKILL)
    await process.exited()
    return time.monotonic()


@pytest.mark.slow
@pytest.mark.timeout(180)
@pytest.mark.parametrize("respawn", [True, False], ids=["respawned", "not-respawned"])
async def test_a_goal_whose_server_process_dies_ends_with_goal_lost_and_its_event_runs_again(
        peer, record, tmp_path: Path, respawn: bool) -> None:
    marker = tmp_path / "goal"
    server = StuckOnce("goalserver", str(marker))
    low = Event(LEVEL.msg.data < 10.0, busy="drop", name="low")
    goal = actions.send_action_goal("goalserver/fibonacci", Fibonacci, Fibonacci.Goal(order=2), timeout=5)
    launcher = Launcher()
    launcher.add_pkg([server], multiprocessing=True, events_actions={low: goal})
    if respawn:
        launcher.on_process_fail(max_retries=3, backoff=0.1)
    async with launcher:
        first = asyncio.ensure_future(launcher.wait_for(low, 60, owner="monitor"))
        level = peer("level.py", "/level", "3.0")
        killed = await kill_when(marker, launcher, "goalserver")
        run = await first
        lost_after = time.monotonic() - killed
        error = run.outcomes[0].error
        assert isinstance(error, GoalLostError) and "goalserver/fibonacci" in str(error), error
        assert lost_after < LOST_BOUND_S
        # the event is free again: the next triggers run (busy="drop" dropped them meanwhile)
        deadline = time.monotonic() + 40
        while True:
            run = await launcher.wait_for(low, 30, owner="monitor")
            error = run.outcomes[0].error
            if not respawn:
                assert isinstance(error, ServiceUnavailableError | CallTimeoutError), error
                break
            if run.ok:
                assert list(run.results[0].sequence) == [0, 1]
                break
            # a goal sent while the dead server still lingered on the graph went nowhere
            assert isinstance(error, CallTimeoutError | ServiceUnavailableError | GoalLostError), error
            assert time.monotonic() < deadline, "no goal succeeded on the respawned server"
        assert launcher._monitor.engine.stats(low).dropped > 0
        level.stop()
    print(f"goal lost {lost_after:.1f} s after its server was killed")
    record(True, lost_after)


@pytest.mark.slow
@pytest.mark.timeout(120)
@pytest.mark.parametrize("timeout", [None, 60.0], ids=["no-deadline", "long-deadline"])
async def test_a_service_call_whose_server_process_dies_ends_with_server_lost(
        record, tmp_path: Path, timeout: float | None) -> None:
    marker = tmp_path / "call"
    server = StuckOnce("callserver", str(marker), run_type="server")
    launcher = Launcher()
    launcher.add_pkg([server], multiprocessing=True)
    async with launcher:
        call = asyncio.ensure_future(launcher.execute(
            actions.send_srv_request("callserver/trigger", Trigger, timeout=timeout)))
        killed = await kill_when(marker, launcher, "callserver")
        with pytest.raises(ServerLostError, match="callserver/trigger"):
            await call
        lost_after = time.monotonic() - killed
    assert lost_after < LOST_BOUND_S
    print(f"call lost {lost_after:.1f} s after its server was killed")
    record(True, lost_after)


@pytest.mark.parametrize("multiprocessing", [False, True], ids=["in-process", "multiprocess"])
async def test_restart_with_an_absurd_wait_from_a_peer_is_refused_and_lifecycle_commands_answer(
        peer, record, tmp_path: Path, multiprocessing: bool) -> None:
    victim = Victim()
    launcher = Launcher()
    launcher.add_pkg([victim], multiprocessing=multiprocessing)
    async with launcher:
        fifo = tmp_path / "unused.yaml"
        os.mkfifo(fifo)
        sender = peer("hostile.py", "victim", str(fifo), "exec:restart_1e9", "exec:restart_inf")
        await asyncio.to_thread(sender.wait_for_line, "done", 60)
        replies = [line for line in sender.lines if line.startswith("exec:restart")]
        assert len(replies) == 2 and all("success=False" in r and "wait_time must be" in r for r in replies)
        host = launcher._processes["victim"] if multiprocessing else victim
        assert host.lifecycle_state == "active"
        started = time.monotonic()
        assert await asyncio.wait_for(launcher.execute(actions.restart(victim, wait_time=0.1)), 20)
        seconds = time.monotonic() - started
        assert host.lifecycle_state == "active"
    record(True, seconds)


@pytest.mark.slow
@pytest.mark.parametrize("op", ["stop", "restart"])
async def test_a_lifecycle_command_to_a_frozen_process_raises_timeout_naming_it(record, op: str) -> None:
    victim = Victim()
    launcher = Launcher()  # liveness stays off
    launcher.add_pkg([victim], multiprocessing=True)
    async with launcher:
        process = launcher._processes["victim"]
        process.command_timeout = 4.0  # activation_timeout by default (60 s)
        pid = process.pid
        os.kill(pid, signal.SIGSTOP)
        try:
            started = time.monotonic()
            action = actions.stop(victim) if op == "stop" else actions.restart(victim, wait_time=1.0)
            expected = f"component 'victim' .* did not answer the '{op}' command"
            with pytest.raises(TimeoutError, match=expected):
                await launcher.execute(action)
            seconds = time.monotonic() - started
        finally:
            os.kill(pid, signal.SIGCONT)
    deadline = 4.0 + (1.0 if op == "restart" else 0.0)
    assert deadline <= seconds < deadline + 2.0
    record(True, seconds)


@pytest.mark.slow
async def test_a_bridge_goal_and_call_to_a_killed_plain_rclpy_server_end_with_lost_errors(
        peer, ros, record) -> None:
    servers = peer("servers.py")
    node = ros.create_node("bounded_waits")
    client = node.action_client(Fibonacci, "/peer/fibonacci")
    handle = await node.send_goal(client, Fibonacci.Goal(order=100_000), timeout=10)  # 50 ms a step
    slow_client = node.client(Trigger, "/peer/slow")
    slow = asyncio.ensure_future(node.call(slow_client, Trigger.Request(), timeout=None))
    feedback = handle.feedback()
    await asyncio.wait_for(anext(feedback), 10)  # executing
    os.kill(servers.proc.pid, signal.SIGKILL)
    killed = time.monotonic()
    with pytest.raises(GoalLostError, match="/peer/fibonacci"):
        await handle.result()
    lost_after = time.monotonic() - killed
    with pytest.raises(ServerLostError, match="/peer/slow"):
        await slow
    with pytest.raises(GoalLostError):  # asked again: the same answer, at once
        await asyncio.wait_for(handle.result(), 1)
    async with asyncio.timeout(1):  # the feedback stream ends with the goal
        async for _ in feedback:
            pass
    assert lost_after < LOST_BOUND_S
    record(True, lost_after)
