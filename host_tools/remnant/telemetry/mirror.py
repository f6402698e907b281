"""The mirror as the telemetry shows it: the latest of every channel, node health, faults, events
and (optionally) each channel's error per iteration. ``remnant monitor`` and ``remnant report``
both build one :class:`Mirror` from LCM messages (live or from an lcm-logger file).

Channels are keyed by (node, channel): node numbers are unique across the mirror, so bridges of
several buses publish into one LCM group without colliding (the two-bus mirror numbers the
second bus's nodes 4..7).

A channel whose iteration goes back (a new START) begins a new run: its history restarts, so
the history always holds the channel's latest run.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from remnant.telemetry.channels import CHANNEL_TELEMETRY, NODE_HEALTH, PLANT_TRUTH, RUN_EVENT
from remnant.telemetry.types import lcm_types
from remnant.wire import ChannelState, Error, Law, NodeState, RunEvent, StopReason

NAN = math.nan
STOPPED = (ChannelState.IDLE, ChannelState.HOLD, ChannelState.FAULT)


def enum_name(enum, value: int) -> str:
    """``enum(value).name``, or the bare number for a value the schema does not know."""
    try:
        return enum(value).name
    except ValueError:
        return str(value)


def cause_name(code: int) -> str:
    return "" if code == 0 else enum_name(Error, code)


@dataclass
class Channel:
    """The latest ``channel_telemetry_t`` of one channel, plus the plant's truth if published."""
    node: int
    channel: int
    utime: int = 0
    state: int = int(ChannelState.IDLE)
    law: int = 0
    iteration: int = 0
    amplitude_v: float = NAN
    voltage_v: float = NAN
    remnant: float = NAN
    error: float = NAN
    target: float = NAN
    stop_reason: int = int(StopReason.NONE)
    cause: int = 0
    truth: float = NAN
    # iteration -> e_k of the latest run (only with Mirror(history=True))
    errors: dict[int, float] = field(default_factory=dict)

    @property
    def key(self) -> tuple[int, int]:
        return (self.node, self.channel)

    def row(self) -> dict:
        """One per-channel row (enums by name, units in the key names)."""
        return {"node": self.node, "channel": self.channel, "state": enum_name(ChannelState, self.state),
                "law": enum_name(Law, self.law), "iteration": self.iteration,
                "stop_reason": enum_name(StopReason, self.stop_reason), "cause": cause_name(self.cause),
                "amplitude_v": self.amplitude_v, "voltage_v": self.voltage_v, "remnant_fs": self.remnant,
                "target_fs": self.target, "error_fs": self.error, "truth_fs": self.truth,
                "utime_us": self.utime}


@dataclass
class Health:
    """The latest ``node_health_t`` of one node (-1 = a counter the node does not report)."""
    node: int
    utime: int = 0
    state: int = 0
    channels: int = 0
    uptime_ms: int = 0
    holding: int = 0
    active: int = 0
    faulted: int = 0
    frames_dropped: int = 0
    tick_overruns: int = -1
    tx_queue_depth: int = -1
    rx_queue_depth: int = -1
    can_tx_errors: int = -1
    can_rx_errors: int = -1
    bus_load: float = NAN
    a_max_v: float = NAN
    heartbeats: int = 0

    def row(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["state"] = enum_name(NodeState, self.state)
        return d


@dataclass
class Event:
    utime: int
    node: int
    channel: int
    event: str
    code: int
    text: str


class Mirror:
    """Feed it ``(lcm channel, encoded message)``; read ``channels``, ``health``, ``events``,
    ``faults()``, ``worst()``, ``convergence`` (one sample per ``sample_s`` of message time:
    utime, median |e|, max |e|, channels held)."""

    def __init__(self, *, history: bool = False, events: int = 200, sample_s: float = 1.0) -> None:
        t = lcm_types()
        self._decode = {CHANNEL_TELEMETRY: (t.channel_telemetry_t.decode, self._channel),
                        NODE_HEALTH: (t.node_health_t.decode, self._health),
                        RUN_EVENT: (t.run_event_t.decode, self._event),
                        PLANT_TRUTH: (t.plant_truth_t.decode, self._truth)}
        self.history = history
        self.channels: dict[tuple[int, int], Channel] = {}
        self.health: dict[int, Health] = {}
        self.events: deque[Event] = deque(maxlen=events)
        self.counts = {c: 0 for c in self._decode}
        self.undecodable = 0
        self.first_utime = 0
        self.last_utime = 0
        self.sample_us = int(sample_s * 1e6)
        self.convergence: deque[tuple[int, float, float, int]] = deque(maxlen=600)
        self._next_sample = 0

    # ------------------------------------------------------------------ input
    def feed(self, lcm_channel: str, data: bytes) -> bool:
        """One message; False when the channel is not ours or the bytes are not its type."""
        entry = self._decode.get(lcm_channel)
        if entry is None:
            return False
        decode, handle = entry
        try:
            msg = decode(data)
        except (ValueError, Exception):  # lcm raises ValueError on a wrong fingerprint, struct.error on short data
            self.undecodable += 1
            return False
        self.counts[lcm_channel] += 1
        u = int(msg.utime)
        if u:
            self.first_utime = u if not self.first_utime else min(self.first_utime, u)
            self.last_utime = max(self.last_utime, u)
        handle(msg)
        if self.last_utime >= self._next_sample and self.channels:
            self._sample()
        return True

    def _get(self, node: int, channel: int) -> Channel:
        c = self.channels.get((node, channel))
        if c is None:
            c = self.channels[(node, channel)] = Channel(node, channel)
        return c

    def _channel(self, m) -> None:
        c = self._get(int(m.node), int(m.channel))
        if self.history and m.iteration < c.iteration:
            c.errors.clear()  # a new run
        for k in ("utime", "state", "law", "iteration", "amplitude_v", "voltage_v", "remnant",
                  "error", "target", "stop_reason", "cause"):
            setattr(c, k, getattr(m, k))
        if self.history and m.iteration > 0 and not math.isnan(m.error):
            c.errors[int(m.iteration)] = float(m.error)

    def _health(self, m) -> None:
        h = self.health.get(int(m.node))
        if h is None:
            h = self.health[int(m.node)] = Health(int(m.node))
        for k in h.__dataclass_fields__:
            if k not in ("node", "heartbeats"):
                setattr(h, k, getattr(m, k))
        h.heartbeats += 1

    def _event(self, m) -> None:
        self.events.append(Event(int(m.utime), int(m.node), int(m.channel),
                                 enum_name(RunEvent, m.event), int(m.code), m.text))

    def _truth(self, m) -> None:
        for ch, y in zip(m.channel[:m.n], m.remnant[:m.n]):
            self._get(int(m.node), int(ch)).truth = float(y)

    def error_stats(self) -> tuple[float, float, int]:
        """Now: (median |e|, max |e| over the channels with an error [FS], channels held)."""
        errs = sorted(abs(c.error) for c in self.channels.values() if not math.isnan(c.error))
        held = sum(1 for c in self.channels.values() if c.state == ChannelState.HOLD)
        if not errs:
            return NAN, NAN, held
        k = len(errs) // 2
        med = errs[k] if len(errs) % 2 else 0.5 * (errs[k - 1] + errs[k])
        return med, errs[-1], held

    def _sample(self) -> None:
        med, mx, held = self.error_stats()
        if not math.isnan(med):
            self.convergence.append((self.last_utime, med, mx, held))
        self._next_sample = self.last_utime + self.sample_us

    # ------------------------------------------------------------------ views
    def nodes(self) -> list[int]:
        return sorted({n for n, _ in self.channels} | set(self.health))

    def node_channels(self, node: int) -> int:
        """Channels of a node: its Heartbeat's count, else the highest channel seen + 1."""
        h = self.health.get(node)
        if h is not None and h.channels > 0:
            return h.channels
        return 1 + max((c for n, c in self.channels if n == node), default=-1)

    def state_counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for c in self.channels.values():
            k = enum_name(ChannelState, c.state)
            out[k] = out.get(k, 0) + 1
        return out

    def stop_counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for c in self.channels.values():
            if c.state in STOPPED:
                k = enum_name(StopReason, c.stop_reason)
                out[k] = out.get(k, 0) + 1
        return out

    def faults(self) -> list[Channel]:
        return sorted((c for c in self.channels.values() if c.state == ChannelState.FAULT),
                      key=lambda c: c.key)

    def worst(self, n: int = 10) -> list[Channel]:
        """The ``n`` channels furthest from their target (|e_k|; no error yet sorts last)."""
        def badness(c: Channel) -> float:
            return -1.0 if math.isnan(c.error) else abs(c.error)
        return sorted(self.channels.values(), key=lambda c: (-badness(c), c.key))[:n]


def read_log(path, mirror: Mirror, *, progress=None) -> int:
    """Feed every event of an lcm-logger file into ``mirror``; returns the events read.
    ``progress(bytes_read, bytes_total)`` is called now and then (long logs)."""
    import os

    import lcm

    from remnant.cli import CliFailure

    try:
        log = lcm.EventLog(str(path), "r")
    except (IOError, OSError, ValueError) as exc:
        raise CliFailure(f"{path}: cannot open as an LCM log ({exc})") from None
    total = max(os.path.getsize(path), 1)
    n = 0
    try:
        while True:
            try:
                ev = log.read_next_event()
            except (IOError, OSError, ValueError):  # a truncated tail: keep what was read
                break
            if ev is None:
                break
            mirror.feed(ev.channel, ev.data)
            n += 1
            if progress is not None and n % 2000 == 0:
                progress(log.tell(), total)
    finally:
        log.close()
    if n == 0:
        raise CliFailure(f"{path}: no LCM events in it (not an lcm-logger file?)")
    if progress is not None:
        progress(total, total)
    return n
