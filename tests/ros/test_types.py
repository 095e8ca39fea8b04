"""Interface type resolution: classes, full names, short names, clear errors."""

import pytest
from nav_msgs.msg import Odometry
from std_msgs.msg import Float32, Float64MultiArray
from std_srvs.srv import Trigger
from test_msgs.action import Fibonacci

from aiosugar.ros import UnknownTypeError, resolve_type, type_name

SPELLINGS = [Float32, "std_msgs/msg/Float32", "std_msgs/Float32", "/std_msgs/msg/Float32", "Float32"]


@pytest.mark.parametrize("spec", SPELLINGS)
def test_message_spellings_resolve(spec: object) -> None:
    assert resolve_type(spec) is Float32


def test_short_names_sugarcoat_uses() -> None:
    from aiosugar_interfaces.msg import ComponentStatus

    assert resolve_type("Float64MultiArray") is Float64MultiArray
    assert resolve_type("Odometry") is Odometry
    assert resolve_type("ComponentStatus") is ComponentStatus


def test_services_and_actions() -> None:
    from aiosugar_interfaces.srv import ExecuteMethod

    assert resolve_type("std_srvs/srv/Trigger", "srv") is Trigger
    assert resolve_type("ExecuteMethod", "srv") is ExecuteMethod
    assert resolve_type("test_msgs/action/Fibonacci", "action") is Fibonacci
    assert type_name(Float32) == "std_msgs/msg/Float32"


def test_unknown_name_suggests_close_matches() -> None:
    with pytest.raises(UnknownTypeError, match=r"unknown ROS msg type 'Flaot32'.*did you mean Float32"):
        resolve_type("Flaot32")
    with pytest.raises(UnknownTypeError, match="no_such_pkg/msg/X"):
        resolve_type("no_such_pkg/msg/X")


def test_wrong_kind_and_wrong_value_are_refused() -> None:
    with pytest.raises(UnknownTypeError, match="not a ROS srv type"):
        resolve_type(Float32, "srv")
    with pytest.raises(UnknownTypeError, match="class or a name"):
        resolve_type(3.5)
    with pytest.raises(UnknownTypeError):
        resolve_type("std_msgs/srv/Float32")
