"""Messages and parameter values as plain data (``aiosugar.ros.plain``), both ways: nested
messages, sequences, bytes and numbers; a refused value names its field and what it takes."""

from __future__ import annotations

import pytest
from geometry_msgs.msg import Twist
from rcl_interfaces.msg import ParameterType
from std_msgs.msg import Float32, Int32, String, UInt8MultiArray

from aiosugar.ros.plain import (
    from_plain,
    parameter_type_name,
    parameter_value,
    plain_parameter,
    to_plain,
)


def test_a_message_round_trips_through_plain_data() -> None:
    twist = from_plain(Twist, {"linear": {"x": 1, "y": 2.5}})
    assert twist.linear.x == 1.0 and twist.linear.y == 2.5
    assert to_plain(twist) == {"linear": {"x": 1.0, "y": 2.5, "z": 0.0},
                               "angular": {"x": 0.0, "y": 0.0, "z": 0.0}}
    assert to_plain(from_plain(UInt8MultiArray, {"data": [1, 2]})) == {
        "layout": {"dim": [], "data_offset": 0}, "data": [1, 2]}
    assert to_plain(from_plain(Float32, None)) == {"data": 0.0}


@pytest.mark.parametrize(("cls", "data", "message"), [
    (Twist, {"linar": {}},
     "linar: geometry_msgs/msg/Twist has no field 'linar'; its fields are: linear, angular"),
    (Twist, {"linear": {"x": "fast"}}, r"linear.x: 'fast' does not fit \(float expected\)"),
    (Int32, {"data": 1.5}, r"data: 1.5 does not fit \(int expected\)"),
    (String, {"data": 3}, r"data: 3 does not fit \(str expected\)"),
    (UInt8MultiArray, {"data": [1, "a"]}, r"data\[1\]: 'a' does not fit"),
    (Twist, {"linear": 3}, "linear: a geometry_msgs/msg/Vector3 is given as a mapping of its fields"),
    (Float32, [1], "std_msgs/msg/Float32: a std_msgs/msg/Float32 is given as a mapping"),
])
def test_a_refused_value_names_its_field(cls: type, data: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        from_plain(cls, data)


@pytest.mark.parametrize(("value", "type_name", "plain"), [
    (True, "bool", True), (2, "integer", 2), (2.5, "double", 2.5), ("a", "string", "a"),
    ([1, 2], "integer_array", [1, 2]), ([1, 2.5], "double_array", [1.0, 2.5]),
    (["a", "b"], "string_array", ["a", "b"]), ([True], "bool_array", [True]),
])
def test_parameter_values_both_ways(value: object, type_name: str, plain: object) -> None:
    message = parameter_value(value)
    assert parameter_type_name(message) == type_name
    assert plain_parameter(message) == plain
    assert message.type != ParameterType.PARAMETER_NOT_SET


@pytest.mark.parametrize("value", [None, [], {"a": 1}, [1, "a"]])
def test_what_cannot_be_a_parameter_value(value: object) -> None:
    with pytest.raises(ValueError):
        parameter_value(value)
