"""Run the fault scenarios three times in a row and print the fault table of docs/guides/resilience.md.

``python -m tests.scenarios.faults.report [--runs 3]`` (from the repository root): each run is a full
``pytest tests/scenarios/faults``; a scenario's outcome is what every run recorded (or how many runs did),
and its time to recover is the median of the runs'.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from collections import defaultdict

from tests.scenarios.faults.conftest import REPORT_ENV


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    runs = parser.parse_args().runs
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "faults.jsonl")
        command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests/scenarios/faults"]
        env = {**os.environ, REPORT_ENV: path}
        codes = [subprocess.run(command, env=env).returncode for _ in range(runs)]
        lines = []
        if os.path.exists(path):
            with open(path) as report:
                lines = [json.loads(line) for line in report]
    seconds: dict[str, list[float]] = defaultdict(list)
    outcomes: dict[str, list[object]] = defaultdict(list)
    for line in lines:
        outcomes[line["scenario"]].append(line["recovered"])
        if line["seconds"] is not None:
            seconds[line["scenario"]].append(line["seconds"])
    print(f"{runs} runs in a row: pytest exit codes {codes}\n")
    print("| scenario | recovered | time, median of runs (s) |")
    print("|---|---|---|")
    for scenario, recorded in sorted(outcomes.items()):
        times = seconds.get(scenario)
        median = f"{statistics.median(times):.2f}" if times else "-"
        print(f"| {scenario} | {_outcome(recorded, runs)} | {median} |")
    return max(codes, default=1)


def _outcome(recorded: list[object], runs: int) -> str:
    """``yes`` / ``no`` / the scenario's own word when every run agrees, else how many runs did."""
    first = recorded[0]
    label = ("yes" if first else "no") if isinstance(first, bool) else str(first)
    if len(recorded) == runs and all(r == first for r in recorded):
        return label
    return f"{label} in {len(recorded)}/{runs}"


if __name__ == "__main__":
    sys.exit(main())
