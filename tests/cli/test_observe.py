"""``aiosugar ps`` and ``aiosugar events``, run as subprocesses against two real launchers in one
ROS domain (``tests/_support/recipes/cli_system.py`` in namespaces ``/cli`` and ``/obs2``: each
has ``counter`` in the launcher's process and ``worker`` in its own, ``worker`` watching
``counting``), asserting on ``--json``; bad input exits 2 with one line."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Iterator

import pytest

from tests.cli.test_commands import RECIPE, ROOT, System, cli, ok, ok_json, refused

pytestmark = [pytest.mark.processes, pytest.mark.slow]


class NamedSystem(System):
    """The recipe in namespace ``namespace``."""

    def __init__(self, namespace: str) -> None:
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        self.proc = subprocess.Popen([sys.executable, str(RECIPE), namespace], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, env=env, cwd=RECIPE.parent, bufsize=0)


@pytest.fixture(scope="module")
def systems() -> Iterator[tuple[System, System]]:
    first, second = NamedSystem("cli"), NamedSystem("obs2")
    try:
        first.wait_ready()
        second.wait_ready()
        yield first, second
    finally:
        first.stop()
        second.stop()


def test_ps_lists_every_system_of_the_domain(systems: tuple[System, System]) -> None:
    found = ok_json("ps", "--wait", "2")["systems"]  # a discovery reply lost costs 0.5 s
    by_namespace = {system["launcher"]["namespace"]: system for system in found}
    assert {"/cli", "/obs2"} <= set(by_namespace), found
    for namespace, recipe in zip(("/cli", "/obs2"), systems, strict=True):
        system = by_namespace[namespace]
        assert system["service"] == f"{namespace}/monitor/describe_system" and system["version"] == 1
        assert system["launcher"]["pid"] == recipe.proc.pid and system["launcher"]["uptime"] > 0
        components = {c["name"]: c for c in system["components"]}
        assert set(components) == {"counter", "worker"}
        assert components["counter"]["mode"] == "in-process"
        assert components["counter"]["pid"] == recipe.proc.pid
        assert components["worker"]["mode"] == "process"
        assert components["worker"]["pid"] not in (None, recipe.proc.pid)
        for component in components.values():
            assert component["lifecycle_state"] == "active"
            assert component["restarts"] == 0 and component["restart_budget"] is None
            assert component["uptime"] > 0
        assert [e["name"] for e in system["routing"]["events"]] == ["counting"]
    table = ok("ps", "--wait", "2")
    assert "/cli/monitor/describe_system" in table and "/obs2/monitor/describe_system" in table
    assert "worker" in table and "active" in table and "healthy" in table


def test_events_lists_counters_and_blackboard_entries(systems: tuple[System, System]) -> None:
    deadline = time.monotonic() + 20
    while True:
        doc = ok_json("events", "/cli/worker")
        (event,) = doc["events"]
        if (event["stats"] and event["stats"]["runs"] > 0) or time.monotonic() > deadline:
            break
    assert doc["version"] == 1 and doc["kind"] == "component" and doc["owner"] == "worker"
    assert doc["node"] == "/cli/worker" and doc["lifecycle_state"] == "active"
    assert event["name"] == "counting" and event["kind"] == "condition" and event["busy"] == "drop"
    assert event["stats"]["runs"] > 0 and event["stats"]["triggers"] >= event["stats"]["runs"]
    (entry,) = event["entries"]
    assert entry["topic"] == "/cli/count" and entry["type"] == "std_msgs/msg/Int32"
    assert entry["state"] in ("fresh", "processed") and entry["ttl"] == 1.0
    assert doc["config"]["values"]["gain"] == 1.5 and doc["health"]["label"] == "healthy"
    assert ok_json("events", "worker", "--namespace", "obs2")["node"] == "/obs2/worker"
    monitor = ok_json("events", "/cli/monitor")
    assert monitor["kind"] == "monitor" and monitor["events"] == []
    table = ok("events", "/cli/worker")
    assert "counting" in table and "/cli/count" in table


def test_events_and_ps_bad_input(systems: tuple[System, System]) -> None:
    assert refused(2, "events", "/cli/wroker") == (
        "aiosugar: unknown owner '/cli/wroker' (close matches: /cli/worker)")
    line = refused(2, "events", "worker")  # two systems have one
    assert "ambiguous" in line and "/cli/worker" in line and "/obs2/worker" in line
    assert refused(2, "ps", "--timeout", "-1") == (
        "aiosugar: --timeout must be a positive number of seconds, not -1")
    assert refused(2, "ps", "--wait", "-1") == (
        "aiosugar: --wait must be a number of seconds from 0 to less than --timeout (10), not -1")
    done = cli("events", "/nowhere/at_all", "--timeout", "5")
    assert done.returncode == 2 and "unknown owner '/nowhere/at_all'" in done.stderr
