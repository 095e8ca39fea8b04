"""The one check behind every duration, rate and timeout a user passes in."""

from __future__ import annotations

import math
from typing import Any


def is_positive_finite(value: Any, *, zero: bool = False) -> bool:
    """True for a real number (not a bool) that is finite and > 0 (or >= 0 with ``zero``); NaN fails."""
    if isinstance(value, bool) or not isinstance(value, int | float) or math.isinf(value):
        return False
    return value >= 0 if zero else value > 0
