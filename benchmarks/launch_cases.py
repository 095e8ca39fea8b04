"""The launch suite (issue 4): a launched system against plain rclpy processes, in one run.

- latency, publisher process → action start, of flow 1 (topic condition → the Monitor's
  publish_message), flow 2 (→ a component process's action) and flow 5 (callable condition → a
  component's action over the bridge topic), against the raw cross-process floor and the threaded
  baseline, both from the bridge suite (``cases.run_raw``, ``cases.run_threaded``); action starts
  come from the action traces (wall clock), so every publisher stamps with ``time.time()``;
- bringup of component processes to ACTIVE against bare rclpy processes, alternating;
- idle CPU of a launcher (its process and every component process) and the resident memory of a
  component process, against bare rclpy lifecycle-node processes, and what a loop timer at the
  callable events' default rate costs alone.

Each case runs in a worker process of its own (see ``worker.py``), like the other suites.
"""

from __future__ import annotations

import asyncio
import functools
import json
import os
import statistics
import sys
import time
from collections import deque
from collections.abc import Awaitable, Callable
from typing import Any

from aiosugar_interfaces.msg import ActionTrace

from aiosugar._engine.events import DEFAULT_CHECK_RATE
from aiosugar._launch.launcher import PROCESS_GRACE_S
from benchmarks import launch_recipe, procfs
from benchmarks.cases import raw_subscriber, run_raw, run_threaded
from benchmarks.engine_cases import EngineCase, Phase, alternating_latency
from benchmarks.launch_recipe import FLOW1, FLOW2
from benchmarks.measure import Job, Plan, Receiver, latency_burst, latency_row, warm_up
from benchmarks.publisher import RemotePublisher, publish_paced
from benchmarks.rosenv import TOPIC

#: alternating rounds of flows 1 and 2
FLOW_ROUNDS = 4
#: a trace topic not seen within this long fails the case
TRACE_MATCH_TIMEOUT_S = 15.0
#: discovery and start-up work that passes before an idle window opens
IDLE_SETTLE_S = 1.0
THREADED_OUTPUT = f"{TOPIC}_threaded_alarm"
#: the raw floor measured alternating with flows 1 and 2
RAW_TOPIC = f"{TOPIC}_raw"
#: the variable that points Fast DDS at the test suite's discovery profile
PROFILE_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
#: the idle recipe gets longer than its launcher's own grace and SIGTERM wait to shut down
RECIPE_STOP_GRACE_S = PROCESS_GRACE_S + 5.0

_BARE = """
import sys, rclpy
from rclpy.executors import ExternalShutdownException
{imports}
rclpy.init()
node = {create}(sys.argv[1])
try:
    print("ready", flush=True)
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""
#: the bringup baseline: a bare rclpy process with one node, spinning
BARE_NODE = _BARE.format(imports="", create="rclpy.create_node")
#: the memory and idle baseline: a bare rclpy process with one lifecycle node, spinning
BARE_LIFECYCLE_NODE = _BARE.format(imports="from rclpy.lifecycle import LifecycleNode",
                                   create="LifecycleNode")

#: the polling floor: uvloop running nothing but a loop timer at ``argv[1]`` Hz, what any poll at
#: that rate costs on this machine before it does any work
TIMER_FLOOR = """
import asyncio, contextlib, sys, uvloop
period = 1.0 / float(sys.argv[1])
async def main():
    loop = asyncio.get_running_loop()
    def tick():
        loop.call_later(period, tick)
    loop.call_later(period, tick)
    print("ready", flush=True)
    await asyncio.Future()
with contextlib.suppress(KeyboardInterrupt):
    uvloop.run(main())
"""


class Pulse:
    """A callable condition that is True once per ``arm()`` (from any thread), noting the
    wall-clock time it said so in ``true_at``."""

    def __init__(self) -> None:
        self._armed: deque[None] = deque()
        self.true_at: deque[float] = deque()

    def arm(self) -> None:
        self._armed.append(None)

    def __call__(self) -> bool:
        try:
            self._armed.popleft()
        except IndexError:
            return False
        self.true_at.append(time.time())
        return True


class PulsePublisher:
    """Arms a ``Pulse`` as a publisher publishes (paced, from the calling thread), at most at
    ``max_rate`` so that every arm is a poll of its own (below the event's check rate)."""

    def __init__(self, pulse: Pulse, max_rate: float) -> None:
        self._pulse = pulse
        self._max_rate = max_rate

    def send(self, rate: float, count: int) -> tuple[int, float]:
        return publish_paced(self, min(rate, self._max_rate), count)

    def publish(self, _msg: Any) -> None:
        self._pulse.arm()


def wall_seconds(stamp: Any) -> float:
    """A ``builtin_interfaces/Time`` in seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


class TraceReceiver(Receiver):
    """Publish → action start latencies of one event's action, from its action traces.

    The latency is the trace's start (wall clock) less the stamp the action returned (it returns
    the stamp it is given: flow 2) or, with ``stamps``, less the stamp at the same position
    there (runs of a ``busy="queue"`` event start in the order of their triggers: flows 1 and 5;
    after a loss the latest of each are paired). Every start is also kept, in order, in ``starts``.
    """

    def __init__(self, stamps: deque[float] | None = None) -> None:
        super().__init__("wall")
        self.stamps = stamps
        self.starts: list[float] = []

    def on_trace(self, msg: Any) -> None:
        start = wall_seconds(msg.start)
        self.starts.append(start)
        self.latencies.append(start if self.stamps is not None else start - json.loads(msg.result_json))

    def take(self) -> list[float]:
        taken = super().take()
        if self.stamps is None:
            return taken
        stamps = [self.stamps.popleft() for _ in range(len(self.stamps))]
        paired = min(len(taken), len(stamps))
        starts, stamps = taken[len(taken) - paired:], stamps[len(stamps) - paired:]
        return [start - stamp for start, stamp in zip(starts, stamps, strict=True)]


class Traces:
    """The action traces of some owners, handed by event name to a handler each."""

    def __init__(self, node: Any, handlers: dict[str, dict[str, Callable[[Any], None]]]) -> None:
        """``handlers``: owner (node name) → event name → handler of its traces."""
        self.topics = [f"/{owner}/action_trace" for owner in handlers]
        self._node = node
        self._subscriptions = [
            node.subscribe(topic, ActionTrace, 1000, handler=functools.partial(self._on_trace, by_event))
            for topic, by_event in zip(self.topics, handlers.values(), strict=True)]

    @staticmethod
    def _on_trace(by_event: dict[str, Callable[[Any], None]], msg: Any) -> None:
        if (handler := by_event.get(msg.event)) is not None:
            handler(msg)

    async def seen(self, timeout: float = TRACE_MATCH_TIMEOUT_S) -> None:
        """Until every trace topic has a publisher this node has discovered."""
        async with asyncio.timeout(timeout):
            while any(self._node.rcl.count_publishers(topic) < 1 for topic in self.topics):
                await asyncio.sleep(0.01)

    def close(self) -> None:
        for subscription in self._subscriptions:
            subscription.close()


# -- latency ----------------------------------------------------------------------------------------


def floor_job(plan: Plan, samples: int | None = None) -> Job:
    """A cross-process latency job at the flows' rate, wall-clock stamps, no throughput steps."""
    return Job(plan.flows(samples), cross=True, receiver=Receiver("wall"))


async def raw_floor(executor: str, plan: Plan) -> dict[str, Any]:
    """Plain rclpy publisher process → plain rclpy subscriber process (this one), the callback."""
    return run_raw(executor, floor_job(plan))


async def threaded(output_topic: str | None, plan: Plan) -> dict[str, Any]:
    """The threaded baseline in a process of its own: its action starts (flow 1: the action then
    publishes, as the original Monitor's publish_message; flow 2: a method call)."""
    return run_threaded(floor_job(plan, plan.threaded_samples), output_topic)


def callable_flow(receiver: TraceReceiver, pulse: PulsePublisher, bridge_starts: dict[int, float],
                  plan: Plan) -> dict[str, Any]:
    """Flow 5 (in a plain thread): callable True → component action start, and the bridge hop
    (the Monitor's bridge signal start → the component's action start, by sequence number)."""
    warmup_lost = warm_up(receiver, pulse)
    first = len(receiver.starts)
    result, samples = latency_burst(receiver, pulse, plan)
    starts = receiver.starts[first:]
    # the n-th run of the component's action answers the bridge signal number n
    hops = [start - bridge_starts[seq] for seq, start in enumerate(starts, first + 1) if seq in bridge_starts]
    signals = len(bridge_starts) - first  # "lost": signals no run of the component answered
    return {"warmup_lost": warmup_lost,
            "true_to_start": latency_row(samples, plan, result["sent"], result["lost"], result["cpu_pct"]),
            "hop": latency_row(hops, plan, signals, signals - len(hops), result["cpu_pct"])}


async def flows(plan: Plan) -> dict[str, Any]:
    """Flows 1 and 2 and the raw floor in alternating rounds, then flow 5, through one launched
    system. The floor's plain rclpy subscriber lives in this process, beside the Monitor: the
    ratios of flows 1 and 2 compare rounds interleaved with theirs, not a case run minutes apart
    (the machine drifts between cases)."""
    raw = Receiver("wall")
    with raw_subscriber("events", [RAW_TOPIC], raw.on_msg):
        return await _flows(plan, raw)


async def _flows(plan: Plan, raw: Receiver) -> dict[str, Any]:
    pulse = Pulse()
    launcher, stamper, events = launch_recipe.flows_recipe(pulse)
    flow1_stamps: deque[float] = deque()
    flow1, flow2, flow5 = TraceReceiver(flow1_stamps), TraceReceiver(), TraceReceiver(pulse.true_at)
    bridge_starts: dict[int, float] = {}

    def on_signal(msg: Any) -> None:  # the bridge action returns the signal's sequence number
        bridge_starts[json.loads(msg.result_json)] = wall_seconds(msg.start)

    started = time.monotonic()
    async with launcher:
        bringup_s = time.monotonic() - started
        assert launcher.monitor is not None
        traces = Traces(launcher.monitor.node, {
            "monitor": {"flow1": flow1.on_trace, "flow5": on_signal},
            stamper.node_name: {"flow2": flow2.on_trace, f"flow5@{stamper.node_name}": flow5.on_trace}})
        publishers: list[RemotePublisher] = []
        try:
            await traces.seen()
            publishers += [await asyncio.to_thread(RemotePublisher, FLOW1.name, "wall", flow1_stamps),
                           await asyncio.to_thread(RemotePublisher, FLOW2.name, "wall"),
                           await asyncio.to_thread(RemotePublisher, RAW_TOPIC, "wall")]
            phases = {"flow1": Phase(FLOW1.name, receiver=flow1, publisher=publishers[0]),
                      "flow2": Phase(FLOW2.name, receiver=flow2, publisher=publishers[1]),
                      "raw": Phase(RAW_TOPIC, receiver=raw, publisher=publishers[2])}
            result = await asyncio.to_thread(alternating_latency, None, plan.flows(), phases, FLOW_ROUNDS)
            pulse_plan = plan.flows(plan.pulse_triggers, plan.pulse_rate)
            result["flow5"] = await asyncio.to_thread(
                callable_flow, flow5, PulsePublisher(pulse, plan.pulse_rate), bridge_starts, pulse_plan)
            # flow 2 again at flow 5's rate: a direct cross-process hop at the same (lower) rate
            counts, samples = await asyncio.to_thread(latency_burst, flow2, publishers[1], pulse_plan)
            result["flow2_at_pulse_rate"] = latency_row(samples, pulse_plan, counts["sent"], counts["lost"],
                                                        counts["cpu_pct"])
            engine = launcher.monitor.engine
            result["monitor_stats"] = {name: {"triggers": engine.stats(events[name]).triggers,
                                              "runs": engine.stats(events[name]).runs,
                                              "dropped": engine.stats(events[name]).dropped}
                                       for name in ("flow1", "flow5")}
        finally:
            for publisher in publishers:
                await asyncio.to_thread(publisher.close)
            traces.close()
    return {**result, "bringup_s": round(bringup_s, 3)}


# -- bringup ------------------------------------------------------------------------------------


async def time_launcher(components: int) -> dict[str, Any]:
    """Seconds from ``async with launcher:`` entry to its return, ``components`` component
    processes; their resident memory and CPU seconds once ACTIVE; the seconds the exit took."""
    launcher = launch_recipe.bringup_recipe(components)
    started = time.monotonic()
    await launcher.start()
    try:
        up = time.monotonic() - started
        children, servers = procfs.component_processes(os.getpid())
        rss, cpu = procfs.values(children, procfs.rss_kib), procfs.values(children, procfs.cpu_ticks)
        server_cpu = procfs.values(servers, procfs.cpu_ticks)
    finally:
        stopping = time.monotonic()
        await launcher.aclose()
    return {"up_s": up, "down_s": time.monotonic() - stopping, "rss_kib": rss, "cpu_ticks": cpu,
            "fork_server_cpu_ticks": sum(server_cpu)}


async def time_bare(processes: int) -> dict[str, Any]:
    """Seconds from spawning ``processes`` bare rclpy processes (one node each) to all ready."""
    started = time.monotonic()
    spawned = await procfs.start_all(processes, BARE_NODE, "bare_node")
    try:
        await asyncio.gather(*(child.ready() for child in spawned))
        up = time.monotonic() - started
        cpu = procfs.values((child.pid for child in spawned), procfs.cpu_ticks)
    finally:
        stopping = time.monotonic()
        await procfs.stop_all(spawned)
    return {"up_s": up, "down_s": time.monotonic() - stopping, "cpu_ticks": cpu}


async def bringup(plan: Plan) -> dict[str, Any]:
    """``bringup_repeats`` rounds, the order alternating: launcher first, then bare first."""
    arms: dict[str, Callable[[int], Awaitable[dict[str, Any]]]] = {"launcher": time_launcher,
                                                                   "bare": time_bare}
    runs: dict[str, list[dict[str, Any]]] = {label: [] for label in arms}
    for index in range(plan.bringup_repeats):
        for label in list(arms) if index % 2 == 0 else list(reversed(arms)):
            runs[label].append(await arms[label](plan.bringup_components))
    result: dict[str, Any] = {"processes": plan.bringup_components, "repeats": plan.bringup_repeats}
    for label, timed in runs.items():
        ticks = [tick for run in timed for tick in run["cpu_ticks"]]
        result[label] = {"up_s": [round(run["up_s"], 3) for run in timed],
                         "down_s": [round(run["down_s"], 3) for run in timed],
                         "median_up_s": round(statistics.median(run["up_s"] for run in timed), 3),
                         "cpu_s_per_process": round(statistics.median(ticks) / procfs.CLOCK_TICKS, 3)
                         if ticks else None}
    rss = [kib for run in runs["launcher"] for kib in run["rss_kib"]]
    result["launcher"]["component_rss_kib_median"] = statistics.median(rss) if rss else None
    result["launcher"]["fork_server_cpu_s"] = round(statistics.median(
        run["fork_server_cpu_ticks"] for run in runs["launcher"]) / procfs.CLOCK_TICKS, 3)
    return result


# -- idle CPU and memory --------------------------------------------------------------------------


async def idle_window(pids: list[int], plan: Plan) -> dict[str, Any]:
    """CPU % of one core of each of ``pids`` over ``plan.launch_idle_seconds``, after a settle."""
    await asyncio.sleep(IDLE_SETTLE_S)
    cpu = await procfs.cpu_percent(pids, plan.launch_idle_seconds)
    return {"seconds": plan.launch_idle_seconds, "cpu_pct_total": round(sum(cpu.values()), 3),
            "cpu_pct": [cpu.get(pid) for pid in pids]}


def discovery(profile: bool) -> str:
    """Use the test suite's fast-discovery profile (``profile``) or Fast DDS's own discovery
    defaults, as a deployment would, for the processes started from here on."""
    if profile:
        return "test profile"
    os.environ.pop(PROFILE_ENV, None)
    return "Fast DDS defaults"


async def idle_launcher(run_type: str, check_rate: float | None, plan: Plan, profile: bool = True,
                        callables: bool = True) -> dict[str, Any]:
    """The idle recipe in a process of its own: the CPU of it and of its component processes,
    and their resident memory once ACTIVE."""
    how = discovery(profile)
    argv = [sys.executable, "-m", "benchmarks.launch_recipe", "--run-type", run_type,
            *(["--check-rate", str(check_rate)] if check_rate else []),
            *([] if callables else ["--no-callables"])]
    recipe = await procfs.Spawned.start(argv)
    watched: dict[int, int] = {}
    try:
        await recipe.ready()
        below, servers = procfs.component_processes(recipe.pid)
        components = {pid: ticks for pid in below if (ticks := procfs.start_time(pid)) is not None}
        watched = {**components, **{pid: ticks for pid in servers
                                    if (ticks := procfs.start_time(pid)) is not None}}
        rss = procfs.values(components, procfs.rss_kib)
        pss = procfs.values(components, procfs.pss_kib)
        window = await idle_window([recipe.pid, *components, *servers], plan)
        rss_after = procfs.values(components, procfs.rss_kib)
        launcher_rss = procfs.rss_kib(recipe.pid)
    finally:
        stopping = time.monotonic()
        exit_code = await recipe.stop(RECIPE_STOP_GRACE_S)
        stop_s = time.monotonic() - stopping
        leftovers = await procfs.end_leftovers(watched)  # a recipe killed leaves its children
    return {"run_type": run_type, "check_rate": check_rate or "default", "discovery": how,
            "callables": callables, "components": len(components), "fork_servers": len(servers),
            "events": 2 * launch_recipe.IDLE_COMPONENTS, **window,
            "launcher_cpu_pct": window["cpu_pct"][0], "component_rss_kib": rss, "component_pss_kib": pss,
            "component_rss_kib_after": rss_after, "launcher_rss_kib": launcher_rss, "exit_code": exit_code,
            "stop_s": round(stop_s, 2), "leftover_components_signalled": leftovers}


async def idle_bare(plan: Plan, profile: bool = True) -> dict[str, Any]:
    """Bare rclpy processes as many as the idle launcher's: one node (its main process) and
    lifecycle nodes (its components); their CPU and the lifecycle nodes' resident memory."""
    how = discovery(profile)
    spawned = [*await procfs.start_all(1, BARE_NODE, "bare_main"),
               *await procfs.start_all(launch_recipe.IDLE_COMPONENTS, BARE_LIFECYCLE_NODE, "bare_lifecycle")]
    try:
        await asyncio.gather(*(child.ready() for child in spawned))
        lifecycle = [child.pid for child in spawned[1:]]
        rss = procfs.values(lifecycle, procfs.rss_kib)
        pss = procfs.values(lifecycle, procfs.pss_kib)
        window = await idle_window([child.pid for child in spawned], plan)
        rss_after = procfs.values(lifecycle, procfs.rss_kib)
    finally:
        await procfs.stop_all(spawned)
    return {"processes": len(spawned), "discovery": how, **window, "lifecycle_rss_kib": rss,
            "lifecycle_pss_kib": pss,
            "lifecycle_rss_kib_after": rss_after}


async def idle_timer_floor(plan: Plan) -> dict[str, Any]:
    """The CPU of a process whose loop only ticks at the callable events' default check rate."""
    child = await procfs.Spawned.python(TIMER_FLOOR, str(DEFAULT_CHECK_RATE))
    try:
        await child.ready()
        window = await idle_window([child.pid], plan)
    finally:
        await child.stop()
    return {"rate_hz": DEFAULT_CHECK_RATE, **window}


#: every launch case, in run order, by id
LAUNCH_CASES: dict[str, EngineCase] = {case.id: case for case in (
    EngineCase("launch-raw-events", functools.partial(raw_floor, "events")),
    EngineCase("launch-raw-single", functools.partial(raw_floor, "single")),
    EngineCase("launch-flows", flows, "uvloop"),
    EngineCase("launch-threaded-flow1", functools.partial(threaded, THREADED_OUTPUT)),
    EngineCase("launch-threaded-flow2", functools.partial(threaded, None)),
    EngineCase("launch-bringup", bringup, "uvloop"),
    EngineCase("launch-idle", functools.partial(idle_launcher, "timed", None)),
    EngineCase("launch-idle-event", functools.partial(idle_launcher, "event", None)),
    EngineCase("launch-idle-event-10hz", functools.partial(idle_launcher, "event", 10.0)),
    EngineCase("launch-idle-bare", idle_bare),
    EngineCase("launch-idle-defaults", functools.partial(idle_launcher, "timed", None, profile=False)),
    EngineCase("launch-idle-bare-defaults", functools.partial(idle_bare, profile=False)),
    EngineCase("launch-idle-topics-defaults",
               functools.partial(idle_launcher, "timed", None, profile=False, callables=False)),
    EngineCase("launch-idle-timer-floor", idle_timer_floor))}
