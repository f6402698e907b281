"""The plant's check of every segment it receives, standing in for the amplifiers' own limits.

A segment is unsafe when its voltage is beyond the node's A_max (a drive fraction |raw| > 2^19:
the wire's 21 bits reach twice A_max; the node announces A_max in its Heartbeat and the plant
converts fractions with its own, so "beyond the node's A_max" and "beyond +-1" are the same
test), when its frame's slew is 0 (no ramp: an infinite rate) or above ``max_slew`` (V/ms), or
when its channel is outside the node. An unsafe segment is never applied beyond the limit: the
voltage is clipped to +-A_max, the ramp runs at ``max_slew``, a channel outside the node is
dropped. ``unsafe_segments`` counts segments with at least one violation (the goal is 0).
"""
from __future__ import annotations

import numpy as np

# RM_SLEW_LIMIT of firmware/core/include/remnant/limits.h: the default amplifier slew limit
DEFAULT_MAX_SLEW = 10000.0  # V/ms


def slew_violations(slews_v_per_ms: np.ndarray, max_slew: float) -> tuple[np.ndarray, np.ndarray]:
    """(the slews applied (V/ms), mask of the unsafe ones) of DriveSegments frame slews: 0 and
    rates above ``max_slew`` are unsafe and run at ``max_slew``."""
    s = np.asarray(slews_v_per_ms, dtype=np.float64)
    bad = (s <= 0) | (s > max_slew)
    return np.where(bad, max_slew, s), bad


def slew_applied(slew_v_per_ms: float, max_slew: float) -> tuple[float, bool]:
    """One frame's slew as :func:`slew_violations` (the plain-Python path)."""
    if 0 < slew_v_per_ms <= max_slew:
        return float(slew_v_per_ms), False
    return float(max_slew), True
