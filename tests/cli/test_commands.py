"""The commands that drive a running system (``call``, ``param``, ``lifecycle``, ``topic``), each
run as a subprocess against a real launcher in another process (``tests/_support/recipes/
cli_system.py``: ``counter`` in the launcher's process, ``worker`` in its own, namespace
``/cli``), asserting on their output (JSON where there is one); the live ones with ``--count``.
Bad input exits 2 with one line naming it and its close matches; a refusal or a missed deadline
exits 1 with one line."""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from aiosugar._procs import shm

ROOT = Path(__file__).resolve().parents[2]
RECIPE = ROOT / "tests" / "_support" / "recipes" / "cli_system.py"
TIMEOUT_S = 60
READY_S = 60.0

pytestmark = [pytest.mark.processes, pytest.mark.slow]


class System:
    """The recipe's launcher in a process of its own, ended by PID."""

    def __init__(self, recipe: Path = RECIPE) -> None:
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        self.proc = subprocess.Popen([sys.executable, str(recipe)], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, env=env, cwd=recipe.parent, bufsize=0)

    def wait_ready(self) -> None:
        """Block until the recipe prints ``ready`` (both components active)."""
        assert self.proc.stdout is not None
        fd, unread = self.proc.stdout.fileno(), b""
        deadline = time.monotonic() + READY_S
        while b"ready\n" not in unread:
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not select.select([fd], [], [], remaining)[0]:
                raise TimeoutError(f"the recipe printed no 'ready' within {READY_S} s")
            chunk = os.read(fd, 65536)
            if not chunk:
                error = self.proc.stderr.read().decode()
                raise RuntimeError(f"the recipe exited ({self.proc.wait()}): {error}")
            unread += chunk

    def stop(self) -> None:
        files = shm.files_of(self.proc.pid)
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        for stream in (self.proc.stdout, self.proc.stderr):
            if stream is not None:
                stream.close()
        shm.remove_orphans(files)


@pytest.fixture(scope="module")
def system() -> Iterator[System]:
    running = System()
    try:
        running.wait_ready()
        yield running
    finally:
        running.stop()


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "COLUMNS": "200"}
    return subprocess.run([sys.executable, "-m", "aiosugar", *args], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=TIMEOUT_S)


def ok(*args: str) -> str:
    done = cli(*args)
    assert done.returncode == 0, f"{args}: {done.returncode}\n{done.stdout}\n{done.stderr}"
    return done.stdout


def ok_json(*args: str) -> dict:
    return json.loads(ok(*args, "--json"))


def refused(code: int, *args: str) -> str:
    """The one line a command ends with when it exits with ``code``."""
    done = cli(*args)
    assert done.returncode == code, f"{args}: {done.returncode}\n{done.stdout}\n{done.stderr}"
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("aiosugar: ")
    return lines[0]


# -- call -------------------------------------------------------------------------------------


def test_call_runs_a_component_action_in_either_process(system: System) -> None:
    assert ok("call", "counter", "add", "a=1", "b=2").strip() == "3"
    answer = ok_json("call", "worker", "greet", "name=bob", "excited=true")
    assert answer == {"component": "/cli/worker", "method": "greet",
                      "kwargs": {"name": "bob", "excited": True},
                      "result": {"greeting": "hello bob!", "by": "worker", "gain": answer["result"]["gain"]}}
    merged = ok_json("call", "/cli/counter", "add", "--kwargs", '{"a": 5, "b": 9}', "b=1")
    assert merged["kwargs"] == {"a": 5, "b": 1} and merged["result"] == 6
    assert ok("call", "--namespace", "cli", "counter", "add", "a=2").strip() == "2"
    assert ok("call", "worker", "greet", "name=ann").strip().startswith('{"greeting": "hello ann"')


def test_call_bad_input_and_failures(system: System) -> None:
    assert refused(2, "call", "countr", "add", "a=1") == (
        "aiosugar: unknown component 'countr' (close matches: counter)")
    # an unknown method, in either placement: its close matches among what execute_method serves
    assert refused(2, "call", "counter", "ad", "a=1") == (
        "aiosugar: unknown method 'ad' of component '/cli/counter' (close matches: add)")
    assert refused(2, "call", "worker", "gret", "name=x") == (
        "aiosugar: unknown method 'gret' of component '/cli/worker' (close matches: greet, restart)")
    assert refused(2, "call", "worker", "custom_on_activate") == (
        "aiosugar: unknown method 'custom_on_activate' of component '/cli/worker' (none of its 10 "
        "method(s) decorated with @component_action or @component_fallback is like it)")
    assert refused(2, "call", "counter", "add", "a") == (
        "aiosugar: argument 'a' is not KEY=VALUE (a keyword and its value)")
    assert refused(2, "call", "counter", "add", "--kwargs", "[1]") == (
        "aiosugar: --kwargs must be a JSON object, not list")
    assert refused(1, "call", "counter", "fail") == (
        "aiosugar: 'fail' of component '/cli/counter' failed: 'fail' raised RuntimeError: asked to fail")
    assert "raised TypeError" in refused(1, "call", "counter", "add", "c=1")
    assert refused(2, "call", "counter", "add", "--timeout", "0") == (
        "aiosugar: --timeout must be a positive number of seconds, not 0")


# -- param ------------------------------------------------------------------------------------


def test_param_list_get_and_set(system: System) -> None:
    listed = ok_json("param", "list", "worker")
    assert listed["component"] == "/cli/worker"
    parameters = {p["name"]: p for p in listed["parameters"]}
    assert parameters["gain"] == {"name": "gain", "type": "double", "value": 1.5}
    assert parameters["label"] == {"name": "label", "type": "string", "value": "front"}
    assert parameters["limits"] == {"name": "limits", "type": "integer_array", "value": [1, 2, 3]}
    assert [p["name"] for p in listed["parameters"]] == sorted(parameters)
    table = ok("param", "list", "counter")
    assert "Parameters of /cli/counter" in table and "integer_array" in table
    assert ok_json("param", "get", "counter", "label") == {
        "component": "/cli/counter", "name": "label", "type": "string", "value": "front"}
    assert ok("param", "get", "counter", "limits").strip() == "[1, 2, 3]"
    assert ok("param", "set", "worker", "gain", "2.5").strip() == "gain = 2.5"
    # the component's config follows its parameter, in its own process
    assert ok_json("call", "worker", "greet", "name=x")["result"]["gain"] == 2.5
    assert ok_json("param", "set", "worker", "limits", "[4, 5]") == {
        "component": "/cli/worker", "name": "limits", "type": "integer_array", "value": [4, 5]}
    assert ok("param", "get", "--namespace", "/cli", "worker", "limits").strip() == "[4, 5]"


def test_param_bad_input_and_refusals(system: System) -> None:
    assert refused(2, "param", "get", "worker", "gian") == (
        "aiosugar: unknown parameter 'gian' of '/cli/worker' (close matches: gain)")
    assert refused(2, "param", "set", "worker", "lable", "x") == (
        "aiosugar: unknown parameter 'lable' of '/cli/worker' (close matches: label)")
    assert refused(2, "param", "list", "wroker").startswith("aiosugar: unknown component 'wroker' (close "
                                                            "matches: worker")
    assert refused(1, "param", "set", "worker", "gain", "fast") == (
        "aiosugar: '/cli/worker' refused gain = fast: gain takes a float, not a value of type str")
    assert refused(2, "param", "set", "worker", "gain", "{a: 1}").startswith(
        "aiosugar: '{a: 1}' is not a parameter value")


# -- lifecycle --------------------------------------------------------------------------------


def test_lifecycle_get_and_transitions(system: System) -> None:
    assert ok_json("lifecycle", "counter") == {"component": "/cli/counter", "state": "active", "id": 3}
    assert ok("lifecycle", "worker", "get").strip() == "active"
    try:
        assert ok_json("lifecycle", "worker", "deactivate") == {
            "component": "/cli/worker", "state": "inactive", "id": 2, "transition": "deactivate",
            "from": "active", "success": True}
        assert refused(1, "lifecycle", "worker", "deactivate") == (
            "aiosugar: '/cli/worker' refused the transition 'deactivate' in state 'inactive' "
            "(now 'inactive')")
    finally:
        assert ok("lifecycle", "worker", "activate").strip() == "inactive -> active"
    assert refused(2, "lifecycle", "worker", "activte") == (
        "aiosugar: unknown transition 'activte' (close matches: activate, deactivate)")
    assert refused(2, "lifecycle", "workr").startswith("aiosugar: unknown lifecycle node 'workr' (close "
                                                       "matches: worker")


# -- topic ------------------------------------------------------------------------------------


def test_topic_list(system: System) -> None:
    topics = {t["name"]: t for t in ok_json("topic", "list")["topics"]}
    assert topics["/cli/count"]["types"] == ["std_msgs/msg/Int32"] and topics["/cli/count"]["publishers"] >= 1
    assert topics["/cli/level"]["types"] == ["std_msgs/msg/Float32"]
    assert topics["/cli/command"]["subscribers"] >= 1
    assert not any(part.startswith("_") for name in topics for part in name.split("/"))
    table = ok("topic", "list")
    assert "/cli/count" in table and "std_msgs/msg/Int32" in table


def test_topic_echo_and_hz(system: System) -> None:
    lines = ok("topic", "echo", "count", "--count", "3", "--json").splitlines()
    counts = [json.loads(line)["data"] for line in lines]
    assert len(counts) == 3 and counts == sorted(counts) and all(isinstance(c, int) for c in counts)
    document = ok("topic", "echo", "/cli/level", "-c", "1")
    assert document.startswith("data: ") and document.endswith("\n---\n")
    measured = ok_json("topic", "hz", "level", "--count", "10")
    assert measured["topic"] == "/cli/level" and measured["type"] == "std_msgs/msg/Float32"
    assert measured["messages"] == 10 and 10.0 < measured["rate_hz"] < 40.0
    assert set(measured["period_s"]) == {"mean", "min", "max", "std_dev"}
    assert "Hz over 5 messages" in ok("topic", "hz", "/cli/count", "-c", "5")


def test_topic_echo_streams_until_its_timeout_or_ctrl_c(system: System) -> None:
    # without --count: a stream, ended by --timeout (exit 0) ...
    lines = ok("topic", "echo", "count", "--json", "--timeout", "1.5").splitlines()
    streamed = [json.loads(line) for line in lines]
    assert streamed and all(set(msg) == {"data"} for msg in streamed)
    # ... or by Ctrl-C (exit 130), once it has printed
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    echo = subprocess.Popen([sys.executable, "-m", "aiosugar", "topic", "echo", "count", "--json"], env=env,
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert echo.stdout is not None
        assert select.select([echo.stdout], [], [], TIMEOUT_S)[0], "echo printed nothing"
        assert json.loads(echo.stdout.readline())["data"] > 0
        echo.send_signal(signal.SIGINT)
        assert echo.wait(TIMEOUT_S) == 130
    finally:
        if echo.poll() is None:
            echo.kill()
            echo.wait()
        echo.stdout.close()
        echo.stderr.close()


def test_topic_pub_reaches_a_component(system: System) -> None:
    done = ok("topic", "pub", "command", "String", "{data: hello}")
    assert done.strip() == "published 1 std_msgs/msg/String message(s) on /cli/command"
    assert ok("call", "worker", "last_command").strip() == "hello"
    assert ok_json("topic", "pub", "/cli/command", "std_msgs/msg/String", "{data: again}", "--rate", "20",
                   "--count", "3") == {"topic": "/cli/command", "type": "std_msgs/msg/String", "published": 3}
    assert ok("call", "worker", "last_command").strip() == "again"


def test_topic_bad_input_and_deadlines(system: System) -> None:
    assert refused(2, "topic", "echo", "/cli/cont", "-c", "1") == (
        "aiosugar: unknown topic '/cli/cont' (close matches: /cli/count)")
    assert refused(2, "topic", "hz", "levl") == "aiosugar: unknown topic 'levl' (close matches: level)"
    assert refused(2, "topic", "pub", "/cli/command", "Strng", "{data: x}").startswith(
        "aiosugar: unknown type 'Strng' (close matches: String")
    assert refused(2, "topic", "pub", "/cli/count", "String", "{data: x}") == (
        "aiosugar: topic '/cli/count' has type std_msgs/msg/Int32, not std_msgs/msg/String")
    assert refused(2, "topic", "pub", "/cli/command", "String", "{dat: x}") == (
        "aiosugar: bad std_msgs/msg/String: dat: std_msgs/msg/String has no field 'dat'; its fields are: "
        "data")
    assert refused(2, "topic", "echo", "count", "--count", "0") == (
        "aiosugar: --count must be at least 1, not 0")
    # nobody publishes on /cli/command: the deadline ends the wait, saying how far it got
    assert refused(1, "topic", "echo", "/cli/command", "-c", "2", "--timeout", "1.5") == (
        "aiosugar: echo '/cli/command': not done within 1.5 s (--timeout): 0 of 2 message(s) received")
    assert refused(1, "topic", "pub", "/cli/nobody", "Int32", "{data: 1}", "--timeout", "1").startswith(
        "aiosugar: publish on '/cli/nobody': not done within 1 s (--timeout): fewer than 1 subscription(s)")
