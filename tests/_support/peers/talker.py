"""Plain-rclpy peer: once SUBSCRIBERS subscriptions match on TOPIC, publishes COUNT Float64
(0.0, 1.0, ...), at RATE messages per second (0: as fast as it can).

``talker.py TOPIC COUNT [DEPTH [RATE [SUBSCRIBERS]]]``: DEPTH is the history depth (default
1000; as deep as COUNT, nothing a subscriber has not taken yet is ever overwritten), RATE 0 and
SUBSCRIBERS 1 by default.
"""

import sys
import time

import rclpy
from lifetime import until_interrupted
from std_msgs.msg import Float64


def main() -> None:
    topic, count = sys.argv[1], int(sys.argv[2])
    depth = int(sys.argv[3]) if len(sys.argv) > 3 else 1000
    rate = float(sys.argv[4]) if len(sys.argv) > 4 else 0.0
    subscribers = int(sys.argv[5]) if len(sys.argv) > 5 else 1
    rclpy.init()
    node = rclpy.create_node("talker", namespace="peer")
    pub = node.create_publisher(Float64, topic, depth)
    print("ready", flush=True)
    with until_interrupted(node):
        while pub.get_subscription_count() < subscribers:
            rclpy.spin_once(node, timeout_sec=0.01)
        start = time.monotonic()
        for i in range(count):
            if rate:  # paced: message i at start + i / rate
                ahead = start + i / rate - time.monotonic()
                if ahead > 0:
                    time.sleep(ahead)
            pub.publish(Float64(data=float(i)))
        print("sent", count, flush=True)
        rclpy.spin(node)  # stay up (stopped by SIGINT) so reliable delivery completes


if __name__ == "__main__":
    main()
