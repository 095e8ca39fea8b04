"""Component state from anywhere (``Launcher.components``, ``component.lifecycle_state`` in the
launcher's process) and the describe services (``<name>/describe``, ``monitor/describe``,
``monitor/describe_system``), in both placements, across a respawn, with bad versions."""

from __future__ import annotations

import asyncio
import json
import os
import signal
from typing import Any

import pytest
from aiosugar_interfaces.srv import Describe
from std_msgs.msg import Float32

from aiosugar import Action, ComponentHealth, ComponentSnapshot, Event, Launcher, Topic
from tests._support.waiting import until
from tests.scenarios.flows.test_flows import Worker

LEVEL = Topic("level", "Float32", data_timeout=30.0)
NS = "observe"


def _system(multiprocessing: bool) -> tuple[Launcher, Worker, Event]:
    worker = Worker()
    low = Event(LEVEL.msg.data < 1.0, name="low")
    launcher = Launcher(namespace=NS)
    launcher.add_pkg([worker], multiprocessing=multiprocessing,
                     events_actions={low: Action(worker.on_value, args=(LEVEL.msg.data,))})
    return launcher, worker, low


async def _describe(launcher: Launcher, service: str, version: int = 0) -> Any:
    node = launcher.monitor.node
    client = node.client(Describe, service)
    for _ in range(20):  # a first request to a server not matched yet may go unanswered: ask again
        try:
            return await node.call(client, Describe.Request(version=version), timeout=0.5)
        except TimeoutError:
            continue
    raise TimeoutError(f"{service} did not answer")


@pytest.mark.parametrize("multiprocessing", [False, True])
async def test_component_state_and_describe_services_in_both_placements(multiprocessing: bool) -> None:
    launcher, worker, low = _system(multiprocessing)
    assert launcher.components["worker"].lifecycle_state == "detached"
    async with launcher:
        assert worker.lifecycle_state == "active"  # the declaration answers from its process too
        publisher = launcher.monitor.node.publisher(f"/{NS}/level", Float32, 10)
        snapshot = launcher.components["worker"]
        assert isinstance(snapshot, ComponentSnapshot)
        assert snapshot.mode == ("process" if multiprocessing else "in-process")
        assert snapshot.lifecycle_state == "active"
        if multiprocessing:
            assert snapshot.pid not in (None, os.getpid())
            assert snapshot.restarts == 0 and snapshot.restart_budget is None
        else:
            assert snapshot.pid == os.getpid()
        await until(lambda: launcher.components["worker"].heartbeat_age is not None, 10, "a heartbeat")
        run = None
        for _ in range(50):  # until the component's subscription is matched
            publisher.publish(Float32(data=0.5))
            try:
                run = await launcher.wait_for(low, timeout=0.2)
                break
            except TimeoutError:
                continue
        assert run is not None and run.ok
        await until(lambda: launcher.components["worker"].events.get("low") is not None
                    and launcher.components["worker"].events["low"].runs >= 1, 10, "the counters")
        snapshot = launcher.components["worker"]
        assert snapshot.health == ComponentHealth(0, "healthy", "healthy")
        assert snapshot.uptime is not None and snapshot.uptime > 0
        assert not snapshot.fallbacks.gave_up and snapshot.fallbacks.attempts == ()
        assert json.loads(json.dumps(snapshot.to_dict()))["events"]["low"]["runs"] >= 1

        response = await _describe(launcher, f"/{NS}/worker/describe")
        assert response.success and response.version == 1, response.error_msg
        doc = json.loads(response.json)
        assert doc["kind"] == "component" and doc["owner"] == "worker" and doc["lifecycle_state"] == "active"
        (event,) = doc["events"]
        assert event["name"] == "low" and event["kind"] == "condition" and event["busy"] == "drop"
        assert event["stats"]["runs"] >= 1 and event["armed"]
        (entry,) = event["entries"]
        assert entry["topic"] == f"/{NS}/level" and entry["type"] == "std_msgs/msg/Float32"
        assert entry["state"] == "processed" and entry["ttl"] == 30.0 and entry["age"] >= 0
        assert doc["config"]["values"]["run_type"] and doc["fallbacks"]["declared"] is None
        again = json.loads((await _describe(launcher, f"/{NS}/worker/describe")).json)
        assert again["events"][0]["stats"] == event["stats"] or again["events"][0]["stats"]["runs"] >= 1

        monitor = json.loads((await _describe(launcher, f"/{NS}/monitor/describe")).json)
        assert monitor["kind"] == "monitor" and monitor["events"] == []

        system = await _describe(launcher, f"/{NS}/monitor/describe_system")
        assert system.success, system.error_msg
        view = json.loads(system.json)
        assert view["version"] == 1 and view["kind"] == "system"
        assert view["launcher"]["pid"] == os.getpid() and view["launcher"]["namespace"] == f"/{NS}"
        (component,) = view["components"]
        assert component["name"] == "worker" and component["lifecycle_state"] == "active"
        assert component["mode"] == snapshot.mode and component["pid"] == snapshot.pid
        assert view["routing"]["events"][0]["name"] == "low"

        before = json.loads((await _describe(launcher, f"/{NS}/worker/describe")).json)["events"]
        services = [f"/{NS}/worker/describe"] * 30 + [f"/{NS}/monitor/describe_system"] * 10
        many = await asyncio.gather(*(_describe(launcher, service) for service in services))
        assert all(answer.success for answer in many)
        after = json.loads((await _describe(launcher, f"/{NS}/worker/describe")).json)["events"]
        assert [e["stats"] for e in after] == [e["stats"] for e in before]  # reading changes nothing
        assert [[entry["state"] for entry in e["entries"]] for e in after] == [["processed"]]
        for bad in (2, 7, 2**32 - 1):
            refused = await _describe(launcher, f"/{NS}/worker/describe", bad)
            assert not refused.success and refused.json == ""
            assert f"no describe schema version {bad}" in refused.error_msg
        refused = await _describe(launcher, f"/{NS}/monitor/describe_system", 5)
        assert not refused.success and "(it has: 1; 0 asks for the latest)" in refused.error_msg
    assert worker.lifecycle_state == "detached"
    assert launcher.components["worker"].lifecycle_state == "detached"


async def test_component_state_follows_its_process_across_a_respawn() -> None:
    launcher, worker, _ = _system(True)
    launcher.on_process_fail(max_retries=2, backoff=0.1)
    async with launcher:
        first = launcher.components["worker"]
        assert first.restart_budget == 2 and first.restarts == 0 and first.respawns == 0
        assert first.pid is not None
        os.kill(first.pid, signal.SIGKILL)
        await until(lambda: launcher.components["worker"].respawns == 1
                    and worker.lifecycle_state == "active", 30, "the respawn")
        after = launcher.components["worker"]
        assert after.pid not in (None, first.pid) and after.lifecycle_state == "active"
        assert after.restarts == 1 and after.restart_budget == 2
        await until(lambda: launcher.components["worker"].health is not None, 10, "a report")
        assert launcher.components["worker"].health.healthy
