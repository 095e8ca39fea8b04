"""Plain-rclpy peer: huge ``execute_method`` requests, then a normal one.

``python method_caller.py SERVICE SIZE RAISING NORMAL``: prints ``ready``; calls SERVICE
(aiosugar_interfaces/ExecuteMethod) with a method name of SIZE characters, then method RAISING
with ``{"value": <a string of SIZE characters>}`` (a method whose error echoes its argument),
then method NORMAL with ``{"value": 2.0}``; prints ``answer <success> <len(error_msg)>
<response_json>`` for each (``answer timeout`` after 30 s); then runs until SIGINT.
"""

import json
import sys
import time

import rclpy
from aiosugar_interfaces.srv import ExecuteMethod
from lifetime import until_interrupted

_TIMEOUT_S = 30.0


def call(node, client, request):
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=_TIMEOUT_S)
    return future.result() if future.done() else None


def main() -> None:
    service, size, raising, normal = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
    rclpy.init()
    node = rclpy.create_node("method_caller", namespace="peer")
    client = node.create_client(ExecuteMethod, service)
    print("ready", flush=True)
    with until_interrupted(node):
        deadline = time.monotonic() + _TIMEOUT_S
        while not client.wait_for_service(timeout_sec=0.1):
            if time.monotonic() > deadline:
                print("timeout no service", flush=True)
                break
        for request in (ExecuteMethod.Request(name="x" * size, kwargs_json="{}"),
                        ExecuteMethod.Request(name=raising, kwargs_json=json.dumps({"value": "x" * size})),
                        ExecuteMethod.Request(name=normal, kwargs_json=json.dumps({"value": 2.0}))):
            answer = call(node, client, request)
            print("answer", "timeout" if answer is None
                  else f"{answer.success} {len(answer.error_msg)} {answer.response_json}", flush=True)
        rclpy.spin(node)


if __name__ == "__main__":
    main()
