"""Bounds on what peers and bursts can make a process hold: request size and nesting, the
``busy="queue"`` bound, parameter values, lifecycle arguments (unit level; the multi-process
scenarios are in ``tests/scenarios/faults/test_peer_input.py`` and ``test_bounded_waits.py``)."""

import asyncio
import json
import logging
import math
import os
from pathlib import Path

import pytest
from std_msgs.msg import Float32

from aiosugar import Action, Event, EventEngine, Topic
from aiosugar._component.config import read_sections
from aiosugar._component.execute_method import MAX_JSON_DEPTH, parse_kwargs
from aiosugar._component.parameters import MAX_STRING_CHARS, _refusal
from aiosugar._core.checks import is_positive_finite
from aiosugar._core.log import bounded as cut
from tests._support.waiting import until

A = Topic("a", "Float32")


def test_kwargs_over_the_size_cap_are_refused_before_parsing() -> None:
    with pytest.raises(ValueError, match="over the limit of 100"):
        parse_kwargs(json.dumps({"value": "x" * 200}), max_bytes=100)
    assert parse_kwargs(json.dumps({"value": 1})) == {"value": 1}
    assert parse_kwargs("  ") == {}


@pytest.mark.parametrize("depth", [MAX_JSON_DEPTH + 1, 1000, 100_000])
def test_kwargs_nested_deeper_than_the_cap_are_refused_with_a_reason(depth: int) -> None:
    document = '{"value": ' + "[" * (depth - 1) + "]" * (depth - 1) + "}"
    with pytest.raises(ValueError, match=f"nests deeper than the limit of {MAX_JSON_DEPTH}"):
        parse_kwargs(document, max_bytes=1 << 20)


def test_kwargs_at_the_nesting_cap_are_accepted() -> None:
    document = '{"value": ' + "[" * (MAX_JSON_DEPTH - 1) + "]" * (MAX_JSON_DEPTH - 1) + "}"
    assert isinstance(parse_kwargs(document)["value"], list)


def test_bad_json_errors_quote_little_of_the_input() -> None:
    with pytest.raises(ValueError) as error:
        parse_kwargs("{" + "x" * 500_000)
    assert len(str(error.value)) < 500
    assert cut("y" * 1000).endswith("(1000 characters)") and len(cut("y" * 1000)) < 250


def test_numbers_beyond_a_float_are_not_positive_finite() -> None:
    assert not is_positive_finite(10**400) and not is_positive_finite(math.nan)
    assert not is_positive_finite(math.inf) and is_positive_finite(10**300)


@pytest.mark.parametrize(("current", "value", "reason"), [
    (1.0, "fast", "takes a float, not a value of type str"),
    (1.0, True, "takes a float, not a value of type bool"),
    (1.0, [1.0], "takes a float, not a value of type array"),
    (1.0, math.nan, "must be a number, not NaN"),
    (1, 2.5, "takes a int, not a value of type float"),
    (True, 1, "takes a bool, not a value of type int"),
    ("a", "x" * (MAX_STRING_CHARS + 1), "over the limit"),
])
def test_parameter_values_of_the_wrong_type_nan_or_huge_are_refused(current, value, reason) -> None:
    assert reason in _refusal("field", current, value)


@pytest.mark.parametrize(("current", "value"), [(1.0, 5), (1.0, 2.5), (3, 4), (False, True), ("a", "b")])
def test_parameter_values_of_the_field_type_pass(current, value) -> None:
    assert _refusal("field", current, value) is None


def test_a_config_file_must_be_a_small_regular_file(tmp_path: Path) -> None:
    fifo = tmp_path / "config.yaml"
    os.mkfifo(fifo)
    with pytest.raises(ValueError, match="regular file"):
        read_sections(fifo, "x")
    with pytest.raises(ValueError, match=r"expected \.yaml"):
        read_sections("/dev/zero", "x")
    with pytest.raises(FileNotFoundError):
        read_sections(tmp_path / "missing.yaml", "x")
    big = tmp_path / "big.yaml"
    big.write_text("a: " + "x" * (2 << 20))
    with pytest.raises(ValueError, match="at most"):
        read_sections(big, "x")


@pytest.mark.parametrize("size", [0, -1, 1.5, True, "10"])
def test_queue_size_must_be_a_positive_int(size: object) -> None:
    with pytest.raises(ValueError, match="queue_size"):
        Event(A, busy="queue", queue_size=size)


def test_queue_size_travels_in_event_json() -> None:
    assert Event.from_json(Event(A, busy="queue", queue_size=7).to_json()).queue_size == 7


async def test_a_full_queue_drops_counts_and_logs_the_overflow(caplog) -> None:
    release = asyncio.Event()
    seen: list[float] = []

    async def slow(value: float) -> None:
        await release.wait()
        seen.append(value)

    event = Event(A, busy="queue", queue_size=3, name="bounded")
    engine = EventEngine()
    engine.add(event, Action(slow, args=(A.msg.data,)))
    caplog.set_level(logging.WARNING, "aiosugar.engine")
    async with engine:
        for x in range(10):
            engine.feed("a", Float32(data=float(x)))
        stats = engine.stats(event)
        assert (stats.triggers, stats.overflowed) == (10, 6)  # 1 running, 3 waiting
        release.set()
        await until(lambda: stats.runs == 4)
    assert seen == [0.0, 1.0, 2.0, 3.0]
    assert "has 3 queued triggers (its queue_size): trigger dropped" in caplog.text


@pytest.mark.parametrize("response_json", ["[" * 100_000 + "]" * 100_000, "{" + "x" * 100_000])
def test_an_unreadable_execute_method_answer_is_a_remote_action_error(response_json: str) -> None:
    from aiosugar_interfaces.srv import ExecuteMethod

    from aiosugar import RemoteActionError
    from aiosugar._component.execute_method import result_of

    with pytest.raises(RemoteActionError, match="unreadable answer") as error:
        result_of(ExecuteMethod.Response(success=True, response_json=response_json), "c", "m")
    assert len(str(error.value)) < 500
