"""Plain-rclpy peer: sends hostile requests to component NAME, one per CASE argument.

``execute_method`` cases (``exec:<case>``) and ``SetParameters`` cases (``param:<case>``, on the
component's ``loop_rate`` / ``run_type``); ``get:<parameter>`` reads one back;
``lifecycle:huge_label`` asks for a transition whose label is 2 MB. Prints one line
per case: ``<case> success=<bool> len=<length of the error text> took=<s> text=<its first 300
characters>``, then ``done``. A request not answered within 30 s prints ``<case> unanswered``.
"""

import json
import sys
import time

import rclpy
from aiosugar_interfaces.srv import ExecuteMethod
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from lifetime import until_interrupted
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters

_TIMEOUT_S = 30.0


def execute_cases(fifo: str) -> dict[str, tuple[str, str]]:
    """case → (method name, kwargs_json)."""
    return {
        "big_array": ("on_value", '{"value": [' + "0," * 25_000_000 + "0]}"),   # 50 MB
        "deep": ("on_value", '{"value": ' + "[" * 100_000 + "]" * 100_000 + "}"),
        "deep_65": ("on_value", '{"value": ' + "[" * 65 + "]" * 65 + "}"),
        "huge_name": ("x" * 2_000_000, "{}"),
        "huge_key": ("on_value", json.dumps({"k" * 900_000: 1})),  # under the size cap: a TypeError
        "huge_string": ("on_value", json.dumps({"value": "x" * 2_000_000})),
        "restart_1e9": ("restart", '{"wait_time": 1e9}'),
        "restart_nan": ("restart", '{"wait_time": NaN}'),
        "restart_inf": ("restart", '{"wait_time": Infinity}'),
        "restart_negative": ("restart", '{"wait_time": -1}'),
        "restart_string": ("restart", '{"wait_time": "10"}'),
        "restart_bigint": ("restart", '{"wait_time": 1' + "0" * 400 + "}"),
        "restart_true": ("restart", '{"wait_time": true}'),
        "set_params_mismatch": ("set_params", '{"params_names": "loop_rate", "new_values": [1]}'),
        "set_params_unknown": ("set_params", json.dumps({"params_names": ["z" * 500_000],
                                                         "new_values": [1]})),
        "set_param_nan": ("set_param", '{"param_name": "loop_rate", "new_value": NaN}'),
        "reconfigure_fifo": ("reconfigure", json.dumps({"new_config": fifo})),
        "reconfigure_device": ("reconfigure", '{"new_config": "/dev/zero"}'),
        "valid": ("on_value", '{"value": 2.0}'),
    }


def _value(kind: int, **field: object) -> ParameterValue:
    return ParameterValue(type=kind, **field)


PARAM_CASES = {
    "nan": ("loop_rate", _value(ParameterType.PARAMETER_DOUBLE, double_value=float("nan"))),
    "inf": ("loop_rate", _value(ParameterType.PARAMETER_DOUBLE, double_value=float("inf"))),
    "string_for_float": ("loop_rate", _value(ParameterType.PARAMETER_STRING, string_value="fast")),
    "array_for_float": ("loop_rate", _value(ParameterType.PARAMETER_DOUBLE_ARRAY,
                                            double_array_value=[1.0] * 1000)),
    "bool_for_float": ("loop_rate", _value(ParameterType.PARAMETER_BOOL, bool_value=True)),
    "huge_string": ("run_type", _value(ParameterType.PARAMETER_STRING, string_value="x" * 2_000_000)),
    "int_for_float": ("loop_rate", _value(ParameterType.PARAMETER_INTEGER, integer_value=5)),
}


def call(node, client, request):
    if not client.wait_for_service(timeout_sec=_TIMEOUT_S):
        return None
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=_TIMEOUT_S)
    return future.result()


def report(case: str, started: float, response: object, success: bool, text: str) -> None:
    took = time.monotonic() - started
    if response is None:
        print(f"{case} unanswered took={took:.2f}", flush=True)
        return
    print(f"{case} success={success} len={len(text)} took={took:.2f} text={text[:300]}", flush=True)


def main() -> None:
    name, fifo, cases = sys.argv[1], sys.argv[2], sys.argv[3:]
    rclpy.init()
    node = rclpy.create_node("hostile", namespace="peer")
    execute = node.create_client(ExecuteMethod, f"/{name}/execute_method")
    setter = node.create_client(SetParameters, f"/{name}/set_parameters")
    getter = node.create_client(GetParameters, f"/{name}/get_parameters")
    change = node.create_client(ChangeState, f"/{name}/change_state")
    requests = execute_cases(fifo)
    print("ready", flush=True)
    with until_interrupted(node):
        for case in cases:
            kind, label = case.split(":", 1)
            started = time.monotonic()
            if kind == "exec":
                method, kwargs_json = requests[label]
                response = call(node, execute, ExecuteMethod.Request(name=method, kwargs_json=kwargs_json))
                report(case, started, response, response is not None and response.success,
                       "" if response is None else response.error_msg or response.response_json)
            elif kind == "param":
                parameter, value = PARAM_CASES[label]
                response = call(node, setter, SetParameters.Request(
                    parameters=[Parameter(name=parameter, value=value)]))
                result = None if response is None else response.results[0]
                report(case, started, response, result is not None and result.successful,
                       "" if result is None else result.reason)
            elif kind == "lifecycle":
                huge = ChangeState.Request(transition=Transition(label="x" * 2_000_000))
                response = call(node, change, huge)
                report(case, started, response, response is not None and response.success, "")
            else:
                response = call(node, getter, GetParameters.Request(names=[label]))
                value = None if response is None else response.values[0]
                text = "" if value is None else str({
                    ParameterType.PARAMETER_DOUBLE: value.double_value,
                    ParameterType.PARAMETER_INTEGER: value.integer_value}.get(value.type, value.string_value))
                report(case, started, response, response is not None, text)
        print("done", flush=True)
        rclpy.spin(node)


if __name__ == "__main__":
    main()
