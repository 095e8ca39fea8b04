"""The Jazzy backend: an rclpy executor thread (wait and take only) handing work to the loop."""
