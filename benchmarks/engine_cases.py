"""The engine suite: the event engine's latency, evaluation cost, sustained triggers and isolation.

Each case runs in a fresh process (see ``worker.py``) and reuses the bridge suite's pieces: the
cross-process ``RemotePublisher``, the ``Receiver`` and its bursts, the latency summaries.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import statistics
import threading
import time
from collections.abc import AsyncIterator, Awaitable, Callable, Coroutine, Iterator
from dataclasses import dataclass, field
from typing import Any

import uvloop
from std_msgs.msg import Float64

from aiosugar import Action, Event, EventEngine, EventStats, Topic
from aiosugar.ros import Bridge
from benchmarks.measure import Plan, Receiver, cpu_seconds, latency_burst, latency_row, warm_up
from benchmarks.publisher import Publisher, RemotePublisher
from benchmarks.rosenv import QOS, TOPIC

BRIDGE_TOPIC = f"{TOPIC}_bridge"
HOP_TOPIC = f"{TOPIC}_hop"
BLOCK_TOPIC = f"{TOPIC}_block"
#: events on the measured topic in the scaling case
SCALING_EVENTS = (1, 10, 100, 1000)
OTHER_TOPICS = 1000
#: messages delivered between two turns of the loop in the scaling case (conditions False; where
#: they fire, the loop turns after every message so each trigger starts its own run task)
FEED_BATCH = 50
#: the blocking action of the isolation case: its duration and how often its topic fires
BLOCK_SECONDS = 1.0
BLOCK_RATE = 2.0


def bench_topic(name: str) -> Topic:
    """A Float64 topic with the harness's QoS (reliable, depth 1000), as the bridge cases use."""
    return Topic(name, Float64, qos_profile=QOS)


def latency_coroutine(receiver: Receiver) -> Callable[[float], Coroutine[Any, Any, None]]:
    """An ``async def`` recording, at its first line, the latency of the stamp it is given."""

    async def record_latency(stamp: float) -> None:
        receiver.record(stamp)  # first line: time.monotonic() - stamp

    return record_latency


def stamp_action(receiver: Receiver, topic: Topic) -> Action:
    """An ``async def`` action recording publish→action-start latency from ``topic.msg.data``."""
    return Action(latency_coroutine(receiver), args=(topic.msg.data,))


def task_hop(receiver: Receiver) -> Callable[[Any], None]:
    """A loop-side handler that starts the latency coroutine as a plain asyncio task (a reference:
    the least any design that runs actions as tasks pays)."""
    record, loop, tasks = latency_coroutine(receiver), asyncio.get_running_loop(), set()

    def handler(msg: Any) -> None:
        task = loop.create_task(record(msg.data))
        tasks.add(task)
        task.add_done_callback(tasks.discard)

    return handler


class Counter:
    """An ``async def`` no-op action that only counts its completed runs."""

    def __init__(self) -> None:
        self.done = 0

    async def __call__(self) -> None:
        self.done += 1

    def action(self) -> Action:
        return Action(self, name="noop")


@contextlib.asynccontextmanager
async def bridge_engine(*watches: tuple[Event, Action]) -> AsyncIterator[tuple[Any, EventEngine]]:
    """A bridge node and a running engine on it watching ``watches``."""
    async with Bridge() as ros:
        node = ros.create_node("bench_engine")
        engine = EventEngine(node)
        for event, action in watches:
            engine.add(event, action)
        async with engine:
            yield node, engine


# -- latency in alternating rounds -------------------------------------------------------------


@dataclass(frozen=True)
class Phase:
    """One arm of a latency comparison: the topic published, and what runs around each burst."""

    topic: str
    #: given the burst's duration in seconds, a context manager entered around the burst
    around: Callable[[float], contextlib.AbstractContextManager[Any]] | None = None
    #: where this arm's latencies arrive (None: the receiver the arms share)
    receiver: Receiver | None = None
    #: what publishes (None: a ``RemotePublisher`` on ``topic``, shared by the arms on that topic,
    #: opened and closed here); a publisher given is the caller's to close
    publisher: Publisher | None = None


def alternating_latency(receiver: Receiver | None, plan: Plan, phases: dict[str, Phase],
                        rounds: int) -> dict[str, Any]:
    """Latency of each phase, measured in ``rounds`` alternating (ABBA) rounds so drift cancels.

    Every phase gets ``plan.latency_samples`` messages in total at ``plan.latency_rate``, each
    topic from its own publisher process. Runs in a plain thread while the loop delivers.
    """
    per_round = plan.latency_samples // rounds
    opened: dict[str, RemotePublisher] = {}
    try:
        for phase in phases.values():
            if phase.publisher is None and phase.topic not in opened:
                opened[phase.topic] = RemotePublisher(phase.topic)
        publishers = {label: phase.publisher or opened[phase.topic] for label, phase in phases.items()}
        receivers = {label: phase.receiver or receiver for label, phase in phases.items()}
        warmed: dict[int, int] = {}  # one warm-up per publisher
        for label, publisher in publishers.items():
            if id(publisher) not in warmed:
                warmed[id(publisher)] = warm_up(receivers[label], publisher)
        samples: dict[str, list[float]] = {label: [] for label in phases}
        counts = {label: {"sent": 0, "lost": 0, "cpu": []} for label in phases}
        for index in range(rounds):
            order = list(phases) if index % 2 == 0 else list(reversed(phases))
            for label in order:
                phase = phases[label]
                seconds = per_round / plan.latency_rate
                with phase.around(seconds) if phase.around else contextlib.nullcontext():
                    result, taken = latency_burst(receivers[label], publishers[label], plan, per_round)
                samples[label] += taken
                counts[label]["sent"] += result["sent"]
                counts[label]["lost"] += result["lost"]
                counts[label]["cpu"].append(result["cpu_pct"])
    finally:
        for pub in opened.values():
            pub.close()
    return {"warmup_lost": sum(warmed.values()), "rounds": rounds,
            **{label: latency_row(samples[label], plan, counts[label]["sent"], counts[label]["lost"],
                                  round(statistics.mean(counts[label]["cpu"]), 1)) for label in phases}}


async def overhead(plan: Plan) -> dict[str, Any]:
    """(1) publish → async action start through one event, vs the bridge's loop-side handler alone."""
    receiver = Receiver()
    topic = bench_topic(TOPIC)
    event = Event(topic.msg.data > -1.0, busy="queue", name="latency")
    async with bridge_engine((event, stamp_action(receiver, topic))) as (node, engine):
        node.subscribe(BRIDGE_TOPIC, Float64, QOS, handler=receiver.on_msg)
        node.subscribe(HOP_TOPIC, Float64, QOS, handler=task_hop(receiver))
        phases = {"bridge": Phase(BRIDGE_TOPIC), "engine": Phase(TOPIC), "task": Phase(HOP_TOPIC)}
        result = await asyncio.to_thread(alternating_latency, receiver, plan, phases, 4)
        stats = engine.stats(event)
        return {**result, "engine_triggers": stats.triggers, "engine_runs": stats.runs}


class BlockingFirer:
    """Publishes on ``BLOCK_TOPIC`` at ``BLOCK_RATE`` from its own process, around a burst."""

    def __init__(self) -> None:
        self.publisher = RemotePublisher(BLOCK_TOPIC)
        self.fired = 0

    @contextlib.contextmanager
    def firing(self, seconds: float) -> Iterator[None]:
        count = int(seconds * BLOCK_RATE) + 1
        thread = threading.Thread(target=self.publisher.send, args=(BLOCK_RATE, count), daemon=True)
        thread.start()
        time.sleep(0.05)  # the first blocking run has started
        try:
            yield
        finally:
            thread.join()
            self.fired += count
            time.sleep(BLOCK_SECONDS + 0.2)  # the last blocking run ends before the next phase


def block() -> None:
    """The blocking sync action (runs in a worker thread)."""
    time.sleep(BLOCK_SECONDS)


async def isolation(plan: Plan) -> dict[str, Any]:
    """(4) B's async-action latency while A's sync action blocks a worker thread, vs A idle."""
    receiver = Receiver()
    measured, blocking = bench_topic(TOPIC), bench_topic(BLOCK_TOPIC)
    event_b = Event(measured.msg.data > -1.0, busy="queue", name="measured")
    event_a = Event(blocking.msg.data > -1.0, busy="drop", name="blocking")
    async with bridge_engine((event_b, stamp_action(receiver, measured)),
                             (event_a, Action(block))) as (_, engine):
        firer = await asyncio.to_thread(BlockingFirer)
        try:
            phases = {"idle": Phase(TOPIC), "blocking": Phase(TOPIC, firer.firing)}
            result = await asyncio.to_thread(alternating_latency, receiver, plan, phases, 2)
        finally:
            await asyncio.to_thread(firer.publisher.close)
        a = engine.stats(event_a)
        return {**result, "blocking_published": firer.fired, "blocking_triggers": a.triggers,
                "blocking_runs": a.runs, "blocking_dropped": a.dropped}


# -- sustained triggers --------------------------------------------------------------------------


async def until_drained(stats: EventStats, counter: Counter, expected: int, quiet: float) -> float:
    """Wait until ``expected`` triggers have all completed, or nothing moved for ``quiet`` s;
    the seconds waited."""
    start = since = time.monotonic()
    seen = None
    while not (stats.triggers >= expected and counter.done == stats.triggers):
        if (stats.triggers, counter.done) != seen:
            seen, since = (stats.triggers, counter.done), time.monotonic()
        elif time.monotonic() - since > quiet:
            break
        await asyncio.sleep(0.01)
    return time.monotonic() - start


async def sustained(plan: Plan) -> dict[str, Any]:
    """(3) a level-triggered event, async no-op, ``busy="queue"``, at ``plan.sustained_rate``."""
    topic = bench_topic(TOPIC)
    counter = Counter()
    event = Event(topic.msg.data > -1.0, busy="queue", name="sustained")
    async with bridge_engine((event, counter.action())) as (_, engine):
        stats = engine.stats(event)
        publisher = await asyncio.to_thread(RemotePublisher, TOPIC)
        try:
            warmup, _ = await asyncio.to_thread(publisher.send, 100.0, 50)
            await until_drained(stats, counter, warmup, quiet=5.0)
            before = (stats.evaluations, stats.triggers, stats.runs, counter.done)
            cpu, wall = cpu_seconds(), time.monotonic()
            count = round(plan.sustained_rate * plan.sustained_seconds)
            sent, elapsed = await asyncio.to_thread(publisher.send, plan.sustained_rate, count)
            cpu_pct = 100 * (cpu_seconds() - cpu) / (time.monotonic() - wall)
            drain = await until_drained(stats, counter, before[1] + sent, quiet=plan.drain_seconds)
        finally:
            await asyncio.to_thread(publisher.close)
        received, triggers, runs, done = (after - first for after, first in zip(
            (stats.evaluations, stats.triggers, stats.runs, counter.done), before, strict=True))
        return {"rate": plan.sustained_rate, "seconds": plan.sustained_seconds, "published": sent,
                "achieved_rate": round(sent / elapsed), "received": received, "triggers": triggers,
                "runs": runs, "completed": done, "lost": sent - done, "dropped": stats.dropped,
                "warmup_lost": warmup - before[1], "cpu_pct": round(cpu_pct, 1),
                "drain_s": round(drain, 3)}


# -- evaluation cost per message -------------------------------------------------------------


class HandlerNode:
    """A stand-in bridge node: keeps the handlers the engine subscribes, publishes nowhere.

    Calling a kept handler is exactly what the bridge's loop-side hand-off does per message. The
    node is also its own subscription and publisher handle (``close`` and ``publish`` do nothing).
    """

    namespace = "/"
    name = "bench_engine"
    fully_qualified_name = "/bench_engine"

    def __init__(self) -> None:
        self.handlers: dict[str, Callable[[Any], None]] = {}

    def subscribe(self, topic: str, msg_type: Any, qos: Any = 10, *, handler: Any = None,
                  buffer: int = 1000) -> HandlerNode:
        self.handlers[topic] = handler
        return self

    def publisher(self, topic: str, msg_type: Any, qos: Any = 10) -> Any:
        return self

    def publish(self, msg: Any) -> None:
        """The action-trace publisher: dropped."""

    def close(self) -> None:
        """The subscription handle: nothing to release."""


@dataclass
class FeedConfig:
    """One engine with ``events`` conditions on the measured topic (and maybe on other topics)."""

    events: int
    fires: bool
    other_topics: int = 0
    via_feed: bool = False
    batch: int = FEED_BATCH
    counter: Counter = field(default_factory=Counter)
    node: HandlerNode = field(default_factory=HandlerNode)
    samples: list[float] = field(default_factory=list)

    def messages(self, plan: Plan) -> int:
        """About ``plan.feed_evaluations`` evaluations, and at least 100 messages."""
        return max(100, plan.feed_evaluations // self.events)

    def engine(self) -> EventEngine:
        topic = bench_topic(TOPIC)
        engine = EventEngine(self.node)
        for i in range(self.events):
            condition = topic.msg.data > -1.0 - i if self.fires else topic.msg.data < -1e9 - i
            engine.add(Event(condition, busy="queue"), self.counter.action())
        for i in range(self.other_topics):
            other = bench_topic(f"{TOPIC}_other_{i}")
            engine.add(Event(other.msg.data < -1e9 - i, busy="queue"), self.counter.action())
        return engine

    async def time_messages(self, engine: EventEngine, msgs: list[Any]) -> float:
        """Seconds to deliver ``msgs`` and (if they fire) complete every run.

        Messages come in batches of ``batch`` with the loop run in between, as the bridge's
        hand-off drains its inbox.
        """
        deliver = feed_by_name(engine) if self.via_feed else self.node.handlers[f"/{TOPIC}"]
        expected = self.counter.done + (len(msgs) * self.events if self.fires else 0)
        gc.collect()
        start = time.perf_counter()
        for index, msg in enumerate(msgs, 1):
            deliver(msg)
            if index % self.batch == 0:
                await asyncio.sleep(0)
        while self.counter.done < expected:
            await asyncio.sleep(0)
        return time.perf_counter() - start


def feed_by_name(engine: EventEngine) -> Callable[[Any], None]:
    """``engine.feed`` on the measured topic by name (resolves the name per message)."""
    return lambda msg: engine.feed(TOPIC, msg)


def _feed_configs() -> dict[str, FeedConfig]:
    configs = {f"false-{n}": FeedConfig(n, fires=False) for n in SCALING_EVENTS}
    configs |= {f"true-{n}": FeedConfig(n, fires=True, batch=1) for n in SCALING_EVENTS}
    configs["false-1+other-1000"] = FeedConfig(1, fires=False, other_topics=OTHER_TOPICS)
    configs["false-1-via-feed"] = FeedConfig(1, fires=False, via_feed=True)
    return configs


def linear_fit(xs: list[float], ys: list[float]) -> dict[str, float]:
    """Least-squares ``y = intercept + slope * x`` and its R²."""
    fit = statistics.linear_regression(xs, ys)
    mean = statistics.fmean(ys)
    residual = sum((y - fit.intercept - fit.slope * x) ** 2 for x, y in zip(xs, ys, strict=True))
    total = sum((y - mean) ** 2 for y in ys)
    return {"slope_us_per_event": round(fit.slope, 4), "intercept_us": round(fit.intercept, 3),
            "r2": round(1 - residual / total, 5) if total else 1.0}


async def scaling(plan: Plan) -> dict[str, Any]:
    """(2) µs per message against the number of events on the topic, in-process, interleaved.

    Every configuration is an engine of its own; messages go through the handler the engine
    subscribed (the bridge hand-off's call), and firing configurations include completing the runs.
    """
    configs = _feed_configs()
    msgs = [Float64(data=float(i % 1000) / 1000) for i in range(plan.feed_evaluations)]
    async with contextlib.AsyncExitStack() as stack:
        engines = {label: await stack.enter_async_context(config.engine())
                   for label, config in configs.items()}
        for _ in range(plan.feed_repeats):
            for label, config in configs.items():
                count = config.messages(plan)
                seconds = await config.time_messages(engines[label], msgs[:count])
                config.samples.append(seconds / count * 1e6)
    rows = {label: {"events": config.events, "other_topics": config.other_topics, "fires": config.fires,
                    "messages": config.messages(plan),
                    "us_per_msg": round(statistics.median(config.samples), 3),
                    "us_per_msg_min": round(min(config.samples), 3)}
            for label, config in configs.items()}
    fits = {kind: linear_fit([float(n) for n in SCALING_EVENTS],
                             [rows[f"{kind}-{n}"]["us_per_msg"] for n in SCALING_EVENTS])
            for kind in ("false", "true")}
    return {"repeats": plan.feed_repeats, "configs": rows, "fits": fits}


@dataclass(frozen=True)
class EngineCase:
    """One engine-suite case: an async body run on a fresh asyncio (or uvloop) loop."""

    id: str
    body: Callable[[Plan], Awaitable[dict[str, Any]]]
    loop: str = "asyncio"

    def run(self, plan: Plan) -> dict[str, Any]:
        loop_factory = uvloop.new_event_loop if self.loop == "uvloop" else None
        with asyncio.Runner(loop_factory=loop_factory) as runner:
            return runner.run(self.body(plan))  # type: ignore[arg-type]


#: every engine case, in run order, by id
ENGINE_CASES: dict[str, EngineCase] = {case.id: case for case in (
    EngineCase("engine-overhead", overhead), EngineCase("engine-overhead-uvloop", overhead, "uvloop"),
    EngineCase("engine-scaling", scaling),
    EngineCase("engine-sustained", sustained), EngineCase("engine-isolation", isolation))}
