"""The publishing side: paced publishing from this process, or from a child process.

As a program (``python -m benchmarks.publisher [TOPIC] [--clock wall] [--stamps]``) it publishes
on ``TOPIC`` (default ``rosenv.TOPIC``) once a subscriber matched, then obeys lines ``RATE COUNT``
on stdin, answering ``SENT ELAPSED`` on stdout (followed by every stamp sent with ``--stamps``).
Messages are stamped with ``time.monotonic()``, or ``time.time()`` with ``--clock wall`` (to
compare with the wall-clock stamps of action traces).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from collections.abc import Callable, MutableSequence
from typing import Any, Protocol

import rclpy
from std_msgs.msg import Float64

from benchmarks.rosenv import QOS, REPO, TOPIC

MATCH_TIMEOUT_S = 15.0
#: what a stamp is read from, by name
CLOCKS: dict[str, Callable[[], float]] = {"monotonic": time.monotonic, "wall": time.time}


class Publisher(Protocol):
    def send(self, rate: float, count: int) -> tuple[int, float]:
        """Publish ``count`` stamped messages at ``rate`` msg/s; returns (sent, elapsed s)."""
        ...


def publish_paced(pub: Any, rate: float, count: int, clock: str = "monotonic",
                  stamps: MutableSequence[float] | None = None) -> tuple[int, float]:
    """Publish messages stamped with ``CLOCKS[clock]()``, catching up in batches when late; each
    stamp is appended to ``stamps`` when given."""
    msg = Float64()
    stamp = CLOCKS[clock]
    sent, start = 0, time.monotonic()
    while sent < count:
        due = min(count, int((time.monotonic() - start) * rate) + 1)
        while sent < due:
            msg.data = stamp()  # a float: ints passed to Float64 are corrupted
            pub.publish(msg)
            if stamps is not None:
                stamps.append(msg.data)
            sent += 1
        delay = start + sent / rate - time.monotonic()
        if sent < count and delay > 0:
            time.sleep(delay)
    return sent, time.monotonic() - start


def wait_for_match(pub: Any, topic: str = TOPIC, timeout: float = MATCH_TIMEOUT_S) -> None:
    """Return once ``pub`` (on ``topic``) sees a subscriber; raise TimeoutError after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while pub.get_subscription_count() < 1:
        if time.monotonic() > deadline:
            raise TimeoutError(f"no subscriber matched '{topic}' within {timeout} s")
        time.sleep(0.005)


class LocalPublisher:
    """Publishes from the calling thread, through a publisher of the measured process."""

    def __init__(self, pub: Any) -> None:
        wait_for_match(pub)
        self._pub = pub

    def send(self, rate: float, count: int) -> tuple[int, float]:
        return publish_paced(self._pub, rate, count)

    def close(self) -> None:
        """Nothing to release: the case owns the rclpy publisher."""


class RemotePublisher:
    """This module run in a child process (the cross-process cases), driven over stdin/stdout.

    With ``stamps`` (a list or deque), the stamps of every message sent are appended to it.
    """

    def __init__(self, topic: str = TOPIC, clock: str = "monotonic",
                 stamps: MutableSequence[float] | None = None) -> None:
        command = [sys.executable, "-m", "benchmarks.publisher", topic, "--clock", clock,
                   *(["--stamps"] if stamps is not None else [])]
        self.stamps = stamps
        self._proc = subprocess.Popen(command, cwd=REPO, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      text=True)
        if self._readline() != "ready":  # the child gives up after MATCH_TIMEOUT_S
            self.close()
            raise RuntimeError("the publisher process found no subscriber")

    def send(self, rate: float, count: int) -> tuple[int, float]:
        assert self._proc.stdin is not None
        self._proc.stdin.write(f"{rate} {count}\n")
        self._proc.stdin.flush()
        sent, elapsed, *stamps = self._readline().split()
        if self.stamps is not None:
            self.stamps += map(float, stamps)
        return int(sent), float(elapsed)

    def close(self) -> None:
        """Let the child exit at end of input; kill it (by its PID) if it does not."""
        if self._proc.stdin is not None:
            self._proc.stdin.close()
        try:
            self._proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()

    def _readline(self) -> str:
        assert self._proc.stdout is not None
        return self._proc.stdout.readline().strip()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("topic", nargs="?", default=TOPIC)
    parser.add_argument("--clock", choices=CLOCKS, default="monotonic")
    parser.add_argument("--stamps", action="store_true", help="answer every stamp sent too")
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node("bench_publisher")
    try:
        pub = node.create_publisher(Float64, args.topic, QOS)
        wait_for_match(pub, args.topic)
        print("ready", flush=True)
        for line in sys.stdin:
            rate, count = line.split()
            stamps: list[float] | None = [] if args.stamps else None
            sent, elapsed = publish_paced(pub, float(rate), int(count), args.clock, stamps)
            print(sent, elapsed, *(repr(stamp) for stamp in stamps or ()), flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
