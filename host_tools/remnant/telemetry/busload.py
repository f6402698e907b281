"""Bus load as the bridge sees it: time on the wire of the frames received, per window."""
from __future__ import annotations

import time
from functools import lru_cache

from remnant.can.bitlen import frame_seconds


class BusLoad:
    """Fraction of bus time used since the previous :meth:`take` (worst-case bit stuffing,
    at the nominal ``bitrate`` / ``data_bitrate`` in bit/s: vcan has none of its own)."""

    def __init__(self, bitrate: float, data_bitrate: float, clock=time.monotonic) -> None:
        self.clock = clock
        self.busy = 0.0
        self.t0 = clock()
        self.last = float("nan")

        @lru_cache(maxsize=256)
        def seconds(length: int, fd: bool, brs: bool) -> float:
            return frame_seconds(length, fd=fd, brs=brs, bitrate=bitrate, data_bitrate=data_bitrate)
        self._seconds = seconds

    def add(self, length: int, fd: bool, brs: bool) -> None:
        self.busy += self._seconds(length, fd, brs)

    def take(self, _node: int = 0) -> float:
        """The load since the last call (kept for ~50 ms so heartbeats of several nodes agree)."""
        now = self.clock()
        if now - self.t0 >= 0.05 or self.last != self.last:
            self.last = self.busy / max(now - self.t0, 1e-9)
            self.busy, self.t0 = 0.0, now
        return self.last
