"""How every peer process lives: run until SIGINT (the tests' stop), then tear ROS down."""

import contextlib
from collections.abc import Iterator

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


@contextlib.contextmanager
def until_interrupted(node: Node) -> Iterator[None]:
    """Run the body; SIGINT or a ROS shutdown ends it quietly; the node and ROS are torn down."""
    try:
        yield
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
