"""Plain-rclpy peer process: services and an action server the bridge tests talk to.

/peer/trigger (std_srvs/Trigger) answers at once; /peer/slow answers after 3 s;
/peer/fibonacci (test_msgs/Fibonacci) sends one feedback per step every 50 ms, rejects a
negative order and honours cancellation. Everything runs on one SingleThreadedExecutor with
coroutine callbacks (Jazzy's MultiThreadedExecutor busy-loops and can starve its workers).
"""

import rclpy
from lifetime import until_interrupted
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future
from std_srvs.srv import Trigger
from test_msgs.action import Fibonacci

_INT32_MAX = 2**31 - 1


async def ros_sleep(node: Node, seconds: float) -> None:
    """Sleep without blocking the executor: a one-shot timer completes an rclpy future."""
    done = Future()
    timer = None

    def fire() -> None:
        timer.cancel()
        done.set_result(None)

    timer = node.create_timer(seconds, fire)
    await done
    node.destroy_timer(timer)


def main() -> None:
    rclpy.init()
    node = rclpy.create_node("servers", namespace="peer")
    group = ReentrantCallbackGroup()

    def trigger(_req, resp):
        resp.success, resp.message = True, "peer"
        return resp

    async def slow(_req, resp):
        await ros_sleep(node, 3.0)
        resp.success = True
        return resp

    async def execute(goal_handle):
        sequence = [0, 1]
        for _ in range(1, goal_handle.request.order):
            if goal_handle.is_cancel_requested:
                goal_handle.canceled()
                return Fibonacci.Result(sequence=sequence)
            sequence.append((sequence[-1] + sequence[-2]) % _INT32_MAX)
            goal_handle.publish_feedback(Fibonacci.Feedback(sequence=sequence))
            await ros_sleep(node, 0.05)
        goal_handle.succeed()
        return Fibonacci.Result(sequence=sequence)

    node.create_service(Trigger, "trigger", trigger, callback_group=group)
    node.create_service(Trigger, "slow", slow, callback_group=group)
    ActionServer(node, Fibonacci, "fibonacci", execute, callback_group=group,
                 goal_callback=lambda goal: GoalResponse.REJECT if goal.order < 0 else GoalResponse.ACCEPT,
                 cancel_callback=lambda _goal: CancelResponse.ACCEPT)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    print("ready", flush=True)
    with until_interrupted(node):
        executor.spin()


if __name__ == "__main__":
    main()
