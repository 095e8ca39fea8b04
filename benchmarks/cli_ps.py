"""``python -m benchmarks.cli_ps [--components 10] [--rounds 5]``: how long ``aiosugar ps`` takes.

Brings up the launch suite's idle recipe (``benchmarks.launch_recipe``: ``--components``
component processes, two events each) in a ROS domain of its own, waits for ``ready``, then runs
``python -m aiosugar ps --json`` ``--rounds`` times, one after the other, each from a fresh
process: the figure is the wall time from starting the command to its exit (interpreter start,
imports, joining the graph, discovering the ``describe_system`` service and its answer
included). Every run must list every component ACTIVE. Prints the median and each run and
writes ``benchmarks/results/cli-ps.json``. The bar: the median within 1.5 s.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

from aiosugar.testing import claim_domain

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "results" / "cli-ps.json"
BAR_S = 1.5
READY_S = 120.0


def _wait_ready(proc: subprocess.Popen[bytes]) -> None:
    assert proc.stdout is not None
    fd, seen = proc.stdout.fileno(), b""
    deadline = time.monotonic() + READY_S
    while b"ready\n" not in seen:
        remaining = deadline - time.monotonic()
        if remaining <= 0 or not select.select([fd], [], [], remaining)[0]:
            raise TimeoutError(f"the recipe printed no 'ready' within {READY_S} s")
        chunk = os.read(fd, 65536)
        if not chunk:
            raise RuntimeError(f"the recipe exited with code {proc.wait()}")
        seen += chunk


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--components", type=int, default=10)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args(argv)
    claim = claim_domain()
    env = {**os.environ, **claim.env(), "PYTHONPATH": str(REPO)}
    recipe = subprocess.Popen([sys.executable, "-m", "benchmarks.launch_recipe", "--components",
                               str(args.components)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                              env=env, cwd=REPO)
    times: list[float] = []
    try:
        _wait_ready(recipe)
        for _ in range(args.rounds):
            start = time.monotonic()
            done = subprocess.run([sys.executable, "-m", "aiosugar", "ps", "--json"], capture_output=True,
                                  text=True, env=env, cwd=REPO, timeout=60)
            elapsed = time.monotonic() - start
            if done.returncode != 0:
                raise RuntimeError(f"aiosugar ps exited {done.returncode}: {done.stderr.strip()}")
            (system,) = json.loads(done.stdout)["systems"]
            states = [c["lifecycle_state"] for c in system["components"]]
            if states != ["active"] * args.components:
                raise RuntimeError(f"aiosugar ps listed {states}")
            times.append(elapsed)
    finally:
        if recipe.poll() is None:
            recipe.send_signal(signal.SIGINT)
            try:
                recipe.wait(30)
            except subprocess.TimeoutExpired:
                recipe.kill()
                recipe.wait()
        claim.release()
    median = statistics.median(times)
    result = {"case": "cli-ps", "components": args.components, "rounds": args.rounds,
              "median_s": round(median, 3), "runs_s": [round(t, 3) for t in times], "bar_s": BAR_S,
              "pass": median <= BAR_S, "load": os.getloadavg()[0],
              "date": time.strftime("%Y-%m-%d %H:%M", time.localtime())}
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=2) + "\n")
    print(f"aiosugar ps, {args.components} component processes: median {median:.3f} s of "
          f"{', '.join(f'{t:.3f}' for t in times)} (bar {BAR_S} s: {'pass' if median <= BAR_S else 'FAIL'})")
    return 0 if median <= BAR_S else 1


if __name__ == "__main__":
    raise SystemExit(main())
