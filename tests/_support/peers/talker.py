"""Plain-rclpy peer: once a subscriber matches on TOPIC, publishes COUNT Float64 (0.0, 1.0, ...).

An optional third argument is the history depth (default 1000): as deep as COUNT, nothing the
subscriber has not taken yet is ever overwritten.
"""

import sys

import rclpy
from lifetime import until_interrupted
from std_msgs.msg import Float64


def main() -> None:
    topic, count = sys.argv[1], int(sys.argv[2])
    depth = int(sys.argv[3]) if len(sys.argv) > 3 else 1000
    rclpy.init()
    node = rclpy.create_node("talker", namespace="peer")
    pub = node.create_publisher(Float64, topic, depth)
    print("ready", flush=True)
    with until_interrupted(node):
        while pub.get_subscription_count() == 0:
            rclpy.spin_once(node, timeout_sec=0.01)
        for i in range(count):
            pub.publish(Float64(data=float(i)))
        print("sent", count, flush=True)
        rclpy.spin(node)  # stay up (stopped by SIGINT) so reliable delivery completes


if __name__ == "__main__":
    main()
