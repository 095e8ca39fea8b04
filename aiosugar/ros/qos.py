"""QoS profiles: the reliable, volatile, keep-last profile aiosugar uses, and its JSON form.

``QoSProfile`` is rclpy's class (what ``Topic(qos_profile=...)`` and the bridge take).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .abc import Endpoint


def reliable(depth: int = 10) -> QoSProfile:
    """Reliable, volatile, keep the last ``depth`` messages (``ValueError`` unless depth > 0)."""
    if isinstance(depth, bool) or not isinstance(depth, int) or depth <= 0:
        raise ValueError(f"a history depth must be a positive int, not {depth!r}")
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def is_qos(value: Any) -> bool:
    """True for a QoS profile."""
    return isinstance(value, QoSProfile)


def qos_to_dict(qos: QoSProfile) -> dict[str, int]:
    """The history, depth, reliability and durability of ``qos`` (JSON: what crosses processes)."""
    return {"history": int(qos.history), "depth": qos.depth, "reliability": int(qos.reliability),
            "durability": int(qos.durability)}


def qos_from_dict(data: dict[str, Any]) -> QoSProfile:
    """The profile ``qos_to_dict`` described; ``ValueError`` for anything else."""
    try:
        return QoSProfile(**data)
    except (TypeError, ValueError, KeyError) as exc:
        raise ValueError(f"invalid QoS {data!r}: {exc}") from None


def matching(publishers: Sequence[Endpoint], depth: int = 10) -> QoSProfile:
    """A subscription profile that receives from every one of ``publishers``: best effort if
    any of them is, transient local only if all of them are (and there is one), keep the last
    ``depth`` messages."""
    profile = reliable(depth)
    if any(not p.reliable for p in publishers):
        profile.reliability = ReliabilityPolicy.BEST_EFFORT
    if publishers and all(p.transient_local for p in publishers):
        profile.durability = DurabilityPolicy.TRANSIENT_LOCAL
    return profile


__all__ = ["QoSProfile", "is_qos", "matching", "qos_from_dict", "qos_to_dict", "reliable"]
