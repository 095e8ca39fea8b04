"""The engine suite's bars, computed from one run's results, and its markdown tables."""

from __future__ import annotations

from typing import Any

from benchmarks.engine_cases import SCALING_EVENTS
from benchmarks.report import Results, check_bars, fmt, fmt_bar, ratio, table


def get_path(results: Results, case_id: str, *path: str) -> Any:
    value: Any = results.get(case_id, {})
    for key in path:
        value = value.get(key) if isinstance(value, dict) else None
    return value


def engine_bars(results: Results) -> dict[str, Any]:
    """The four bars of the engine suite (and the figures they compare)."""
    bridge_p50 = get_path(results, "engine-overhead", "bridge", "p50_us")
    engine_p50 = get_path(results, "engine-overhead", "engine", "p50_us")
    uv_bridge_p50 = get_path(results, "engine-overhead-uvloop", "bridge", "p50_us")
    uv_engine_p50 = get_path(results, "engine-overhead-uvloop", "engine", "p50_us")
    one = get_path(results, "engine-scaling", "configs", "false-1", "us_per_msg")
    others = get_path(results, "engine-scaling", "configs", "false-1+other-1000", "us_per_msg")
    r2 = get_path(results, "engine-scaling", "fits", "false", "r2")
    lost = get_path(results, "engine-sustained", "lost")
    idle_p99 = get_path(results, "engine-isolation", "idle", "p99_us")
    blocking_p99 = get_path(results, "engine-isolation", "blocking", "p99_us")
    return {"bars": check_bars([
        ("engine p50 / bridge-alone p50, cross-process (<= 1.5)", ratio(engine_p50, bridge_p50),
         lambda v: v <= 1.5),
        ("same under uvloop (the loop bringup uses) (<= 1.5)", ratio(uv_engine_p50, uv_bridge_p50),
         lambda v: v <= 1.5),
        ("1 event + 1000 on other topics / 1 event, µs per msg (<= 1.2)", ratio(others, one),
         lambda v: v <= 1.2),
        ("cost linear in events on the topic: R² of the fit, False conditions (>= 0.99)", r2,
         lambda v: v >= 0.99),
        ("lost triggers at 10,000/s sustained (== 0)", lost, lambda v: v == 0),
        ("B p99 with a blocking sync action / B idle p99 (<= 2.0)", ratio(blocking_p99, idle_p99),
         lambda v: v <= 2.0),
    ])}


def latency_rows(result: dict[str, Any], labels: dict[str, str]) -> list[list[str]]:
    return [[name, fmt(row["p50_us"]), fmt(row["p99_us"]), fmt(row["max_us"]), fmt(row["samples"]),
             f"{row['lost']}/{row['sent']}", fmt(row["cpu_pct"], 1)]
            for label, name in labels.items() if (row := result.get(label))]


def error_lines(results: Results) -> list[str]:
    return [f"- {case_id}: ERROR: {result['error'][-300:]}" for case_id, result in results.items()
            if "error" in result]


def render_engine(results: Results, bars: dict[str, Any]) -> str:
    """Markdown: latency comparisons, the scaling table and fit, the sustained run, the bars."""
    lines: list[str] = []
    if errors := error_lines(results):
        lines += ["## Errors", "", *errors, ""]
    latency_header = ["arm", "p50 µs", "p99 µs", "max µs", "samples", "lost", "CPU %"]
    overhead = results.get("engine-overhead", {})
    isolation = results.get("engine-isolation", {})
    lines += ["## (1) Publish → action start, cross-process, 500 Hz, alternating rounds", ""]
    arms = {"bridge": "bridge alone (loop-side handler)", "engine": "engine: 1 event → async action",
            "task": "reference: handler → asyncio.create_task(async action)"}
    lines += table(latency_header, latency_rows(overhead, arms))
    lines += ["", "Same, under uvloop:", ""]
    lines += table(latency_header, latency_rows(results.get("engine-overhead-uvloop", {}), arms))
    lines += ["", "## (2) Engine cost per message against events on the topic (in-process)", ""]
    configs = get_path(results, "engine-scaling", "configs") or {}
    rows = []
    for n in SCALING_EVENTS:
        false, true = configs.get(f"false-{n}", {}), configs.get(f"true-{n}", {})
        rows.append([fmt(n), fmt(false.get("us_per_msg"), 2), fmt(true.get("us_per_msg"), 1),
                     fmt(false.get("messages"))])
    for label, name in (("false-1+other-1000", "1 (+1000 events on 1000 other topics)"),
                        ("false-1-via-feed", "1, through engine.feed(name)")):
        rows.append([name, fmt(configs.get(label, {}).get("us_per_msg"), 2), "-",
                     fmt(configs.get(label, {}).get("messages"))])
    lines += table(["events on topic", "µs/msg, conditions False", "µs/msg, all fire (runs included)",
                    "messages"], rows)
    fits = get_path(results, "engine-scaling", "fits") or {}
    for kind, name in (("false", "False conditions"), ("true", "all fire")):
        if fit := fits.get(kind):
            lines.append(f"\nLinear fit, {name}: {fit['intercept_us']:.2f} µs + "
                         f"{fit['slope_us_per_event']:.3f} µs x events (R² {fit['r2']:.5f})")
    sustained = results.get("engine-sustained", {})
    lines += ["", "## (3) Sustained level-triggered event, async no-op, busy='queue'", ""]
    if "published" in sustained:
        lines += table(["target msg/s", "seconds", "published", "achieved msg/s", "received", "triggers",
                        "runs", "completed", "lost", "CPU %", "drain s"],
                       [[fmt(sustained["rate"]), fmt(sustained["seconds"], 1), fmt(sustained["published"]),
                         fmt(sustained["achieved_rate"]), fmt(sustained["received"]),
                         fmt(sustained["triggers"]), fmt(sustained["runs"]), fmt(sustained["completed"]),
                         fmt(sustained["lost"]), fmt(sustained["cpu_pct"], 1), fmt(sustained["drain_s"], 2)]])
    lines += ["", "## (4) Event B latency (async action, 500 Hz) while event A's sync action blocks", ""]
    lines += table(latency_header, latency_rows(isolation, {
        "idle": "B, A not firing", "blocking": "B, A fires every 0.5 s → time.sleep(1) in a thread"}))
    if "blocking_runs" in isolation:
        lines.append(f"\nA: {isolation['blocking_published']} published, {isolation['blocking_triggers']} "
                     f"triggers, {isolation['blocking_runs']} runs, {isolation['blocking_dropped']} dropped "
                     "(busy='drop')")
    lines += ["", "## Bars", ""]
    lines += table(["bar", "value", ""], [
        [bar["bar"], fmt_bar(bar["value"]), "PASS" if bar["pass"] else "FAIL"] for bar in bars["bars"]])
    return "\n".join(lines)
