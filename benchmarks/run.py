"""Run every case of a suite in its own process, then print the table and write the JSON results.

``python -m benchmarks [bridge|engine|launch] [--quick] [--out PATH]`` (or ``--suite engine``; the
bridge suite by default) or ``python benchmarks/run.py`` from the repo root.
"""

from __future__ import annotations

import argparse
import json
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("suite", nargs="?", choices=SUITES, default="bridge", help="suite (default bridge)")
    parser.add_argument("--suite", dest="suite_option", choices=SUITES, help="the same, as an option")
    parser.add_argument("--quick", action="store_true", help="smaller sample counts (smoke run)")
    parser.add_argument("--out", type=Path, help="JSON output (default benchmarks/results/SUITE.json)")
    args = parser.parse_args(argv)
    # a run started in the background from a non-interactive shell inherits SIGINT ignored, and so
    # would every process it starts: the cases stop theirs with SIGINT
    signal.signal(signal.SIGINT, signal.default_int_handler)
    suite_name = args.suite_option or args.suite
    suite = SUITES[suite_name]
    out: Path = args.out or suite.out
    started = time.monotonic()
    results: dict[str, dict[str, Any]] = {}
    loads: dict[str, float] = {}
    claim = claim_domain()
    domain_id = claim.domain_id
    env = {**os.environ, **claim.env()}
    try:
        for index, case_id in enumerate(suite.cases, 1):
            case_start = time.monotonic()
            results[case_id] = run_case(case_id, env, args.quick)
            status = "ERROR" if "error" in results[case_id] else "ok"
            loads[case_id] = os.getloadavg()[0]  # the machine is shared: how busy it was
            print(f"[{index}/{len(suite.cases)}] {case_id}: {status} ({time.monotonic() - case_start:.1f} s, "
                  f"load {loads[case_id]:.2f})", file=sys.stderr, flush=True)
    finally:
        claim.release()
    bars = suite.bars(results)
    elapsed = time.monotonic() - started
    print(suite.render(results, bars))
    print(f"\nTotal run time: {elapsed:.0f} s (ROS_DOMAIN_ID={domain_id})")
    meta = {"suite": suite_name, "quick": args.quick, "domain_id": domain_id,
            "run_seconds": round(elapsed, 1), "python": platform.python_version(),
            "machine": platform.machine(), "when": time.time(), "load_1min_after_case": loads}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"meta": meta, "cases": results, "bars": bars}, indent=2) + "\n")
    print(f"Results written to {out}")
    return 1 if any("error" in result for result in results.values()) else 0


if __name__ == "__main__":
    raise SystemExit(main())
