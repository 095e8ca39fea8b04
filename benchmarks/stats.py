"""Latency summaries."""

from __future__ import annotations

from collections.abc import Sequence


def percentile(sorted_values: Sequence[float], q: float) -> float:
    """The ``q`` quantile (0..1) of already sorted values, nearest rank."""
    index = min(len(sorted_values) - 1, max(0, round(q * len(sorted_values)) - 1))
    return sorted_values[index]


def latency_summary(seconds: Sequence[float]) -> dict[str, float | int | None]:
    """p50, p99 and max in µs of latencies given in seconds (None when there is no sample)."""
    values = sorted(seconds)
    if not values:
        return {"samples": 0, "p50_us": None, "p99_us": None, "max_us": None}
    return {
        "samples": len(values),
        "p50_us": round(percentile(values, 0.50) * 1e6, 1),
        "p99_us": round(percentile(values, 0.99) * 1e6, 1),
        "max_us": round(values[-1] * 1e6, 1),
    }
