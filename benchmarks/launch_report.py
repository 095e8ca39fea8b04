"""The launch suite's bars, computed from one run's results, and its markdown tables."""

from __future__ import annotations

import statistics
from typing import Any

from benchmarks.engine_report import error_lines, get_path, latency_rows
from benchmarks.report import Results, check_bars, fmt, fmt_bar, ratio, table

FLOOR_CASES = {"events": "launch-raw-events", "single": "launch-raw-single"}
IDLE_CASES = {"launch-idle": "launcher, defaults (timed components at 100 Hz, callables at 100 Hz)",
              "launch-idle-event": "launcher, run_type='event' components, callables at 100 Hz",
              "launch-idle-event-10hz": "launcher, run_type='event' components, callables at 10 Hz",
              "launch-idle-bare": "bare rclpy: 1 node + 5 lifecycle-node processes (spinning)",
              "launch-idle-defaults": "launcher, defaults, Fast DDS's default discovery (no test profile)",
              "launch-idle-bare-defaults": "bare rclpy, 1 + 5 processes, Fast DDS's default discovery",
              "launch-idle-topics-defaults": "launcher, 10 topic events (none polled), Fast DDS's default "
                                             "discovery",
              "launch-idle-timer-floor": "a uvloop process ticking a loop timer at 100 Hz, nothing else"}
#: the bare floor of each launcher case, same discovery
IDLE_FLOORS = {"launch-idle": "launch-idle-bare", "launch-idle-event": "launch-idle-bare",
               "launch-idle-event-10hz": "launch-idle-bare",
               "launch-idle-defaults": "launch-idle-bare-defaults",
               "launch-idle-topics-defaults": "launch-idle-bare-defaults"}


def _median(values: list[float] | None) -> float | None:
    return statistics.median(values) if values else None


def _rss(results: Results) -> tuple[float | None, float | None]:
    """Median RSS (KiB) of a component process once ACTIVE, and of a bare lifecycle-node process."""
    return (_median(get_path(results, "launch-idle", "component_rss_kib")),
            _median(get_path(results, "launch-idle-bare", "lifecycle_rss_kib")))


def launch_bars(results: Results) -> dict[str, Any]:
    """The bars of issue 4 (and the figures they compare)."""
    floor = get_path(results, "launch-flows", "raw", "p50_us")  # measured alternating with flows 1, 2
    flow1 = get_path(results, "launch-flows", "flow1", "p50_us")
    flow2 = get_path(results, "launch-flows", "flow2", "p50_us")
    hop = get_path(results, "launch-flows", "flow5", "hop", "p50_us")
    launcher_up = get_path(results, "launch-bringup", "launcher", "median_up_s")
    bare_up = get_path(results, "launch-bringup", "bare", "median_up_s")
    idle = get_path(results, "launch-idle-topics-defaults", "cpu_pct_total")
    component_rss, bare_rss = _rss(results)
    return {"floor_p50_us": floor, "bars": check_bars([
        ("flow 1 p50 (topic condition → Monitor publish_message) / raw cross-process floor p50, "
         "alternating rounds (<= 1.5)",
         ratio(flow1, floor), lambda v: v <= 1.5),
        ("flow 2 p50 (topic condition → component-process action) / raw floor p50 (<= 1.5)",
         ratio(flow2, floor), lambda v: v <= 1.5),
        ("flow 5 bridge hop p50, Monitor bridge(...) start → component action start, µs (<= 1000)",
         hop, lambda v: v <= 1000),
        ("bringup, 10 component processes to ACTIVE / 10 bare rclpy processes ready, medians (<= 1.3)",
         ratio(launcher_up, bare_up), lambda v: v <= 1.3),
        ("idle CPU % of one core, launcher + 5 component processes, 10 topic events, no traffic, "
         "Fast DDS's default discovery as deployed (< 1)", idle, lambda v: v < 1.0),
        ("RSS per component process / bare lifecycle-node process, medians (<= 1.2)",
         ratio(component_rss, bare_rss), lambda v: v <= 1.2),
    ])}


def _latency_table(results: Results, floor: float | None) -> list[str]:
    flows = results.get("launch-flows", {})
    rows = {f"raw-{kind}": get_path(results, case, "latency") for kind, case in FLOOR_CASES.items()}
    rows |= {"raw-paired": flows.get("raw"), "flow1": flows.get("flow1"), "flow2": flows.get("flow2"),
             "flow5": get_path(results, "launch-flows", "flow5", "true_to_start"),
             "hop": get_path(results, "launch-flows", "flow5", "hop"),
             "flow2-slow": flows.get("flow2_at_pulse_rate"),
             "threaded-flow1": get_path(results, "launch-threaded-flow1", "latency"),
             "threaded-flow2": get_path(results, "launch-threaded-flow2", "latency")}
    labels = {"raw-events": "raw floor: rclpy pub process → rclpy sub process (EventsExecutor)",
              "raw-single": "raw floor, SingleThreadedExecutor",
              "raw-paired": "raw floor (EventsExecutor) in the Monitor's process, between flows 1 and 2",
              "flow1": "flow 1: topic condition → Monitor publish_message (Monitor trace)",
              "flow2": "flow 2: topic condition → component-process action (component trace)",
              "flow5": "flow 5: callable True → component action start (50 Hz)",
              "hop": "flow 5 bridge hop: Monitor bridge(...) start → component action start",
              "flow2-slow": "flow 2 at flow 5's rate (50 Hz), for reference",
              "threaded-flow1": "threaded baseline, flow 1 (action publishes), for comparison",
              "threaded-flow2": "threaded baseline, flow 2 (action), for comparison"}
    present = {label: row for label, row in rows.items() if row}
    header = ["arm", "p50 µs", "p99 µs", "max µs", "samples", "lost/sent", "CPU % (measuring process)"]
    rate = fmt(get_path(results, "launch-flows", "flow1", "rate"))
    lines = [f"## (1) Publisher process → action start ({rate} Hz unless noted; raw floor p50 "
             f"{fmt(floor)} µs)", ""]
    lines += table(header, latency_rows(present, labels))
    if stats := flows.get("monitor_stats"):
        lines.append("\nMonitor engine counts (warm-ups included): " + ", ".join(
            f"{name}: {s['triggers']} triggers, {s['runs']} runs, {s['dropped']} dropped"
            for name, s in stats.items()))
    return lines


def _bringup_table(results: Results) -> list[str]:
    bringup = results.get("launch-bringup", {})
    names = {"launcher": "Launcher: `async with launcher:` entry → return (components ACTIVE)",
             "bare": "bare: spawn → every `rclpy.init(); create_node()` process printed ready"}
    rows = [[name, ", ".join(fmt(v, 2) for v in arm["up_s"]), fmt(arm["median_up_s"], 2),
             ", ".join(fmt(v, 2) for v in arm["down_s"]), fmt(arm.get("cpu_s_per_process"), 2)]
            for label, name in names.items() if (arm := bringup.get(label))]
    lines = [f"## (2) Bringup of {fmt(bringup.get('processes'))} processes, {fmt(bringup.get('repeats'))} "
             "alternating repeats", ""]
    if (server := bringup.get("launcher", {}).get("fork_server_cpu_s")) is not None:
        lines += [f"The launcher's fork server, once per bringup: {fmt(server, 2)} CPU s (median).", ""]
    return lines + table(["arm", "runs s", "median s", "shutdown s", "CPU s per process at ready"], rows)


def _idle_table(results: Results) -> list[str]:
    rows = []
    for case, name in IDLE_CASES.items():
        if not (result := results.get(case)) or "error" in result:
            continue
        cpu = result["cpu_pct"]
        stop = (f"{fmt(result['stop_s'], 1)} s, exit {result['exit_code']}, "
                f"{len(result['leftover_components_signalled'])} left over") if "stop_s" in result else "-"
        floor = get_path(results, IDLE_FLOORS[case], "cpu_pct_total") if case in IDLE_FLOORS else None
        above = None if floor is None else result["cpu_pct_total"] - floor
        rows.append([name, fmt(result["seconds"], 0), fmt(result["cpu_pct_total"], 2), fmt(above, 2),
                     fmt(cpu[0], 2), ", ".join(fmt(v, 2) for v in cpu[1:]), stop])
    lines = ["## (3) Idle CPU, % of one core (utime+stime from /proc, no traffic)", "",
             "The bar is judged on 10 topic events with the discovery a deployment runs. Callable",
             "events are polled, so they are load of their own: a loop timer at their default 100 Hz",
             "costs the timer-floor row on its own, on top of the bare floor. The test suite's",
             "fast-discovery profile costs the bare processes alone about 1 %.", ""]
    return lines + table(["processes", "window s", "total %", "above bare floor %", "main process %",
                          "each other process %", "recipe shutdown"], rows)


def _rss_table(results: Results) -> list[str]:
    component_rss, bare_rss = _rss(results)
    after = _median(get_path(results, "launch-idle", "component_rss_kib_after"))
    bare_after = _median(get_path(results, "launch-idle-bare", "lifecycle_rss_kib_after"))
    rows = [["component process (launch-idle, 5 processes)", fmt(component_rss), fmt(after)],
            ["bare rclpy lifecycle-node process (5 processes)", fmt(bare_rss), fmt(bare_after)],
            ["component process, PSS (shares of what it shares counted as shares)",
             fmt(_median(get_path(results, "launch-idle", "component_pss_kib"))), "-"],
            ["bare rclpy lifecycle-node process, PSS",
             fmt(_median(get_path(results, "launch-idle-bare", "lifecycle_pss_kib"))), "-"],
            ["component process (launch-bringup, every repeat)",
             fmt(get_path(results, "launch-bringup", "launcher", "component_rss_kib_median")), "-"],
            ["Launcher main process (launch-idle)", fmt(get_path(results, "launch-idle", "launcher_rss_kib")),
             "-"]]
    lines = ["## (4) Resident memory (VmRSS, KiB, medians)", ""]
    return lines + table(["process", "once ACTIVE / ready", "after the idle window"], rows)


def render_launch(results: Results, bars: dict[str, Any]) -> str:
    """Markdown: latency, bringup, idle CPU and memory tables, then the bars."""
    lines: list[str] = []
    if errors := error_lines(results):
        lines += ["## Errors", "", *errors, ""]
    lines += _latency_table(results, bars["floor_p50_us"])
    for section in (_bringup_table, _idle_table, _rss_table):
        lines += ["", *section(results)]
    lines += ["", "## Bars", ""]
    lines += table(["bar", "value", ""], [
        [bar["bar"], fmt_bar(bar["value"]), "PASS" if bar["pass"] else "FAIL"] for bar in bars["bars"]])
    return "\n".join(lines)
