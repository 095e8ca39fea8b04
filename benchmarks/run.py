"""Run every case in its own process, then print the table and write the JSON results.

``python -m benchmarks [--quick] [--out PATH]`` or ``python benchmarks/run.py`` from the repo root.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

if not __package__:  # run as a script: make the ``benchmarks`` package importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from aiosugar.ros.domain import claim_domain
from benchmarks.cases import CASES
from benchmarks.report import all_bars, render
from benchmarks.rosenv import REPO
from benchmarks.worker import RESULT_PREFIX

DEFAULT_OUT = REPO / "benchmarks/results/bridge.json"
CASE_TIMEOUT_S = 240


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
    parser.add_argument("--quick", action="store_true", help="smaller sample counts (smoke run)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"JSON output (default {DEFAULT_OUT})")
    args = parser.parse_args(argv)
    started = time.monotonic()
    results: dict[str, dict[str, Any]] = {}
    claim = claim_domain()
    domain_id = claim.domain_id
    env = {**os.environ, **claim.env()}
    try:
        for index, case_id in enumerate(CASES, 1):
            case_start = time.monotonic()
            results[case_id] = run_case(case_id, env, args.quick)
            status = "ERROR" if "error" in results[case_id] else "ok"
            print(f"[{index}/{len(CASES)}] {case_id}: {status} ({time.monotonic() - case_start:.1f} s)",
                  file=sys.stderr, flush=True)
    finally:
        claim.release()
    bars = all_bars(results)
    elapsed = time.monotonic() - started
    print(render(results, bars))
    print(f"\nTotal run time: {elapsed:.0f} s (ROS_DOMAIN_ID={domain_id})")
    meta = {"quick": args.quick, "domain_id": domain_id, "run_seconds": round(elapsed, 1),
            "python": platform.python_version(), "machine": platform.machine(), "when": time.time()}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"meta": meta, "cases": results, "bars": bars}, indent=2) + "\n")
    print(f"Results written to {args.out}")
    return 1 if any("error" in result for result in results.values()) else 0


if __name__ == "__main__":
    raise SystemExit(main())
