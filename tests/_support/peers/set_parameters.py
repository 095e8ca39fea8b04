"""Plain-rclpy peer: sets parameters of node NAME through its SetParameters service, then reads
them back through GetParameters.

Arguments: NAME, then ``param=value`` pairs (a value that parses as a float is sent as a double,
anything else as a string). Prints ``<param> successful=<bool> reason=<text>`` per parameter,
then ``<param>=<value read back>`` per parameter, then ``done``.
"""

import sys

import rclpy
from lifetime import until_interrupted
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters

_TIMEOUT_S = 10.0


def call(node, client, request):
    if not client.wait_for_service(timeout_sec=_TIMEOUT_S):
        raise TimeoutError(f"{client.srv_name} not available")
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=_TIMEOUT_S)
    if future.result() is None:
        raise TimeoutError(f"{client.srv_name} did not answer")
    return future.result()


def value_of(text: str) -> ParameterValue:
    try:
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(text))
    except ValueError:
        return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=text)


def shown(value: ParameterValue) -> str:
    return str(value.double_value if value.type == ParameterType.PARAMETER_DOUBLE else value.string_value)


def main() -> None:
    name, pairs = sys.argv[1], [arg.split("=", 1) for arg in sys.argv[2:]]
    rclpy.init()
    node = rclpy.create_node("parameter_setter")
    setter = node.create_client(SetParameters, f"/{name}/set_parameters")
    getter = node.create_client(GetParameters, f"/{name}/get_parameters")
    print("ready", flush=True)
    with until_interrupted(node):
        request = SetParameters.Request(parameters=[Parameter(name=key, value=value_of(text))
                                                    for key, text in pairs])
        for (key, _), result in zip(pairs, call(node, setter, request).results, strict=True):
            print(f"{key} successful={result.successful} reason={result.reason}", flush=True)
        values = call(node, getter, GetParameters.Request(names=[key for key, _ in pairs])).values
        for (key, _), value in zip(pairs, values, strict=True):
            print(f"{key}={shown(value)}", flush=True)
        print("done", flush=True)
        rclpy.spin(node)


if __name__ == "__main__":
    main()
