"""The project's bars, computed from one run's results, and the markdown tables."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from benchmarks.cases import BRIDGE_EXECUTORS, BRIDGE_LOOPS, CASES

Results = dict[str, dict[str, Any]]
DEFAULT_CONFIG = ("waitset", "asyncio")


def _p50(results: Results, case_id: str) -> float | None:
    return results.get(case_id, {}).get("latency", {}).get("p50_us")


def _floor(results: Results, where: str) -> float | None:
    """The faster raw rclpy executor's p50 (the floor)."""
    values = [v for kind in ("events", "single") if (v := _p50(results, f"raw-{kind}-{where}")) is not None]
    return min(values) if values else None


def ratio(numerator: float | None, denominator: float | None) -> float | None:
    if numerator is None or denominator is None:
        return None
    return math.inf if denominator == 0 else numerator / denominator


def config_bars(results: Results, kind: str, loop: str) -> list[dict[str, Any]]:
    """The five bars for one bridge configuration (throughput figures are cross-process)."""
    bridge = f"bridge-{kind}-{loop}"
    throughput = results.get(f"{bridge}-cross", {}).get("zero_loss_rate")
    baseline = results.get("threaded-multi-cross", {}).get("zero_loss_rate")
    idle = results.get(f"{bridge}-idle", {}).get("idle_cpu_pct")
    return check_bars([
        ("same-process p50 / raw floor p50 (<= 2.0)",
         ratio(_p50(results, f"{bridge}-same"), _floor(results, "same")), lambda v: v <= 2.0),
        ("cross-process p50 / raw cross p50 (<= 1.5)",
         ratio(_p50(results, f"{bridge}-cross"), _floor(results, "cross")), lambda v: v <= 1.5),
        ("zero-loss throughput msg/s (>= 15000)", throughput, lambda v: v >= 15000),
        ("throughput / threaded baseline (>= 10x)", ratio(throughput, baseline), lambda v: v >= 10),
        ("idle CPU % with 10 subscriptions (< 1)", idle, lambda v: v < 1.0),
    ])


def check_bars(rows: list[tuple[str, float | None, Callable[[float], bool]]]) -> list[dict[str, Any]]:
    """``(name, value, check)`` rows as bar results (a missing value fails)."""
    return [{"bar": name, "value": "inf" if value == math.inf else value,  # JSON has no infinity
             "pass": value is not None and check(value)} for name, value, check in rows]


def all_bars(results: Results) -> dict[str, Any]:
    """Bars of the default configuration and of the best one (most bars passed, then cross p50)."""
    configs = {(kind, loop): config_bars(results, kind, loop)
               for kind in BRIDGE_EXECUTORS for loop in BRIDGE_LOOPS}

    def rank(config: tuple[str, str]) -> tuple[int, float]:
        cross = _p50(results, f"bridge-{config[0]}-{config[1]}-cross")
        return -sum(bar["pass"] for bar in configs[config]), cross if cross is not None else math.inf

    best = min(configs, key=rank)
    return {"default": {"config": "-".join(DEFAULT_CONFIG), "bars": configs[DEFAULT_CONFIG]},
            "best": {"config": "-".join(best), "bars": configs[best]},
            "floors_p50_us": {"same": _floor(results, "same"), "cross": _floor(results, "cross")}}


def fmt(value: Any, digits: int = 0) -> str:
    if value is None:
        return "n/a"
    return f"{value:,.{digits}f}" if isinstance(value, int | float) else str(value)


def fmt_bar(value: float | str | None) -> str:
    """Ratios and percentages with 2 decimals, rates without."""
    return fmt(value, 2 if isinstance(value, float) and value < 100 else 0)


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header),
            *("| " + " | ".join(row) + " |" for row in rows)]


def render(results: Results, bars: dict[str, Any]) -> str:
    """Markdown: latency/throughput per case, idle CPU, then the bars."""
    traffic, idle = [], []
    for case_id, case in CASES.items():
        result = results.get(case_id, {})
        if "error" in result:
            (idle if case.where == "idle" else traffic).append([case_id, "ERROR: " + result["error"][-80:]])
        elif case.where == "idle":
            idle.append([case_id, fmt(result.get("subscriptions")), fmt(result.get("idle_cpu_pct"), 2)])
        elif result:
            lat, lossy = result["latency"], result["first_lossy_step"]
            traffic.append([
                case_id, fmt(lat["p50_us"]), fmt(lat["p99_us"]), fmt(lat["max_us"]), fmt(lat["samples"]),
                f"{lat['lost']}/{lat['sent']}", fmt(lat["cpu_pct"], 1), fmt(result["zero_loss_rate"]),
                fmt(result["zero_loss_achieved_rate"]),
                f"{lossy['rate']:,}: lost {lossy['lost']}/{lossy['sent']}" if lossy else "none"])
    lines = ["## Latency (500 Hz) and zero-loss throughput (reliable, depth 1000)", ""]
    lines += table(["case", "p50 µs", "p99 µs", "max µs", "samples", "lost @500 Hz", "CPU % @500 Hz",
                    "zero-loss msg/s", "achieved pub msg/s", "first lossy step"], traffic)
    lines += ["", "## Idle CPU (no traffic)", ""]
    lines += table(["case", "subscriptions", "CPU %"], idle)
    floors = bars["floors_p50_us"]
    lines += ["", f"## Bars (raw floor p50: same-process {fmt(floors['same'])} µs, "
                  f"cross-process {fmt(floors['cross'])} µs)", ""]
    default, best = bars["default"], bars["best"]
    rows = [[d["bar"], fmt_bar(d["value"]), "PASS" if d["pass"] else "FAIL",
             fmt_bar(b["value"]), "PASS" if b["pass"] else "FAIL"]
            for d, b in zip(default["bars"], best["bars"], strict=True)]
    lines += table(["bar", f"default ({default['config']})", "", f"best ({best['config']})", ""], rows)
    return "\n".join(lines)
