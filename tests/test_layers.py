"""The architecture as a test: the import-linter contracts of pyproject.toml (the layers in order,
and only ``aiosugar.ros`` imports rclpy or rosidl) hold, and no module outside ``aiosugar/ros/``
names rclpy in an import, even one made inside a function."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import aiosugar

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = Path(aiosugar.__file__).resolve().parent
_ROS_IMPORT = re.compile(r"^\s*(import|from)\s+(rclpy|rosidl_\w+)\b", re.MULTILINE)


def test_import_linter_contracts_hold() -> None:
    env = {**os.environ, "PYTHONPATH": str(PACKAGE.parent)}
    command = "import sys; from importlinter.cli import lint_imports_command as lint; sys.exit(lint())"
    done = subprocess.run([sys.executable, "-c", command], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr


def test_only_the_ros_package_imports_rclpy() -> None:
    offenders = [str(path.relative_to(PACKAGE)) for path in PACKAGE.rglob("*.py")
                 if "ros" not in path.relative_to(PACKAGE).parts[:1] and _ROS_IMPORT.search(path.read_text())]
    assert offenders == []
