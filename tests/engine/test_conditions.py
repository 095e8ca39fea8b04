"""Topics and the condition builder: every operator, paths, validation, composition, JSON."""

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import JointState, JoyFeedback
from std_msgs.msg import Bool, Byte, Char, Float32, Float64MultiArray, Int32, String

from aiosugar import Condition, Topic
from aiosugar._engine.blackboard import Entry
from aiosugar._engine.conditions import Leaf
from aiosugar.ros import UnknownTypeError

FLOAT = Topic("level", "Float32")
INT = Topic("count", "std_msgs/msg/Int32")
ARR = Topic("float_array", "Float64MultiArray")
TEXT = Topic("text", String)
FLAG = Topic("flag", "Bool")
JOINTS = Topic("joints", JointState)


def value(condition: Condition, **msgs) -> bool:
    """Evaluate over fresh entries (now = 0): topic name → message."""
    return condition.evaluate({name: Entry(msg, 0.0, i) for i, (name, msg) in enumerate(msgs.items())}, 0.0)


def arr(*data: float) -> Float64MultiArray:
    return Float64MultiArray(data=[float(x) for x in data])


@pytest.mark.parametrize(("condition", "msg", "expected"), [
    (FLOAT.msg.data == 2.0, Float32(data=2.0), True),
    (FLOAT.msg.data != 2.0, Float32(data=2.0), False),
    (FLOAT.msg.data > 1.0, Float32(data=2.0), True),
    (FLOAT.msg.data >= 2.0, Float32(data=2.0), True),
    (FLOAT.msg.data < 2.0, Float32(data=2.0), False),
    (FLOAT.msg.data <= 2.0, Float32(data=2.0), True),
    (FLOAT.msg.data > 1, Float32(data=2.0), True),  # int reference on a float field
    (INT.msg.data > 1.5, Int32(data=2), True),  # float reference on an int field
    (INT.msg.data.is_in([1, 2, 3]), Int32(data=2), True),  # is_in on a scalar
    (INT.msg.data.not_in((1, 3)), Int32(data=2), True),
    (TEXT.msg.data.is_in("abcdef"), String(data="cd"), True),
    (TEXT.msg.data.contains("ell"), String(data="hello"), True),
    (TEXT.msg.data.not_contains("xyz"), String(data="hello"), True),
    (ARR.msg.data.contains_any([1.0, 10.0]), arr(1, 2, 3, 4), True),
    (ARR.msg.data.contains_any([10.0, 20.0]), arr(1, 2, 3, 4), False),
    (ARR.msg.data.contains_all([1, 2, 3]), arr(1, 2, 3, 4), True),
    (ARR.msg.data.contains_all([1, 5]), arr(1, 2, 3, 4), False),
    (ARR.msg.data.not_contains_any([7.0, 8.0]), arr(1, 2), True),
    (ARR.msg.data.not_contains_all([1.0, 8.0]), arr(1, 2), True),
    (ARR.msg.data.contains(2.0), arr(1, 2), True),
    (ARR.msg.data.contains([1.0, 2.0]), arr(1, 2), True),
    (ARR.msg.data == [30.0, 40.0], arr(30, 40), True),
    (ARR.msg.data == (30, 40), arr(30, 40), True),
    (ARR.msg.data[0] > 5, arr(30, 40), True),  # indexing
    (ARR.msg.data[5] > 5, arr(30, 40), False),  # index out of range: False, not an error
    (FLAG.msg.data.is_true(), Bool(data=True), True),
    (FLAG.msg.data.is_false(), Bool(data=True), False),
    (~FLAG.msg.data, Bool(data=False), True),
    (JOINTS.msg.name.contains("elbow"), JointState(name=["shoulder", "elbow"]), True),
    (JOINTS.msg.position[1] < 0.5, JointState(position=[1.0, 0.2]), True),
])
def test_operators(condition: Condition, msg, expected: bool) -> None:
    assert value(condition, **{condition.leaves().__next__().topic.name: msg}) is expected


def test_byte_and_char_fields() -> None:
    byte, char = Topic("byte", "std_msgs/msg/Byte"), Topic("char", "std_msgs/msg/Char")
    assert value(byte.msg.data == b"\x01", byte=Byte(data=b"\x01"))
    assert value(char.msg.data == 65, char=Char(data=65))
    with pytest.raises(TypeError, match="a bytes"):
        byte.msg.data == 1  # noqa: B015


def test_fields_named_name_and_type_are_addressable() -> None:
    status = Topic("diag", DiagnosticStatus)
    feedback = Topic("joy_feedback", JoyFeedback)
    assert value(status.msg.name == "motor", diag=DiagnosticStatus(name="motor"))
    assert value(feedback.msg.type == 1, joy_feedback=JoyFeedback(type=1))


def test_invalid_path_lists_the_available_fields() -> None:
    with pytest.raises(AttributeError, match=r"has no field 'dat'; its fields are: data"):
        FLOAT.msg.dat  # noqa: B018
    with pytest.raises(AttributeError, match="pose"):
        Topic("odom", "Odometry").msg.pose.position  # noqa: B018
    with pytest.raises(TypeError, match="cannot be indexed"):
        FLOAT.msg.data[0]
    with pytest.raises(TypeError, match="an index must be an int"):
        ARR.msg.data["x"]


@pytest.mark.parametrize("build", [
    lambda: FLOAT.msg.data == "high",
    lambda: TEXT.msg.data > 3,
    lambda: FLAG.msg.data > True,
    lambda: ARR.msg.data == ["a"],
    lambda: ARR.msg.data > 1.0,
    lambda: INT.msg.data.contains(1),
    lambda: FLOAT.msg.data.is_true(),
    lambda: ~FLOAT.msg.data,
    lambda: FLOAT.msg.data == None,  # noqa: E711
    lambda: ARR.msg.data.contains_any(1.0),
])
def test_incompatible_reference_is_a_build_time_error(build) -> None:
    with pytest.raises(TypeError, match="cannot apply"):
        build()


def test_python_boolean_operators_are_refused() -> None:
    a, b = FLOAT.msg.data > 1.0, FLOAT.msg.data < 5.0
    with pytest.raises(TypeError, match="combine conditions with &"):
        a and b  # noqa: B018
    with pytest.raises(TypeError, match="combine conditions with &"):
        1.0 < FLOAT.msg.data < 5.0  # noqa: B015


def test_composition_with_conditions_and_topics() -> None:
    both = (FLOAT.msg.data > 1.0) & FLAG
    assert value(both, level=Float32(data=2.0), flag=Bool())
    assert not value(both, level=Float32(data=2.0))
    assert value(FLAG | FLOAT, level=Float32())
    assert value(FLOAT & FLAG, level=Float32(), flag=Bool())
    assert value(~(FLOAT.msg.data > 1.0), flag=Bool())  # NOT over a missing topic is True
    three = (FLOAT.msg.data > 1.0) & (FLAG.msg.data.is_true()) & INT
    assert len(three.children) == 3
    assert [t.name for t in three.topics()] == ["level", "flag", "count"]
    with pytest.raises(TypeError, match="cannot combine"):
        (FLOAT.msg.data > 1.0) & 3


def test_expired_entry_is_missing() -> None:
    short = Topic("level", "Float32", data_timeout=0.5)
    condition = short.msg.data > 1.0
    assert condition.evaluate({"level": Entry(Float32(data=2.0), 10.0, 1)}, 10.5)
    assert not condition.evaluate({"level": Entry(Float32(data=2.0), 10.0, 1)}, 10.51)


def test_json_round_trip_is_exact_and_carries_the_ttl() -> None:
    condition = ((Topic("level", "Float32", data_timeout=3.5).msg.data > 1) & ~FLAG.msg.data.is_true()) \
        | ARR.msg.data.contains_all((1.0, 2.0)) | (ARR.msg.data[1] == 4.0)
    text = condition.to_json()
    again = Condition.from_json(text)
    assert again == condition
    assert again.to_json() == text
    assert again.leaves().__next__().topic.data_timeout == 3.5


def test_bad_json_is_refused() -> None:
    leaf = (FLOAT.msg.data > 7.5).to_json()
    with pytest.raises(ValueError, match="unknown operator 'bigger'"):
        Condition.from_json(leaf.replace("greater_than", "bigger"))
    with pytest.raises(ValueError, match="version 1"):
        Condition.from_json(leaf.replace('"version": 1', '"version": 7'))
    with pytest.raises(TypeError, match="cannot apply"):
        Condition.from_json(leaf.replace("7.5", '"high"'))
    with pytest.raises(AttributeError, match="no field"):
        Condition.from_json(leaf.replace('["data"]', '["value"]'))


def test_message_reference_cannot_be_serialised() -> None:
    condition = Topic("pair", "std_msgs/msg/ColorRGBA").msg == __import__("std_msgs.msg").msg.ColorRGBA()
    with pytest.raises(TypeError, match="not JSON-serialisable"):
        condition.to_json()


def test_topic_validation_and_keys() -> None:
    assert Topic("level", Float32).msg_type == "std_msgs/msg/Float32"
    with pytest.raises(UnknownTypeError, match="Flot32"):
        Topic("x", "Flot32")
    for bad in (0, -1.0, float("inf"), "1"):
        with pytest.raises(ValueError, match="data_timeout"):
            Topic("x", "Float32", data_timeout=bad)
    with pytest.raises(ValueError, match="non-empty"):
        Topic("", "Float32")
    with pytest.raises(TypeError, match="qos_profile"):
        Topic("x", "Float32", qos_profile="best effort")
    assert Topic("battery", "Float32").key("/robot") == "/robot/battery"
    assert Topic("/battery", "Float32").key("/robot") == "/battery"
    assert Topic("~/battery", "Float32").key("/robot", "monitor") == "/robot/monitor/battery"
    assert Topic("level", "Float32", qos_profile=5).qos_profile.depth == 5


def test_hand_built_leaf_is_what_the_engine_guards_against() -> None:
    broken = Leaf(FLOAT, ("data",), "greater_than", "x")  # bypasses build-time checks
    with pytest.raises(TypeError):
        value(broken, level=Float32(data=1.0))
