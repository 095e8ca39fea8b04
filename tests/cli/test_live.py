"""What the commands on a running system share, without ROS: how a name is resolved among the
graph's, its close matches, and how arguments, parameter values and message fields are read."""

from __future__ import annotations

import pytest

from aiosugar._cli.app import EXIT_USAGE, CliError
from aiosugar._cli.call import parse_arguments, unknown_method
from aiosugar._cli.live import resolve, unknown_name, visible
from aiosugar._cli.param import parse_value, shown
from aiosugar._cli.topic import parse_fields, rate_of

GRAPH = ["/planner", "/robot/planner", "/robot/driver", "/robot2/driver", "/robot/_hidden"]


@pytest.mark.parametrize(("name", "namespace", "expected"), [
    ("/robot/driver", "", "/robot/driver"),
    ("/robot/driver/", "", "/robot/driver"),
    ("/driver", "", None),
    ("driver", "robot2", "/robot2/driver"),
    ("driver", "/robot2/", "/robot2/driver"),
    ("planner", "", "/planner"),  # the root first
    ("planner", "robot", "/robot/planner"),
    ("robot/planner", "", "/robot/planner"),
    ("nobody", "", None),
])
def test_a_name_resolves_among_the_graphs(name: str, namespace: str, expected: str | None) -> None:
    assert resolve(name, namespace, GRAPH, "component") == expected


def test_a_bare_name_in_two_namespaces_is_ambiguous() -> None:
    with pytest.raises(CliError) as caught:
        resolve("driver", "", GRAPH, "component")
    assert caught.value.code == EXIT_USAGE
    assert caught.value.message == ("component 'driver' is ambiguous: /robot/driver, /robot2/driver (give "
                                    "--namespace or its full name)")


def test_close_matches_of_bare_and_full_names() -> None:
    assert unknown_name("component", "planer", GRAPH).message == (
        "unknown component 'planer' (close matches: planner)")
    topics = ["/cli/count", "/cli/command", "/cli/counter/status", "/cli/level"]
    assert unknown_name("topic", "/cli/cont", topics).message == (
        "unknown topic '/cli/cont' (close matches: /cli/count)")
    assert unknown_name("topic", "zzz", topics).message == "unknown topic 'zzz'"
    assert visible(GRAPH) == GRAPH[:4]


def test_call_arguments_are_yaml_values_over_a_json_object() -> None:
    assert parse_arguments(["a=1", "b=2.5", "c=true", "d=hi", "e=[1, 2]", "f=", "g={x: 1}"], None) == {
        "a": 1, "b": 2.5, "c": True, "d": "hi", "e": [1, 2], "f": "", "g": {"x": 1}}
    assert parse_arguments(["b=3"], '{"a": 1, "b": 2}') == {"a": 1, "b": 3}
    for pairs, kwargs, message in [(["1a=2"], None, "argument '1a=2' is not KEY=VALUE"),
                                   (["a=[1"], None, r"argument 'a': '\[1' is not a YAML value"),
                                   ([], "{", "--kwargs is not JSON"),
                                   (["d=2024-01-01"], None, "the arguments cannot be sent as JSON")]:
        with pytest.raises(CliError, match=message):
            parse_arguments(pairs, kwargs)


def test_parameter_values_and_message_fields_are_read_as_ros2_reads_them() -> None:
    assert [parse_value(text) for text in ("2", "2.0", "true", "[1, 2]", "'2'", "hello")] == [
        2, 2.0, True, [1, 2], "2", "hello"]
    for text in ("{a: 1}", "", "[[1]]"):
        with pytest.raises(CliError, match="is not a parameter value"):
            parse_value(text)
    assert shown("x") == "x" and shown([1, 2]) == "[1, 2]" and shown(True) == "true"
    assert parse_fields("{data: 1.5}") == {"data": 1.5} and parse_fields("{}") == {}
    assert parse_fields("") is None
    with pytest.raises(CliError, match="must be a YAML mapping"):
        parse_fields("[1]")


def test_the_rate_of_arrival_times() -> None:
    measured = rate_of([0.0, 0.1, 0.2, 0.4])
    assert measured["rate_hz"] == pytest.approx(7.5)
    period = measured["period_s"]
    assert period["min"] == pytest.approx(0.1) and period["max"] == pytest.approx(0.2)


def test_an_unknown_method_is_matched_among_those_the_refusal_lists() -> None:
    from aiosugar._component.execute_method import METHODS_ARE

    refusal = ("component 'c' does not have a method with requested name 'strat' decorated with "
               f"@component_action or @component_fallback{METHODS_ARE}restart, start, stop")
    assert unknown_method("strat", "/c", refusal).message == (
        "unknown method 'strat' of component '/c' (close matches: start, restart)")
    assert unknown_method("zzz", "/c", refusal).message == (
        "unknown method 'zzz' of component '/c' (none of its 3 method(s) decorated with @component_action "
        "or @component_fallback is like it)")
    older = "component 'c' does not have a method with requested name 'strat'"  # lists nothing
    assert unknown_method("strat", "/c", older).message == (
        "unknown method 'strat' of component '/c' (only methods decorated with @component_action or "
        "@component_fallback can be called)")
    assert unknown_method("x", "/c", refusal).code == EXIT_USAGE
