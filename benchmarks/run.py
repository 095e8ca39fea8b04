"""Run every case of a suite in its own process, then print the table and write the JSON results.

``python -m benchmarks [bridge|engine|launch] [--quick] [--out PATH] [--rounds N] [--cases PATTERNS]``
(or ``--suite engine``; the bridge suite by default) or ``python benchmarks/run.py`` from the repo
root. ``--rounds N`` runs every case N times, alternated (each round runs every case once, in suite
order), and reports for each case its round of median p50 (or idle CPU), every round's figures
listed under ``rounds``; ``--cases`` keeps the cases matching any of its comma-separated
``fnmatch`` patterns (``raw-events-*,bridge-waitset-*``).
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import math
import os
import platform
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

if not __package__:  # run as a script: make the ``benchmarks`` package importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from aiosugar.testing import claim_domain
from benchmarks.cases import CASES
from benchmarks.engine_cases import ENGINE_CASES
from benchmarks.engine_report import engine_bars, render_engine
from benchmarks.launch_cases import LAUNCH_CASES
from benchmarks.launch_report import launch_bars, render_launch
from benchmarks.report import all_bars, render
from benchmarks.rosenv import REPO
from benchmarks.worker import RESULT_PREFIX

RESULTS = REPO / "benchmarks/results"
CASE_TIMEOUT_S = 240


@dataclass(frozen=True)
class Suite:
    """Cases run in order, where their results go, and how bars and tables are made of them."""

    cases: Mapping[str, Any]
    out: Path
    bars: Callable[[dict[str, dict[str, Any]]], dict[str, Any]]
    render: Callable[[dict[str, dict[str, Any]], dict[str, Any]], str]


SUITES = {"bridge": Suite(CASES, RESULTS / "bridge.json", all_bars, render),
          "engine": Suite(ENGINE_CASES, RESULTS / "engine.json", engine_bars, render_engine),
          "launch": Suite(LAUNCH_CASES, RESULTS / "launch.json", launch_bars, render_launch)}


def run_case(case_id: str, env: dict[str, str], quick: bool) -> dict[str, Any]:
    """One case in a fresh worker process; its result, or ``{"error": ...}``."""
    command = [sys.executable, "-m", "benchmarks.worker", case_id, *(["--quick"] if quick else [])]
    try:  # on timeout, subprocess.run kills the worker (by its PID)
        done = subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True,
                              timeout=CASE_TIMEOUT_S, check=False)
    except subprocess.TimeoutExpired:
        return {"error": f"timed out after {CASE_TIMEOUT_S} s"}
    for line in done.stdout.splitlines():
        if line.startswith(RESULT_PREFIX):
            return json.loads(line.removeprefix(RESULT_PREFIX))
    return {"error": f"exit {done.returncode}: {done.stderr.strip()[-400:]}"}


def _key(result: dict[str, Any]) -> float:
    """What a case's rounds are ranked by: its latency p50, else its idle CPU."""
    value = result.get("latency", {}).get("p50_us", result.get("idle_cpu_pct"))
    return float(value) if isinstance(value, int | float) else math.inf


def merge_rounds(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """One case's result over its rounds: the round of median rank (the lower one of an even
    count; an error only if every round failed), with every round's figures under ``rounds``."""
    if len(runs) == 1:
        return runs[0]
    ok = [run for run in runs if "error" not in run] or runs
    chosen = sorted(ok, key=_key)[(len(ok) - 1) // 2]
    summary = [{"p50_us": run.get("latency", {}).get("p50_us"), "zero_loss_rate": run.get("zero_loss_rate"),
                "idle_cpu_pct": run.get("idle_cpu_pct"), "error": run.get("error")} for run in runs]
    return {**chosen, "rounds": [{k: v for k, v in row.items() if v is not None} for row in summary]}


def select_cases(cases: Mapping[str, Any], patterns: str | None) -> list[str]:
    """The ids of ``cases`` (in suite order) matching any of the comma-separated ``patterns``."""
    if not patterns:
        return list(cases)
    wanted = [p.strip() for p in patterns.split(",") if p.strip()]
    chosen = [case for case in cases if any(fnmatch.fnmatchcase(case, p) for p in wanted)]
    if not chosen:
        raise SystemExit(f"no case matches {patterns!r}")
    return chosen


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("suite", nargs="?", choices=SUITES, default="bridge", help="suite (default bridge)")
    parser.add_argument("--suite", dest="suite_option", choices=SUITES, help="the same, as an option")
    parser.add_argument("--quick", action="store_true", help="smaller sample counts (smoke run)")
    parser.add_argument("--out", type=Path, help="JSON output (default benchmarks/results/SUITE.json)")
    parser.add_argument("--rounds", type=int, default=1, help="runs of every case, alternated (default 1)")
    parser.add_argument("--cases", help="comma-separated fnmatch patterns of the case ids to run")
    args = parser.parse_args(argv)
    if args.rounds < 1:
        parser.error("--rounds must be >= 1")
    # a run started in the background from a non-interactive shell inherits SIGINT ignored, and so
    # would every process it starts: the cases stop theirs with SIGINT
    signal.signal(signal.SIGINT, signal.default_int_handler)
    suite_name = args.suite_option or args.suite
    suite = SUITES[suite_name]
    out: Path = args.out or suite.out
    started = time.monotonic()
    case_ids = select_cases(suite.cases, args.cases)
    runs: dict[str, list[dict[str, Any]]] = {case_id: [] for case_id in case_ids}
    loads: dict[str, list[float]] = {case_id: [] for case_id in case_ids}
    claim = claim_domain()
    domain_id = claim.domain_id
    env = {**os.environ, **claim.env()}
    total = len(case_ids) * args.rounds
    try:
        for round_index in range(args.rounds):
            for index, case_id in enumerate(case_ids, 1 + round_index * len(case_ids)):
                case_start = time.monotonic()
                runs[case_id].append(run_case(case_id, env, args.quick))
                status = "ERROR" if "error" in runs[case_id][-1] else "ok"
                loads[case_id].append(os.getloadavg()[0])  # the machine is shared: how busy it was
                print(f"[{index}/{total}] {case_id}: {status} ({time.monotonic() - case_start:.1f} s, "
                      f"load {loads[case_id][-1]:.2f})", file=sys.stderr, flush=True)
    finally:
        claim.release()
    results = {case_id: merge_rounds(case_runs) for case_id, case_runs in runs.items() if case_runs}
    bars = suite.bars(results)
    elapsed = time.monotonic() - started
    print(suite.render(results, bars))
    print(f"\nTotal run time: {elapsed:.0f} s (ROS_DOMAIN_ID={domain_id})")
    meta = {"suite": suite_name, "quick": args.quick, "rounds": args.rounds, "domain_id": domain_id,
            "run_seconds": round(elapsed, 1), "python": platform.python_version(),
            "machine": platform.machine(), "when": time.time(),
            "load_1min_after_case": {case_id: values[0] if len(values) == 1 else values
                                     for case_id, values in loads.items()}}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"meta": meta, "cases": results, "bars": bars}, indent=2) + "\n")
    print(f"Results written to {out}")
    return 1 if any("error" in result for result in results.values()) else 0


if __name__ == "__main__":
    raise SystemExit(main())
