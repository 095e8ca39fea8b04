"""Hostile input from a plain rclpy peer on the ROS graph: every request is refused with a short,
clear message or bounded, and the component keeps serving, in both placements."""

import asyncio
import os
import re
import time
from pathlib import Path

import pytest

from aiosugar import Action, Event, Launcher, Topic
from tests._support.waiting import until
from tests.scenarios.faults.components import Victim

MIB = 1024 * 1024
#: the longest error text any hostile request may get back (peer input quoted at most ~200 chars)
MAX_TEXT = 1000

EXECUTE_REFUSALS = {  # case → what the error says
    "big_array": "over the limit of 1048576",
    "deep": "nests deeper than the limit of 64",
    "deep_65": "nests deeper than the limit of 64",
    "huge_name": "does not have a method",
    "huge_key": "unexpected keyword argument",
    "huge_string": "over the limit of 1048576",
    "restart_1e9": "wait_time must be a number of seconds from 0 to 60",
    "restart_nan": "wait_time must be",
    "restart_inf": "wait_time must be",
    "restart_negative": "wait_time must be",
    "restart_string": "wait_time must be",
    "restart_bigint": "wait_time must be",
    "restart_true": "wait_time must be",
    "set_params_mismatch": "names but",
    "set_params_unknown": "has no configuration field",
    "set_param_nan": "loop_rate must be a number",
    "reconfigure_fifo": "expected a regular file",
    "reconfigure_device": "expected .yaml",
}
PARAM_REFUSALS = {
    "nan": "loop_rate must be a number",
    "inf": "loop_rate must be a number within",
    "string_for_float": "loop_rate takes a float, not a value of type str",
    "array_for_float": "loop_rate takes a float, not a value of type array",
    "bool_for_float": "loop_rate takes a float, not a value of type bool",
    "huge_string": "over the limit of 65536",
}
LINE = re.compile(r"(?P<case>\S+) success=(?P<success>\w+) len=(?P<len>\d+) took=(?P<took>[\d.]+) "
                  r"text=(?P<text>.*)")


def reset_peak_rss(pid: int) -> int:
    """Reset the peak RSS of ``pid`` (Linux ``clear_refs``); its current RSS in KiB."""
    Path(f"/proc/{pid}/clear_refs").write_text("5")
    return vm_kib(pid, "VmRSS")


def vm_kib(pid: int, field: str) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise KeyError(field)


def results(lines: list[str]) -> dict[str, dict[str, str]]:
    found = {}
    for line in lines:
        match = LINE.fullmatch(line)
        if match:
            found[match["case"]] = match.groupdict()
        assert "unanswered" not in line, line
    return found


async def hostile(peer, name: str, tmp_path: Path, cases: list[str], timeout: float = 240) -> dict[str, dict]:
    fifo = tmp_path / "config.yaml"
    os.mkfifo(fifo)
    sender = peer("hostile.py", name, str(fifo), *cases)
    await asyncio.to_thread(sender.wait_for_line, "done", timeout)
    return results(sender.lines)


@pytest.mark.slow
@pytest.mark.timeout(400)
@pytest.mark.parametrize("multiprocessing", [False, True], ids=["in-process", "multiprocess"])
async def test_execute_method_refuses_oversized_deep_and_out_of_range_requests_in_bounded_memory(
        peer, record, tmp_path: Path, multiprocessing: bool) -> None:
    victim = Victim()
    launcher = Launcher()
    launcher.add_pkg([victim], multiprocessing=multiprocessing)
    async with launcher:
        pid = launcher._processes["victim"].pid if multiprocessing else os.getpid()
        rss_before = reset_peak_rss(pid)
        started = time.monotonic()
        cases = [f"exec:{case}" for case in (*EXECUTE_REFUSALS, "valid")] + ["lifecycle:huge_label"]
        found = await hostile(peer, "victim", tmp_path, cases)
        seconds = time.monotonic() - started
        peak_growth_mib = (vm_kib(pid, "VmHWM") - rss_before) / 1024
        for case, reason in EXECUTE_REFUSALS.items():
            result = found[f"exec:{case}"]
            assert result["success"] == "False" and reason in result["text"], (case, result)
            assert int(result["len"]) < MAX_TEXT, (case, result["len"])
        assert found["exec:valid"]["success"] == "True" and found["exec:valid"]["text"] == "2.0"
        assert found["lifecycle:huge_label"]["success"] == "False"
        # still serving (an async action: a sync one would leave a worker thread at exit)
        assert await launcher.execute(Action(victim.on_value, args=(3.0,))) == 3.0
        host = launcher._processes["victim"] if multiprocessing else victim
        assert host.lifecycle_state == "active"
    print(f"hostile execute_method: {len(EXECUTE_REFUSALS)} refusals in {seconds:.1f} s, "
          f"peak RSS growth {peak_growth_mib:.0f} MiB")
    assert peak_growth_mib < 300  # a 50 MB array parsed into Python objects grew it by ~500 MiB
    record(True, seconds)


@pytest.mark.parametrize("multiprocessing", [False, True], ids=["in-process", "multiprocess"])
async def test_set_parameters_refuses_wrong_types_nan_inf_and_huge_strings(
        peer, record, tmp_path: Path, multiprocessing: bool) -> None:
    victim = Victim()
    launcher = Launcher()
    launcher.add_pkg([victim], multiprocessing=multiprocessing)
    async with launcher:
        started = time.monotonic()
        cases = [*(f"param:{case}" for case in PARAM_REFUSALS), "get:loop_rate", "param:int_for_float",
                 "get:loop_rate"]
        found = await hostile(peer, "victim", tmp_path, cases)
        seconds = time.monotonic() - started
        for case, reason in PARAM_REFUSALS.items():
            result = found[f"param:{case}"]
            assert result["success"] == "False" and reason in result["text"], (case, result)
            assert int(result["len"]) < MAX_TEXT, (case, result["len"])
        assert found["param:int_for_float"]["success"] == "True"
        gets = [line for line in found.values() if line["case"] == "get:loop_rate"]
        assert gets and gets[-1]["text"] in ("5", "5.0")
        host = launcher._processes["victim"] if multiprocessing else victim
        assert host.lifecycle_state == "active"
    record(True, seconds)


QUEUE_BURST = 20_000
#: reliable and deep enough that every message of the burst reaches the engine
QUEUED = Topic("qburst", "Float64", qos_profile=QUEUE_BURST)


@pytest.mark.parametrize("multiprocessing", [False, True], ids=["in-process", "multiprocess"])
async def test_a_burst_beyond_queue_size_is_counted_and_logged_as_overflow_in_bounded_memory(
        peer, record, capfd, caplog, multiprocessing: bool) -> None:
    victim = Victim()
    burst = Event(QUEUED, busy="queue", queue_size=50, name="qburst")
    launcher = Launcher()
    launcher.add_pkg([victim], multiprocessing=multiprocessing,
                     events_actions={burst: Action(victim.on_burst)})
    async with launcher:
        pid = launcher._processes["victim"].pid if multiprocessing else os.getpid()
        rss_before = reset_peak_rss(pid)
        started = time.monotonic()
        talker = peer("talker.py", "/qburst", str(QUEUE_BURST), str(QUEUE_BURST))
        await asyncio.to_thread(talker.wait_for_line, "sent", 60)
        if multiprocessing:
            seconds = await until(lambda: "queued triggers (its queue_size): trigger dropped"
                                  in capfd.readouterr().err, 60, "the overflow warning")
        else:
            stats = victim.engine.stats(burst)
            await until(lambda: stats.runs + stats.overflowed == QUEUE_BURST, 60, "every trigger counted")
            seconds = time.monotonic() - started
            assert stats.overflowed > 0 and victim.count == stats.runs and stats.dropped == 0
            assert "queued triggers (its queue_size): trigger dropped" in caplog.text
        peak_growth_mib = (vm_kib(pid, "VmHWM") - rss_before) / 1024
        assert await launcher.execute(Action(victim.on_value, args=(1.0,))) == 1.0  # still serving
        talker.stop()
    print(f"queue bound: {QUEUE_BURST} triggers, peak RSS growth {peak_growth_mib:.0f} MiB")
    assert peak_growth_mib < 100
    record(True, seconds)
