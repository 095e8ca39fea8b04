"""Entity churn: servers, publishers and subscribers of other processes appear and die hundreds of
times (some killed with SIGKILL, so they die uncleanly) while a Launcher holds clients, goals and
subscriptions to them, its own entities come and go, and its action_server component is SIGKILLed
and respawned under the Monitor's action client. Nothing of ours may crash, and every call and
goal must end: answered, or with an error within its deadline."""

import asyncio
import collections
import logging
import os
import signal
import time

import pytest
from std_msgs.msg import Float64
from std_srvs.srv import Trigger
from test_msgs.action import Fibonacci

from aiosugar import BaseComponent, ComponentConfig, Launcher, actions
from aiosugar._procs import shm as _shm
from aiosugar._procs.supervision import SPAWN_ENV
from aiosugar.ros import (
    CallTimeoutError,
    GoalFailedError,
    GoalRejectedError,
    ServerLostError,
    ServiceUnavailableError,
)
from tests._support.waiting import until

#: the default; ``AIOSUGAR_CHURN_EXECUTOR=events`` runs the scenario on rclpy 7.1.6's EventsExecutor,
#: which dies with SIGSEGV here (and takes pytest with it)
EXECUTOR = os.environ.get("AIOSUGAR_CHURN_EXECUTOR", "waitset")
#: clean appear/die cycles of the peer's entities (the exec spawn mode runs fewer: only the
#: component's respawns differ)
CYCLES = 500
EXEC_CYCLES = 200
#: clean cycles of each peer process, SIGKILLed after them (its last entities die uncleanly)
PER_SEGMENT = 100
CYCLE_S = 0.1
CALL_TIMEOUT_S = 0.5
#: the bound the holder puts on a goal's result (a goal whose server died never gets one)
RESULT_TIMEOUT_S = 1.0
#: what a call or goal may end with besides its answer (``ServerLostError``: its server left the
#: graph before answering, ``GoalLostError`` among them)
EXPECTED = (CallTimeoutError, ServiceUnavailableError, ServerLostError, GoalFailedError, GoalRejectedError,
            TimeoutError)


class Spinner(BaseComponent):
    """An ``action_server`` component: ``spinner/fibonacci``, a step every 20 ms."""

    def __init__(self) -> None:
        super().__init__("spinner", config=ComponentConfig(run_type="action_server"),
                         main_action_type=Fibonacci)

    async def main_action_callback(self, goal_handle) -> Fibonacci.Result:
        sequence = [0, 1]
        for _ in range(goal_handle.request.order - 1):
            sequence.append(sequence[-1] + sequence[-2])
            goal_handle.publish_feedback(Fibonacci.Feedback(sequence=sequence))
            await asyncio.sleep(0.02)
        return Fibonacci.Result(sequence=sequence)


class Tally:
    """Started, answered and failed waits per kind; anything unexpected is kept to be reported."""

    def __init__(self) -> None:
        self.counts: collections.Counter[str] = collections.Counter()
        self.unexpected: list[str] = []

    async def wait(self, kind: str, make) -> None:
        self.counts[f"{kind} started"] += 1
        try:
            await make()
        except EXPECTED:
            self.counts[f"{kind} failed"] += 1
        except Exception as exc:  # counted as ended, and fails the test
            self.counts[f"{kind} failed"] += 1
            self.unexpected.append(f"{kind}: {exc!r}")
        else:
            self.counts[f"{kind} answered"] += 1

    def pending(self, kind: str) -> int:
        c = self.counts
        return c[f"{kind} started"] - c[f"{kind} answered"] - c[f"{kind} failed"]


@pytest.mark.slow
@pytest.mark.timeout(400)
@pytest.mark.parametrize(("spawn", "cycles"), [("fork", CYCLES), ("exec", EXEC_CYCLES)], ids=["fork", "exec"])
async def test_cycles_of_servers_and_topics_appearing_and_dying_crash_nothing_and_leave_no_wait_pending(
        spawn: str, cycles: int, peer, record, caplog: pytest.LogCaptureFixture,
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(SPAWN_ENV, spawn)
    caplog.set_level(logging.ERROR, logger="aiosugar.ros")
    segments = cycles // PER_SEGMENT
    started = time.monotonic()
    spinner = Spinner()
    launcher = Launcher(executor=EXECUTOR)
    launcher.add_pkg([spinner], multiprocessing=True)
    launcher.on_process_fail(max_retries=1000, backoff=0.05, stable_period=1.0)
    tally = Tally()
    stop = asyncio.Event()
    instances = []
    killed_peers = []
    peer_files: set[str] = set()
    local_cycles = 0
    received = 0
    async with launcher:
        node = launcher._bridge.create_node("holder")
        fast = node.client(Trigger, "/churn/fast")
        hang = node.client(Trigger, "/churn/hang")
        fib = node.action_client(Fibonacci, "/churn/fib")
        back = node.publisher("/churn/back", Float64, 10)

        def on_data(_msg: Float64) -> None:
            nonlocal received
            received += 1

        node.subscribe("/churn/data", Float64, 10, handler=on_data)

        async def calls(kind: str, client) -> None:
            while not stop.is_set():
                await tally.wait(kind, lambda: node.call(client, Trigger.Request(), timeout=CALL_TIMEOUT_S))

        async def goals(kind: str, order: int) -> None:
            async def one() -> None:
                handle = await node.send_goal(fib, Fibonacci.Goal(order=order), timeout=CALL_TIMEOUT_S)
                await asyncio.wait_for(handle.result(), RESULT_TIMEOUT_S)

            while not stop.is_set():
                await tally.wait(kind, one)

        async def component_goals() -> None:
            goal = actions.send_action_goal("spinner/fibonacci", Fibonacci, Fibonacci.Goal(order=4),
                                            timeout=CALL_TIMEOUT_S)
            while not stop.is_set():
                await tally.wait("component goal", lambda: asyncio.wait_for(launcher.execute(goal), 3.0))

        async def publish_back() -> None:
            while not stop.is_set():
                back.publish(Float64(data=2.0))
                await asyncio.sleep(0.01)

        async def local_churn() -> None:
            """The launcher's own entities come and go while its executor thread waits on them.

            On names of their own: Fast DDS 2.14 itself can crash (in EDP pairing, on a receive
            thread) when a local endpoint is deleted while a remote one on its topic is being
            discovered, whatever the executor; deleting clients of the peer's churning servers 50
            times a second hit that in about one run in five."""
            nonlocal local_cycles
            while not stop.is_set():
                sub = node.subscribe("/churn/local", Float64, 10, handler=lambda _msg: None)
                client = node.client(Trigger, "/churn/local_srv")
                action = node.action_client(Fibonacci, "/churn/local_fib")
                await asyncio.sleep(0.02)
                sub.close()
                node.rcl.destroy_client(client)
                action.destroy()
                local_cycles += 1

        async def respawns() -> None:
            while not stop.is_set():
                current = launcher._processes["spinner"]
                instances.append(current)
                await asyncio.sleep(1.2)  # goals flow to this instance, and it counts as stable
                os.kill(current.pid, signal.SIGKILL)
                await asyncio.wait_for(current.exited(), 10)
                await until(lambda c=current: launcher._processes["spinner"] is not c
                            and launcher._processes["spinner"].lifecycle_state == "active",
                            30, "spinner respawned")

        async def peers() -> None:
            for segment in range(segments):
                first = segment * PER_SEGMENT
                churn = await asyncio.to_thread(peer, "churn.py", str(first), str(first + PER_SEGMENT),
                                                str(CYCLE_S))
                await asyncio.to_thread(churn.wait_for_line, "done", 120)
                assert churn.lines[-2].startswith(f"cycle {first + PER_SEGMENT - 1} ")
                # the last servers answer (discovered, unlike most of the 0.1 s ones), then die uncleanly
                answered = tally.counts["fast call answered"], tally.counts["quick goal answered"]
                await until(lambda a=answered: tally.counts["fast call answered"] > a[0]
                            and tally.counts["quick goal answered"] > a[1], 20, "answers of the last servers")
                peer_files.update(_shm.files_of(churn.proc.pid))
                churn.proc.kill()
                assert await asyncio.to_thread(churn.proc.wait, 10) == -signal.SIGKILL
                killed_peers.append(churn.proc.pid)

        workers = [asyncio.ensure_future(w) for w in (
            calls("fast call", fast), calls("hung call", hang), goals("quick goal", 1),
            goals("endless goal", 5), component_goals(), publish_back(), local_churn(), respawns())]
        try:
            await peers()
        finally:
            stop.set()
            done, _ = await asyncio.wait(workers, timeout=30)
        for worker in done:
            worker.result()  # a worker that raised fails the test here
        assert len(done) == len(workers), "a worker did not end within 30 s of the stop"
        final = launcher._processes["spinner"]
    _shm.remove_orphans(peer_files)
    seconds = time.monotonic() - started
    counts = dict(sorted(tally.counts.items()))
    print(f"churn ({spawn}): {cycles} cycles, {segments} peers SIGKILLed, {len(instances)} component kills, "
          f"{local_cycles} local entity cycles, {received} messages, {seconds:.0f} s; {counts}")
    assert not tally.unexpected, tally.unexpected
    for kind in ("fast call", "hung call", "quick goal", "endless goal", "component goal"):
        assert tally.pending(kind) == 0, kind
        assert tally.counts[f"{kind} started"] > 0, kind
    assert tally.counts["fast call answered"] > 0 and tally.counts["quick goal answered"] > 0
    assert tally.counts["hung call failed"] == tally.counts["hung call started"]  # never answered
    assert tally.counts["component goal answered"] > 0
    assert received > 0 and local_cycles > 0 and len(killed_peers) == segments
    ends = [instance.how_it_ended for instance in instances]
    assert all(end == "was killed by SIGKILL" for end in ends), ends
    assert final.how_it_ended == "exited with code 0"
    spun = [r for r in caplog.records if "executor thread keeps running" in r.getMessage()]
    assert not spun, spun[0].getMessage()
    record(True, seconds)
