"""Bus-time accounting and pacing: make a vcan (which has no bit timing) no faster than a real bus.

A :class:`BusClock` keeps the virtual time at which the emulated bus becomes free. Every frame seen
on the bus (received) or put on it (sent) occupies it for its exact worst-case duration
(:mod:`remnant.can.bitlen`), back to back after the previous one:

    start = max(now, free_at);  free_at = start + duration

A paced transmitter calls :meth:`BusClock.reserve` and waits until the returned time (the end of
its frame on the emulated bus) before handing the frame to the kernel, so a reply can never
arrive earlier than it would on the physical bus. The busy time adds up to the bus load:
``load = busy / elapsed``. An unpaced clock (bitrate 0) still counts frames but never waits.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

from remnant.can.bitlen import frame_bits_split


@dataclass
class BusClock:
    bitrate: float = 1_000_000.0
    data_bitrate: float = 5_000_000.0
    paced: bool = True
    clock: callable = time.monotonic
    free_at: float = 0.0
    busy: float = 0.0  # seconds of bus time used by accounted frames
    frames: int = 0
    bits: int = 0
    started: float = field(default=0.0)

    def __post_init__(self) -> None:
        if self.paced and (self.bitrate <= 0 or self.data_bitrate <= 0):
            raise ValueError("paced bus clock needs positive bit rates")
        self.started = self.clock()
        self._cache: dict[tuple, float] = {}

    def duration(self, length: int, fd: bool = True, brs: bool = True, eff: bool = False) -> float:
        """Worst-case time on the wire of one frame at this clock's rates."""
        key = (length, fd, brs, eff)
        d = self._cache.get(key)
        if d is None:
            fb = frame_bits_split(length, fd=fd, brs=brs, eff=eff)
            d = fb.seconds(self.bitrate, self.data_bitrate) if self.bitrate > 0 else 0.0
            self._cache[key] = d
        return d

    def _occupy(self, d: float, length: int, fd: bool, brs: bool, eff: bool, now: float) -> float:
        start = self.free_at if self.free_at > now else now
        self.free_at = start + d
        self.busy += d
        self.frames += 1
        self.bits += frame_bits_split(length, fd=fd, brs=brs, eff=eff).total
        return self.free_at

    def seen(self, length: int, fd: bool = True, brs: bool = True, eff: bool = False,
             now: float | None = None) -> float:
        """Account for a frame someone else put on the bus; returns when the bus is free again."""
        return self._occupy(self.duration(length, fd, brs, eff), length, fd, brs, eff,
                            self.clock() if now is None else now)

    def seen_many(self, count: int, length: int, fd: bool = True, brs: bool = True,
                  eff: bool = False, now: float | None = None) -> float:
        """Account for ``count`` equal frames at once."""
        if count <= 0:
            return self.free_at
        d = self.duration(length, fd, brs, eff)
        now = self.clock() if now is None else now
        start = self.free_at if self.free_at > now else now
        self.free_at = start + d * count
        self.busy += d * count
        self.frames += count
        self.bits += count * frame_bits_split(length, fd=fd, brs=brs, eff=eff).total
        return self.free_at

    def reserve(self, length: int, fd: bool = True, brs: bool = True, eff: bool = False,
                now: float | None = None) -> float:
        """Reserve the bus for an own frame; returns the time its transmission completes."""
        return self._occupy(self.duration(length, fd, brs, eff), length, fd, brs, eff,
                            self.clock() if now is None else now)

    def wait_until(self, t: float) -> float:
        """Sleep until ``t`` (paced clocks only); returns the seconds slept."""
        if not self.paced:
            return 0.0
        dt = t - self.clock()
        if dt > 0:
            time.sleep(dt)
            return dt
        return 0.0

    def elapsed(self) -> float:
        return max(self.clock() - self.started, 1e-9)

    def load_percent(self, elapsed: float | None = None) -> float:
        """Bus load: accounted busy time over elapsed wall time, in percent."""
        return 100.0 * self.busy / (elapsed if elapsed is not None else self.elapsed())

    def backlog(self) -> float:
        """Seconds of accounted traffic the emulated bus has not carried yet."""
        return max(0.0, self.free_at - self.clock())


def frames_per_second(length: int = 64, *, bitrate: float = 1e6, data_bitrate: float = 5e6,
                      fd: bool = True, brs: bool = True, eff: bool = False) -> float:
    """Frames per second of a saturated bus of equal frames (worst-case stuffing)."""
    return 1.0 / frame_bits_split(length, fd=fd, brs=brs, eff=eff).seconds(bitrate, data_bitrate)
