"""The measurement shared by every case: a case only wires ROS messages to ``Receiver.on_msg``."""

from __future__ import annotations

import resource
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from benchmarks.publisher import CLOCKS, LocalPublisher, Publisher, RemotePublisher
from benchmarks.rosenv import TOPIC
from benchmarks.stats import latency_summary

IDLE_SUBSCRIPTIONS = 10
_POLL_S = 0.01


@dataclass(frozen=True)
class Plan:
    """Sample counts and rates of one case."""

    latency_samples: int = 2500
    latency_rate: float = 500.0
    steps: tuple[int, ...] = (1000, 2000, 5000, 10000, 15000, 20000, 25000, 30000)
    step_seconds: float = 2.0
    #: zero loss means everything arrived within this long after the publisher stopped
    drain_seconds: float = 1.0
    idle_seconds: float = 5.0
    #: engine suite: the sustained-trigger case publishes at this rate for this long
    sustained_rate: float = 10000.0
    sustained_seconds: float = 10.0
    #: engine suite: messages fed per configuration and repetitions of the in-process timing
    feed_evaluations: int = 50_000
    feed_repeats: int = 3
    #: launch suite: messages per flow at ``flow_rate`` (modest: latency, not queueing), the
    #: threaded baseline's share, callable-event triggers at ``pulse_rate``, bringup repetitions,
    #: the idle window and the bare processes compared with
    flow_samples: int = 3000
    flow_rate: float = 200.0
    threaded_samples: int = 1000
    pulse_triggers: int = 500
    pulse_rate: float = 50.0
    bringup_repeats: int = 5
    bringup_components: int = 10
    launch_idle_seconds: float = 30.0
    bare_processes: int = 5

    def quick(self) -> Plan:
        return replace(self, latency_samples=500, step_seconds=0.5, idle_seconds=1.5, sustained_seconds=2.0,
                       feed_evaluations=20_000, feed_repeats=2, flow_samples=600, threaded_samples=300,
                       pulse_triggers=100, bringup_repeats=2, launch_idle_seconds=3.0, bare_processes=2)

    def flows(self, samples: int | None = None, rate: float | None = None) -> Plan:
        """Latency only (no throughput steps): ``samples`` (default ``flow_samples``) at ``rate``
        (default ``flow_rate``)."""
        return replace(self, latency_samples=samples or self.flow_samples,
                       latency_rate=rate or self.flow_rate, steps=())

    def with_low_steps(self) -> Plan:
        """For a design that cannot keep up with 500 Hz: start the steps at 100 msg/s."""
        return replace(self, steps=(100, 250, 500, *self.steps))


class Receiver:
    """Records the publish→callback latency of every message its ``on_msg`` is given; messages
    are stamped with ``publisher.CLOCKS[clock]`` (``time.monotonic()`` by default)."""

    def __init__(self, clock: str = "monotonic") -> None:
        self.latencies: list[float] = []
        self.clock = clock
        self._now = CLOCKS[clock]

    def on_msg(self, msg: Any) -> None:
        self.record(msg.data)

    def record(self, stamp: float) -> None:
        """The latency of a message stamped ``stamp`` (the clock's time at publish), now."""
        self.latencies.append(self._now() - stamp)  # list.append: safe from any thread

    def take(self) -> list[float]:
        """The latencies recorded so far; start a new record."""
        taken, self.latencies = self.latencies, []
        return taken

    def wait_for(self, count: int, timeout: float) -> int:
        """Wait until ``count`` messages arrived or ``timeout`` s passed; the number arrived."""
        deadline = time.monotonic() + timeout
        while len(self.latencies) < count and time.monotonic() < deadline:
            time.sleep(_POLL_S)
        return len(self.latencies)

    def settle(self, quiet: float = 0.5, timeout: float = 5.0) -> None:
        """Wait until no message arrived for ``quiet`` s (late ones from a lossy burst)."""
        deadline = time.monotonic() + timeout
        seen, since = len(self.latencies), time.monotonic()
        while time.monotonic() - since < quiet and time.monotonic() < deadline:
            time.sleep(_POLL_S)
            if len(self.latencies) != seen:
                seen, since = len(self.latencies), time.monotonic()


@dataclass
class Job:
    """What a case measures; ``run`` is called in a plain thread while ROS delivers to ``receiver``."""

    plan: Plan
    cross: bool = False
    idle: bool = False
    receiver: Receiver = field(default_factory=Receiver)

    @property
    def topics(self) -> list[str]:
        return [f"{TOPIC}_{i}" for i in range(IDLE_SUBSCRIPTIONS)] if self.idle else [TOPIC]

    def run(self, make_local_publisher: Callable[[], Any]) -> dict[str, Any]:
        """Measure; ``make_local_publisher`` makes a ``TOPIC`` publisher in the measured process."""
        if self.idle:
            return {"idle_cpu_pct": idle_cpu_percent(self.plan.idle_seconds),
                    "subscriptions": len(self.topics)}
        publisher = (RemotePublisher(clock=self.receiver.clock) if self.cross
                     else LocalPublisher(make_local_publisher()))
        try:
            return measure(self.receiver, publisher, self.plan)
        finally:
            publisher.close()


def burst(receiver: Receiver, publisher: Publisher, rate: float, count: int,
          drain: float) -> dict[str, Any]:
    """Publish ``count`` messages at ``rate``; count what arrived within ``drain`` s after."""
    receiver.take()
    cpu, wall = cpu_seconds(), time.monotonic()
    sent, elapsed = publisher.send(rate, count)
    received = receiver.wait_for(sent, drain)
    cpu, wall = cpu_seconds() - cpu, time.monotonic() - wall
    result = {"rate": rate, "sent": sent, "received": received, "lost": sent - received,
              "achieved_rate": round(sent / elapsed), "cpu_pct": round(100 * cpu / wall, 1)}
    if received < sent:
        receiver.settle()
    return result


def warm_up(receiver: Receiver, publisher: Publisher) -> int:
    """A few messages at 100 Hz (discovery, first-message costs); the number lost."""
    lost: int = burst(receiver, publisher, 100.0, 50, drain=5.0)["lost"]
    receiver.take()
    return lost


def latency_burst(receiver: Receiver, publisher: Publisher, plan: Plan,
                  samples: int | None = None) -> tuple[dict[str, Any], list[float]]:
    """``samples`` (default ``plan.latency_samples``) messages at ``plan.latency_rate``: the
    burst's counts and the latencies recorded."""
    result = burst(receiver, publisher, plan.latency_rate, samples or plan.latency_samples, drain=3.0)
    return result, receiver.take()


def latency_row(samples: list[float], plan: Plan, sent: int, lost: int, cpu_pct: float) -> dict[str, Any]:
    """The ``latency`` entry of a result: percentiles plus what the bursts sent and lost."""
    return {**latency_summary(samples), "rate": plan.latency_rate, "sent": sent, "lost": lost,
            "cpu_pct": cpu_pct}


def measure(receiver: Receiver, publisher: Publisher, plan: Plan) -> dict[str, Any]:
    """Latency at ``plan.latency_rate``, then throughput steps until the first loss."""
    warmup_lost = warm_up(receiver, publisher)
    latency, samples = latency_burst(receiver, publisher, plan)
    steps: list[dict[str, Any]] = []
    for rate in plan.steps:
        steps.append(burst(receiver, publisher, rate, round(rate * plan.step_seconds), plan.drain_seconds))
        if steps[-1]["lost"]:
            break
    passed = [step for step in steps if not step["lost"]]
    return {
        "latency": latency_row(samples, plan, latency["sent"], latency["lost"], latency["cpu_pct"]),
        "warmup_lost": warmup_lost,
        "zero_loss_rate": passed[-1]["rate"] if passed else 0,
        "zero_loss_achieved_rate": passed[-1]["achieved_rate"] if passed else 0,
        "first_lossy_step": steps[-1] if steps and steps[-1]["lost"] else None,
        "steps": steps,
    }


def idle_cpu_percent(seconds: float) -> float:
    """CPU time of this process (all threads) over ``seconds`` of wall time, in %."""
    time.sleep(0.5)  # let start-up work (discovery announcements) pass
    cpu, wall = cpu_seconds(), time.monotonic()
    time.sleep(seconds)
    return round(100 * (cpu_seconds() - cpu) / (time.monotonic() - wall), 2)


def cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)  # µs resolution (os.times ticks at 10 ms)
    return usage.ru_utime + usage.ru_stime
