"""The amplifiers' watchdog: a node silent (no DriveSegments and no Heartbeat) for ``timeout_s``
gets its channels ramped to 0 V by the plant, which stands in for the amplifier hardware.

It trips once per silence (heard again re-arms it) and only for nodes heard at least once (a
plant started before its node has every channel at 0 V already).
"""
from __future__ import annotations


class Watchdog:
    def __init__(self, nodes: list[int], timeout_s: float) -> None:
        if not timeout_s >= 0:
            raise ValueError(f"watchdog timeout must be >= 0 s, not {timeout_s!r}")
        self.timeout_s = float(timeout_s)
        self.last_heard: dict[int, float] = {}
        self.tripped: set[int] = set()
        self.nodes = set(nodes)
        self.trips = 0

    @property
    def enabled(self) -> bool:
        return self.timeout_s > 0

    def heard(self, node: int, now: float) -> None:
        if node in self.nodes:
            self.last_heard[node] = now
            self.tripped.discard(node)

    def silent(self, now: float) -> list[tuple[int, float]]:
        """Nodes that just went silent, with how long (s); each trips once per silence."""
        if not self.enabled:
            return []
        out = []
        for node, t in self.last_heard.items():
            if node not in self.tripped and now - t >= self.timeout_s:
                self.tripped.add(node)
                self.trips += 1
                out.append((node, now - t))
        return out

    def next_check(self, now: float) -> float:
        """When the earliest armed node would trip (inf when none or disabled)."""
        if not self.enabled:
            return float("inf")
        armed = [t + self.timeout_s for n, t in self.last_heard.items() if n not in self.tripped]
        return min(armed, default=float("inf"))
