"""Fault scenarios: every test leaves no process and no shared-memory file of ours behind, and
may record how it recovered (for ``python -m tests.faults.report``)."""

import json
import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from aiosugar import _shm

REPORT_ENV = "AIOSUGAR_FAULTS_REPORT"


def children(pid: int) -> set[int]:
    found: set[int] = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        found |= {int(child) for child in (task / "children").read_text().split()}
    return found


@pytest.fixture(autouse=True)
def leaves_nothing_behind() -> Iterator[None]:
    """After the scenario: no child process left, and no new /dev/shm file that nobody uses."""
    before_children = children(os.getpid())
    before_shm = set(os.listdir(_shm.SHM_DIR))
    yield
    deadline = time.monotonic() + 10
    while (left := children(os.getpid()) - before_children) and time.monotonic() < deadline:
        time.sleep(0.05)  # reaped processes disappear from /proc a moment after their exit
    assert not left, f"processes left behind: {left}"
    new = {os.path.join(_shm.SHM_DIR, name) for name in set(os.listdir(_shm.SHM_DIR)) - before_shm}
    assert _shm.orphans(new) == set(), "shared-memory files left behind"


@pytest.fixture
def record(request: pytest.FixtureRequest) -> Callable[[bool | str, float | None], None]:
    """``record(recovered, seconds)``: one line of the fault report, when one is being made
    (``recovered``: True, False, or what the scenario does instead, e.g. "gave up")."""

    def write(recovered: bool | str, seconds: float | None) -> None:
        path = os.environ.get(REPORT_ENV)
        if path:
            with open(path, "a") as report:
                report.write(json.dumps({"scenario": request.node.name, "recovered": recovered,
                                         "seconds": seconds}) + "\n")

    return write
