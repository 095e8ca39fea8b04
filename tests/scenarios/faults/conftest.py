"""Fault scenarios: every test leaves no process and no shared-memory file of ours behind, and
may record how it recovered (for ``python -m tests.scenarios.faults.report``)."""

import json
import os
import time
from collections.abc import Callable, Iterator

import pytest

from aiosugar._procs import shm as _shm
from tests._support.processes import descendants

REPORT_ENV = "AIOSUGAR_FAULTS_REPORT"


@pytest.fixture(autouse=True)
def leaves_nothing_behind() -> Iterator[None]:
    """After the scenario: no child process left, and no new /dev/shm file that nobody uses.

    One exception, cleaned here rather than asserted: a port file (``fastrtps_port<N>`` and its
    lock and mutex) that appeared during the scenario. A killed participant never releases the
    ports it had open, so their owners cannot delete them when they close; the launcher and the
    peers sweep those they can see, but a port can be released by its last user after every
    sweep (seen in about 1 of 16 kill scenarios), and one still in use when it is swept may be
    released a moment later. Fast DDS reclaims such a port when a participant opens it again;
    participant segments, which nothing reclaims, must be gone."""
    before_children = descendants(os.getpid())
    before_shm = set(os.listdir(_shm.SHM_DIR))
    yield
    deadline = time.monotonic() + 10
    while (left := descendants(os.getpid()) - before_children) and time.monotonic() < deadline:
        time.sleep(0.05)  # reaped processes disappear from /proc a moment after their exit
    assert not left, f"processes left behind: {left}"
    new = {os.path.join(_shm.SHM_DIR, name) for name in set(os.listdir(_shm.SHM_DIR)) - before_shm}
    ports = {path for path in new if "fastrtps_port" in os.path.basename(path)}
    _shm.remove_orphans(ports)  # those still in use are released by their last user later
    assert _shm.orphans(new - ports) == set(), "shared-memory files left behind"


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
