"""Rate-limited logging: an error repeating at 100 Hz is reported, not flooded."""

from __future__ import annotations

import logging
import time
from typing import Any


class RateLimitedLog:
    """At most one record per ``key`` every ``period`` seconds; the next says how many were skipped."""

    def __init__(self, logger: logging.Logger, period: float = 5.0) -> None:
        self._logger = logger
        self._period = period
        self._last: dict[str, float] = {}
        self._skipped: dict[str, int] = {}

    def log(self, level: int, key: str, msg: str, *args: Any, exc_info: Any = None) -> None:
        now = time.monotonic()
        last = self._last.get(key)
        if last is not None and now - last < self._period:
            self._skipped[key] = self._skipped.get(key, 0) + 1
            return
        self._last[key] = now
        skipped = self._skipped.pop(key, 0)
        if skipped:
            msg = f"{msg} ({skipped} similar message(s) in the last {self._period:g} s not shown)"
        self._logger.log(level, msg, *args, exc_info=exc_info)


#: characters of a peer-sent value (or of an error that may echo one) a log line shows
PEER_TEXT_LIMIT = 200


def bounded(value: Any, limit: int = PEER_TEXT_LIMIT) -> str:
    """``repr(value)`` cut to ``limit`` characters, saying how long it was: what a peer sent is
    logged bounded, whatever its size."""
    text = value if isinstance(value, str) else repr(value)
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text)} characters)"


#: ``ros_log_level`` names → Python logging levels (rclpy's ``LoggingSeverity`` has the same names)
LOG_LEVELS = {"debug": logging.DEBUG, "info": logging.INFO, "warn": logging.WARNING, "error": logging.ERROR,
              "fatal": logging.CRITICAL}
