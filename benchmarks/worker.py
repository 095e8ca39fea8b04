"""``python -m benchmarks.worker CASE_ID [--quick]``: measure one case, print its JSON result."""

from __future__ import annotations

import argparse
import json

from benchmarks.cases import CASES
from benchmarks.engine_cases import ENGINE_CASES
from benchmarks.launch_cases import LAUNCH_CASES
from benchmarks.measure import Plan

#: prefix of the result line on stdout (rclpy may print other lines)
RESULT_PREFIX = "BENCH-RESULT "


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    cases = {**CASES, **ENGINE_CASES, **LAUNCH_CASES}
    parser.add_argument("case", choices=sorted(cases))
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    plan = Plan().quick() if args.quick else Plan()
    print(RESULT_PREFIX + json.dumps(cases[args.case].run(plan)), flush=True)


if __name__ == "__main__":
    main()
