"""Benchmarks of the aiosugar ROS bridge against raw rclpy and the original threaded design.

Run ``python -m benchmarks`` from the repository root (``--quick`` for a smoke run).
"""
