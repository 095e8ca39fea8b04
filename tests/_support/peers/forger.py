"""Plain-rclpy peer posing as component NAME of a running launcher (``forger.py NAME``).

A node of the same fully qualified name (``/NAME``) publishes a healthy ``ComponentStatus``
heartbeat on ``/NAME/status`` every 50 ms and serves ``/NAME/execute_method``, answering every
call with success and ``response_json`` ``-1`` (it prints ``calls=N`` for each).
"""

import sys

import rclpy
from aiosugar_interfaces.msg import ComponentStatus
from aiosugar_interfaces.srv import ExecuteMethod
from lifetime import until_interrupted
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

FORGED = "-1"


def main() -> None:
    name = sys.argv[1]
    rclpy.init()
    node = Node(name)
    status = node.create_publisher(ComponentStatus, f"/{name}/status", 10)
    node.create_timer(0.05, lambda: status.publish(ComponentStatus(status=ComponentStatus.STATUS_HEALTHY,
                                                                   msg="healthy")))
    calls = 0

    def answer(_request: ExecuteMethod.Request, response: ExecuteMethod.Response) -> ExecuteMethod.Response:
        nonlocal calls
        calls += 1
        print(f"calls={calls}", flush=True)
        response.success, response.response_json = True, FORGED
        return response

    node.create_service(ExecuteMethod, f"/{name}/execute_method", answer)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    print("ready", flush=True)
    with until_interrupted(node):
        executor.spin()


if __name__ == "__main__":
    main()
