"""What every benchmark process shares: the repository, the topic and the QoS."""

from __future__ import annotations

from pathlib import Path

from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

REPO = Path(__file__).resolve().parents[1]
TOPIC = "bench"
#: reliable, keep-last 1000: what the throughput figures assume (a consumer more than 1000
#: messages behind loses the oldest silently, so the harness counts every message)
QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1000)
