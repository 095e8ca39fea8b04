"""The one check behind every duration, rate and timeout a user passes in."""

from __future__ import annotations

import math
from typing import Any


def is_positive_finite(value: Any, *, zero: bool = False) -> bool:
    """True for a real number (not a bool) that is finite and > 0 (or >= 0 with ``zero``); NaN
    and ints beyond a float's range fail."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        if math.isinf(value):
            return False
    except OverflowError:  # an int too large for a float (JSON can carry one)
        return False
    return value >= 0 if zero else value > 0
