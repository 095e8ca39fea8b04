"""Plain-rclpy peer standing in for the publisher component of Sugarcoat's event tests.

At 20 Hz: ``float_array`` alternates [1, 2, 3, 4] and [30, 40]; ``publisher_component/status`` is
healthy; ``bool_topic`` is True; ``float_test`` is 45.0.
"""

import rclpy
from aiosugar_interfaces.msg import ComponentStatus
from lifetime import until_interrupted
from std_msgs.msg import Bool, Float32, Float64MultiArray


def main() -> None:
    rclpy.init()
    node = rclpy.create_node("publisher_component")
    arrays = node.create_publisher(Float64MultiArray, "float_array", 10)
    status = node.create_publisher(ComponentStatus, "publisher_component/status", 10)
    flag = node.create_publisher(Bool, "bool_topic", 10)
    level = node.create_publisher(Float32, "float_test", 10)
    tick = 0

    def publish() -> None:
        nonlocal tick
        tick += 1
        arrays.publish(Float64MultiArray(data=[1.0, 2.0, 3.0, 4.0] if tick % 2 else [30.0, 40.0]))
        status.publish(ComponentStatus(status=ComponentStatus.STATUS_HEALTHY))
        flag.publish(Bool(data=True))
        level.publish(Float32(data=45.0))

    node.create_timer(0.05, publish)
    print("ready", flush=True)
    with until_interrupted(node):
        rclpy.spin(node)


if __name__ == "__main__":
    main()
