"""Plain-rclpy peer: publishes Float32 VALUE on TOPIC every 100 ms (latched by repetition).

Repeating lets a subscriber that matches late (a component process activated after the peer
started) still get the value; events in the tests take the first run they see.
"""

import sys

import rclpy
from lifetime import until_interrupted
from std_msgs.msg import Float32


def main() -> None:
    topic, value = sys.argv[1], float(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node("level", namespace="peer")
    pub = node.create_publisher(Float32, topic, 10)
    node.create_timer(0.1, lambda: pub.publish(Float32(data=value)))
    print("ready", flush=True)
    with until_interrupted(node):
        rclpy.spin(node)


if __name__ == "__main__":
    main()
