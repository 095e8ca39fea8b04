"""Run the fault scenarios three times in a row and print the README's table.

``python -m tests.faults.report [--runs 3]`` (from the repository root): each run is a full
``pytest tests/faults``; a scenario counts as recovered when it passed in every run, and its time
to recover is the median of what the runs recorded.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from collections import defaultdict

from .conftest import REPORT_ENV


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    runs = parser.parse_args().runs
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "faults.jsonl")
        command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests/faults"]
        env = {**os.environ, REPORT_ENV: path}
        codes = [subprocess.run(command, env=env).returncode for _ in range(runs)]
        lines = []
        if os.path.exists(path):
            with open(path) as report:
                lines = [json.loads(line) for line in report]
    seconds: dict[str, list[float]] = defaultdict(list)
    passed: dict[str, int] = defaultdict(int)
    for line in lines:
        passed[line["scenario"]] += bool(line["recovered"])
        if line["seconds"] is not None:
            seconds[line["scenario"]].append(line["seconds"])
    print(f"{runs} runs in a row: pytest exit codes {codes}\n")
    print("| scenario | recovered (all runs) | time to recover, median of runs (s) |")
    print("|---|---|---|")
    for scenario in sorted(passed):
        times = seconds.get(scenario)
        median = f"{statistics.median(times):.2f}" if times else "-"
        recovered = "yes" if passed[scenario] == runs else f"{passed[scenario]}/{runs}"
        print(f"| {scenario} | {recovered} | {median} |")
    return max(codes, default=1)


if __name__ == "__main__":
    sys.exit(main())
