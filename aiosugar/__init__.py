"""aiosugar: asyncio-native event-driven orchestration for ROS 2."""

from __future__ import annotations

from . import ros
from .ros import Bridge

__all__ = ["Bridge", "ros"]
__version__ = "0.1.0"
