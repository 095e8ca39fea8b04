"""``aiosugar trace`` run as a subprocess against a real launcher in another process
(``tests/_support/recipes/traced_system.py``: ``ticker`` in the launcher's process, ``failer`` in
its own, namespace ``/traced``), with ``--count``: every owner's runs as they complete, filtered by
event and owner, in text and JSON, and its bad input."""

from __future__ import annotations

import json
from collections.abc import Iterator

import pytest

from tests.cli.test_commands import ROOT, System, cli, refused

RECIPE = ROOT / "tests" / "_support" / "recipes" / "traced_system.py"

pytestmark = [pytest.mark.processes, pytest.mark.slow]


@pytest.fixture(scope="module")
def traced() -> Iterator[System]:
    running = System(RECIPE)
    try:
        running.wait_ready()
        yield running
    finally:
        running.stop()


def runs_of(*args: str) -> list[dict]:
    done = cli("trace", *args, "--json", "--timeout", "30")
    assert done.returncode == 0, f"{args}: {done.returncode}\n{done.stdout}\n{done.stderr}"
    return [json.loads(line) for line in done.stdout.splitlines()]


def test_trace_shows_each_run_of_an_owner_in_the_launchers_process(traced: System) -> None:
    runs = runs_of("--owner", "ticker", "--count", "5")
    assert len(runs) == 5
    assert {run["owner"] for run in runs} == {"/traced/ticker"}
    assert {run["event"] for run in runs} == {"ticks"}
    seqs = [run["seq"] for run in runs]
    assert seqs == list(range(seqs[0], seqs[0] + 5))  # one subscriber, no gap
    for run in runs:
        (action,) = run["actions"]
        assert run["ok"] and action["ok"] and action["action"].endswith("double")
        assert isinstance(action["result"], int) and action["result"] % 2 == 0 and action["duration_s"] >= 0
        assert run["trigger_id"]


def test_trace_shows_the_errors_of_a_component_process(traced: System) -> None:
    runs = runs_of("--event", "fails", "--count", "3")
    assert [run["owner"] for run in runs] == ["/traced/failer"] * 3
    for run in runs:
        (action,) = run["actions"]
        assert not run["ok"] and action["error"]["type"] == "RuntimeError"
        assert "asked to fail" in action["error"]["message"]


def test_trace_text_names_the_run_its_event_and_each_action(traced: System) -> None:
    done = cli("trace", "--owner", "/traced/failer", "--count", "1", "--timeout", "30")
    assert done.returncode == 0, done.stderr
    head, action = done.stdout.strip().splitlines()
    assert "/traced/failer run " in head and "event 'fails' (trigger " in head
    assert action.split()[0] == "error" and "fail" in action and "RuntimeError: asked to fail" in action


def test_trace_bad_input_and_deadlines(traced: System) -> None:
    assert refused(2, "trace", "--count", "0") == "aiosugar: --count must be at least 1, not 0"
    assert refused(2, "trace", "--timeout", "-1") == (
        "aiosugar: --timeout must be a positive number of seconds, not -1")
    line = refused(1, "trace", "--event", "no_such_event", "--count", "1", "--timeout", "2")
    assert line == "aiosugar: trace: not done within 2 s (--timeout): 0 of 1 run(s) seen"
    streamed = cli("trace", "--event", "no_such_event", "--timeout", "1")  # a stream for 1 s: exit 0
    assert streamed.returncode == 0 and streamed.stdout == ""
