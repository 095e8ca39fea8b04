"""``RemoteRuns``: a component process's numbered run reports; a number skipped is counted and
logged, a new process (another pid) starts again at 1."""

from __future__ import annotations

import logging

from aiosugar import Event, Topic
from aiosugar._engine.outcomes import ActionOutcome, EventRun, Trigger
from aiosugar._procs.control import parse
from aiosugar._procs.remote_runs import RemoteRuns, run_line

EVENT = Event(Topic("x", "Float64"), name="x")


def report(number: int) -> dict:
    run = EventRun(Trigger(EVENT, {}, {"/x": number}, 1.0), [ActionOutcome("a", 1.0, 2.0, result=number)],
                   owner="/worker", seq=number)
    return parse(run_line(run, number))["run"]


def test_a_skipped_report_number_is_a_counted_and_logged_gap_and_a_new_process_starts_at_one(caplog) -> None:
    seen: list[EventRun] = []
    runs = RemoteRuns({EVENT.id: (EVENT, 1)}, seen.append)
    with caplog.at_level(logging.ERROR, "aiosugar.launcher"):
        for number in (1, 2, 5):
            runs.feed(report(number), pid=100)
        assert runs.gaps == 2 and "run reports 3 to 4 of process 100 were lost" in caplog.text
        for number in (1, 2):  # its respawned process
            runs.feed(report(number), pid=101)
    assert runs.gaps == 2
    assert [(run.owner, run.seq, run.results) for run in seen] == [
        ("/worker", n, [n]) for n in (1, 2, 5, 1, 2)]
