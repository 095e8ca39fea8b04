"""The publishing side: paced publishing from this process, or from a child process.

As a program (``python -m benchmarks.publisher [TOPIC]``) it publishes on ``TOPIC`` (default
``rosenv.TOPIC``) once a subscriber matched, then obeys lines ``RATE COUNT`` on stdin, answering
``SENT ELAPSED`` on stdout.
"""

from __future__ import annotations

import subprocess
import sys
import time
from typing import Any, Protocol

import rclpy
from std_msgs.msg import Float64

from benchmarks.rosenv import QOS, REPO, TOPIC

MATCH_TIMEOUT_S = 15.0


class Publisher(Protocol):
    def send(self, rate: float, count: int) -> tuple[int, float]:
        """Publish ``count`` stamped messages at ``rate`` msg/s; returns (sent, elapsed s)."""
        ...


def publish_paced(pub: Any, rate: float, count: int) -> tuple[int, float]:
    """Publish messages stamped with ``time.monotonic()``, catching up in batches when late."""
    msg = Float64()
    sent, start = 0, time.monotonic()
    while sent < count:
        due = min(count, int((time.monotonic() - start) * rate) + 1)
        while sent < due:
            msg.data = time.monotonic()  # a float: ints passed to Float64 are corrupted
            pub.publish(msg)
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
    """This module run in a child process (the cross-process cases), driven over stdin/stdout."""

    def __init__(self, topic: str = TOPIC) -> None:
        self._proc = subprocess.Popen([sys.executable, "-m", "benchmarks.publisher", topic], cwd=REPO,
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        if self._readline() != "ready":  # the child gives up after MATCH_TIMEOUT_S
            self.close()
            raise RuntimeError("the publisher process found no subscriber")

    def send(self, rate: float, count: int) -> tuple[int, float]:
        assert self._proc.stdin is not None
        self._proc.stdin.write(f"{rate} {count}\n")
        self._proc.stdin.flush()
        sent, elapsed = self._readline().split()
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
    topic = sys.argv[1] if len(sys.argv) > 1 else TOPIC
    rclpy.init()
    node = rclpy.create_node("bench_publisher")
    try:
        pub = node.create_publisher(Float64, topic, QOS)
        wait_for_match(pub, topic)
        print("ready", flush=True)
        for line in sys.stdin:
            rate, count = line.split()
            sent, elapsed = publish_paced(pub, float(rate), int(count))
            print(sent, elapsed, flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
