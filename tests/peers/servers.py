"""Plain-rclpy peer process: services and an action server the bridge tests talk to.

/peer/trigger (std_srvs/Trigger) answers at once; /peer/slow answers after 3 s;
/peer/fibonacci (test_msgs/Fibonacci) sends one feedback per step every 50 ms, rejects a
negative order and honours cancellation.
"""

import time

import rclpy
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from std_srvs.srv import Trigger
from test_msgs.action import Fibonacci


def trigger(_req, resp):
    resp.success, resp.message = True, "peer"
    return resp


def slow(_req, resp):
    time.sleep(3.0)
    resp.success = True
    return resp


def execute(goal_handle):
    feedback = Fibonacci.Feedback(sequence=[0, 1])
    for _ in range(1, goal_handle.request.order):
        if goal_handle.is_cancel_requested:
            goal_handle.canceled()
            return Fibonacci.Result(sequence=list(feedback.sequence))
        feedback.sequence.append(feedback.sequence[-1] + feedback.sequence[-2])
        goal_handle.publish_feedback(feedback)
        time.sleep(0.05)
    goal_handle.succeed()
    return Fibonacci.Result(sequence=list(feedback.sequence))


def main() -> None:
    rclpy.init()
    node = rclpy.create_node("servers", namespace="peer")
    group = ReentrantCallbackGroup()
    node.create_service(Trigger, "trigger", trigger, callback_group=group)
    node.create_service(Trigger, "slow", slow, callback_group=group)
    ActionServer(node, Fibonacci, "fibonacci", execute, callback_group=group,
                 goal_callback=lambda goal: GoalResponse.REJECT if goal.order < 0 else GoalResponse.ACCEPT,
                 cancel_callback=lambda _goal: CancelResponse.ACCEPT)
    executor = MultiThreadedExecutor(num_threads=4)
    executor.add_node(node)
    print("ready", flush=True)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
