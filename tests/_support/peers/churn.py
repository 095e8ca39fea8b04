"""Plain-rclpy peer process whose servers, publisher and subscriber appear and die, cycle after cycle.

``churn.py FIRST LAST CYCLE_S``: for cycles FIRST..LAST-1, create in node /churn/churn
- service ``fast`` (std_srvs/Trigger, answered at once) and ``hang`` (never answered),
- action ``fib`` (test_msgs/Fibonacci: order <= 1 succeeds at once, a longer one never ends),
- a publisher on ``data`` (std_msgs/Float64, published every 10 ms) and a subscriber on ``back``,
serve them for CYCLE_S seconds, destroy them all, and print ``cycle N``. Then it prints ``done``
and creates them once more, kept until it is killed (the test SIGKILLs it there, so those
entities and whatever waits on them die uncleanly).
"""

import sys
import time

import rclpy
from lifetime import until_interrupted
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import SingleThreadedExecutor
from rclpy.task import Future
from std_msgs.msg import Float64
from std_srvs.srv import Trigger
from test_msgs.action import Fibonacci


def main() -> None:
    first, last, cycle_s = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
    rclpy.init()
    node = rclpy.create_node("churn", namespace="churn")
    group = ReentrantCallbackGroup()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    received = 0

    def fast(_req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        resp.success, resp.message = True, "churn"
        return resp

    async def hang(_req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        await Future()  # never completed: the request dies with the service
        return resp

    async def execute(goal_handle) -> Fibonacci.Result:
        if goal_handle.request.order > 1:
            await Future()  # never ends: the goal dies with the server
        goal_handle.succeed()
        return Fibonacci.Result(sequence=[0, 1])

    def on_back(_msg: Float64) -> None:
        nonlocal received
        received += 1

    def create() -> list:
        pub = node.create_publisher(Float64, "data", 10)
        return [node.create_service(Trigger, "fast", fast, callback_group=group),
                node.create_service(Trigger, "hang", hang, callback_group=group),
                ActionServer(node, Fibonacci, "fib", execute, callback_group=group,
                             goal_callback=lambda _goal: GoalResponse.ACCEPT,
                             cancel_callback=lambda _goal: CancelResponse.ACCEPT),
                pub, node.create_subscription(Float64, "back", on_back, 10, callback_group=group),
                node.create_timer(0.01, lambda: pub.publish(Float64(data=1.0)), callback_group=group)]

    def destroy(entities: list) -> None:
        fast_srv, hang_srv, action, pub, sub, timer = entities
        node.destroy_timer(timer)
        node.destroy_service(fast_srv)
        node.destroy_service(hang_srv)
        action.destroy()
        node.destroy_publisher(pub)
        node.destroy_subscription(sub)

    print("ready", flush=True)
    with until_interrupted(node):
        for cycle in range(first, last):
            entities = create()
            end = time.monotonic() + cycle_s
            while (left := end - time.monotonic()) > 0:
                executor.spin_once(timeout_sec=left)
            destroy(entities)
            print(f"cycle {cycle} received {received}", flush=True)
        create()
        print("done", flush=True)
        while True:
            executor.spin_once(timeout_sec=1.0)


if __name__ == "__main__":
    main()
