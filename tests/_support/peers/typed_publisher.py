"""Plain-rclpy peer: publishes Float64 (VALUE, default 1.0) on TOPIC every 100 ms, as node
``/peer/typed_publisher``: the publisher of the type another subscriber does not expect."""

import sys

import rclpy
from lifetime import until_interrupted
from std_msgs.msg import Float64


def main() -> None:
    topic = sys.argv[1]
    value = float(sys.argv[2]) if len(sys.argv) > 2 else 1.0
    rclpy.init()
    node = rclpy.create_node("typed_publisher", namespace="peer")
    pub = node.create_publisher(Float64, topic, 10)
    node.create_timer(0.1, lambda: pub.publish(Float64(data=value)))
    print("ready", flush=True)
    with until_interrupted(node):
        rclpy.spin(node)


if __name__ == "__main__":
    main()
