"""Plain-rclpy peer: publishes VALUE on TOPIC every 100 ms (latched by repetition), as node
``/peer/NAME``.

``level.py TOPIC VALUE [TYPE [NAME]]``: TYPE is ``Float32`` (the default) or ``Float64``, NAME
``level`` by default (``typed_publisher``: the publisher of a type another subscriber does not
expect). Repeating lets a subscriber that matches late (a component process activated after the
peer started) still get the value; events in the tests take the first run they see.
"""

import sys

import rclpy
from lifetime import until_interrupted
from std_msgs.msg import Float32, Float64

TYPES = {"Float32": Float32, "Float64": Float64}


def main() -> None:
    topic, value = sys.argv[1], float(sys.argv[2])
    kind = TYPES[sys.argv[3]] if len(sys.argv) > 3 else Float32
    name = sys.argv[4] if len(sys.argv) > 4 else "level"
    rclpy.init()
    node = rclpy.create_node(name, namespace="peer")
    pub = node.create_publisher(kind, topic, 10)
    node.create_timer(0.1, lambda: pub.publish(kind(data=value)))
    print("ready", flush=True)
    with until_interrupted(node):
        rclpy.spin(node)


if __name__ == "__main__":
    main()
