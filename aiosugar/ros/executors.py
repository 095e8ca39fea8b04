"""The executor kinds a bridge can run in its thread (names only: importing this loads no rclpy)."""

from __future__ import annotations

from typing import Literal

#: ``"waitset"``: the bridge's thread owns one rcl wait set (the default; entity churn cannot crash
#: it). ``"events"``: rclpy's C++ EventsExecutor (rclpy 7.1.6 is known to crash with SIGSEGV on
#: entity churn). ``"single"``: rclpy's ``SingleThreadedExecutor``.
ExecutorKind = Literal["waitset", "events", "single"]
#: every ``executor=`` a bridge, a Launcher and a component process accept; the first is the default
EXECUTOR_KINDS: tuple[ExecutorKind, ...] = ("waitset", "events", "single")
DEFAULT_EXECUTOR: ExecutorKind = "waitset"


def check_executor_kind(kind: object) -> ExecutorKind:
    """``kind`` if it names an executor kind; ``ValueError`` naming the choices otherwise."""
    if not isinstance(kind, str) or kind not in EXECUTOR_KINDS:
        choices = ", ".join(repr(k) for k in EXECUTOR_KINDS)
        raise ValueError(f"executor must be one of {choices}, not {kind!r}")
    return kind  # type: ignore[return-value]
