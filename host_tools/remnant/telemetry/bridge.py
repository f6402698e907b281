"""CAN -> LCM: what a bridge sees on the bus, as telemetry messages.

:class:`Bridge` is fed raw frames (``feed(can_id, data)``) and calls ``publish(channel, bytes)``
with encoded LCM messages; it owns no socket, so the unit tests feed it frames of a virtual bus
and the command (``remnant telemetry``) feeds it a SocketCAN bus.

Per-iteration data need no ChannelStatus per iteration: it comes from the node's drive frames
and the plant's answers. Per channel a DriveSegments iteration is reset, 0, pulse A_k, then the
return segment with Measure = 1; so A_k is the voltage of the channel's segment before its
measured one, and the Measurements slot of that channel carries y_k. Wire voltages are fractions
of the node's A_max; they become volts with the A_max of the node's Heartbeat (NaN until one is
seen). The target comes from the host's SetTargets / SET_TARGET_ALL frames, else from a
ChannelStatus (target = y_k - e_k).

Events: an accepted (CommandAck) START, STOP, ABORT or CLEAR_FAULT; a channel entering FAULT
(cause: the NodeError of that channel) or leaving it; a channel ending its iteration (HOLD or IDLE
after RESET .. UPDATE, with its stop reason); a NodeError without a channel (a node-wide FAULT).
Node-wide events carry channel -1 (CHANNEL_NONE as int16).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

from remnant.can.codec import Protocol, protocol
from remnant.telemetry.channels import CHANNEL_TELEMETRY, NODE_HEALTH, RUN_EVENT
from remnant.telemetry.types import lcm_types
from remnant.wire import (AFRAC_SCALE, CHANNEL_NONE, REMNANT_SCALE, REMNANT_SENSOR_LOST, VOLT_SCALE,
                          ChannelState, Error, Opcode, RunEvent, StopReason)

ACTIVE = {ChannelState.RESET, ChannelState.PULSE, ChannelState.AWAIT_MEASUREMENT, ChannelState.UPDATE}
NO_CHANNEL = -1  # run_event_t.channel of node-wide events (CHANNEL_NONE as int16)
NAN = math.nan


@dataclass
class ChannelView:
    """What the bridge knows of one channel (voltages as fractions of A_max)."""
    state: int = int(ChannelState.IDLE)
    law: int = 0
    iteration: int = 0
    pulse_frac: float = NAN      # A_k
    voltage_frac: float = 0.0    # the last drive segment: the voltage applied now
    prev_frac: float = 0.0       # the segment before, the pulse when a measured one follows
    pending_frac: float = NAN    # A_k of a measured segment not answered yet
    remnant: float = NAN
    error: float = NAN
    target: float = NAN
    stop_reason: int = int(StopReason.NONE)
    cause: int = 0


@dataclass
class NodeView:
    a_max: float = NAN
    channels: int = 0
    channel: dict[int, ChannelView] = field(default_factory=dict)
    commands: dict[int, dict] = field(default_factory=dict)  # Seq -> NodeCommand signals

    def ch(self, c: int) -> ChannelView:
        v = self.channel.get(c)
        if v is None:
            v = self.channel[c] = ChannelView()
        return v

    def span(self, first: int, count: int) -> range:
        return range(first, first + (count or max(self.channels - first, 0)))


class Bridge:
    """Turns frames into ``channel_telemetry_t``, ``node_health_t`` and ``run_event_t``."""

    def __init__(self, publish: Callable[[str, bytes], None], *, proto: Protocol | None = None,
                 clock: Callable[[], float] = time.time, bus_load: Callable[[int], float] | None = None):
        self.publish = publish
        self.p = proto or protocol()
        self.clock = clock
        self.bus_load = bus_load  # node -> fraction of bus time used (None: not measured)
        self.t = lcm_types()
        self.nodes: dict[int, NodeView] = {}
        self.published = 0
        self._fast = {n: self.p.fast(n) for n in ("DriveSegments", "Measurements", "ChannelStatus", "SetTargets")}
        self._handlers = {self.p.base("DriveSegments"): self._drive,
                          self.p.base("Measurements"): self._measurements,
                          self.p.base("ChannelStatus"): self._status,
                          self.p.base("SetTargets"): self._set_targets,
                          self.p.base("NodeCommand"): self._command,
                          self.p.base("CommandAck"): self._ack,
                          self.p.base("NodeError"): self._node_error,
                          self.p.base("Heartbeat"): self._heartbeat}
        self._length = {self.p.base(n): self.p.length(n) for n in
                        ("DriveSegments", "Measurements", "ChannelStatus", "SetTargets", "NodeCommand",
                         "CommandAck", "NodeError", "Heartbeat")}

    def node(self, n: int) -> NodeView:
        v = self.nodes.get(n)
        if v is None:
            v = self.nodes[n] = NodeView()
        return v

    # ------------------------------------------------------------------ input
    def feed(self, can_id: int, data: bytes) -> None:
        """One received frame (unknown identifiers and wrong lengths are ignored)."""
        base, node = self.p.split_id(can_id)
        h = self._handlers.get(base)
        if h is not None and len(data) == self._length[base]:
            h(node, bytes(data))

    def _now_us(self) -> int:
        return int(self.clock() * 1e6)

    def _drive(self, node: int, data: bytes) -> None:
        nv = self.node(node)
        _, slots = self._fast["DriveSegments"].unpack(data)
        for ch, measure, volt in slots:
            c = nv.ch(ch)
            v = volt * AFRAC_SCALE
            if measure:
                c.pending_frac = c.voltage_frac
            c.voltage_frac = v

    def _measurements(self, node: int, data: bytes) -> None:
        nv = self.node(node)
        _, slots = self._fast["Measurements"].unpack(data)
        for ch, raw in slots:
            c = nv.ch(ch)
            c.pulse_frac = c.pending_frac
            c.iteration += 1
            if c.state != ChannelState.FAULT:
                c.state = int(ChannelState.UPDATE)  # a measurement answered: the node updates
            if raw == REMNANT_SENSOR_LOST:
                c.remnant = c.error = NAN
                c.cause = int(Error.SENSOR_LOST)
            else:
                c.remnant = raw * REMNANT_SCALE
                c.error = c.remnant - c.target
            self._publish_channel(node, ch, c, nv)

    def _status(self, node: int, data: bytes) -> None:
        nv = self.node(node)
        _, slots = self._fast["ChannelStatus"].unpack(data)
        for ch, state, stop, law, it, amp, err in slots:
            c = nv.ch(ch)
            before = c.state
            c.state, c.stop_reason, c.law, c.iteration = state, stop, law, it
            c.pulse_frac = amp * AFRAC_SCALE
            c.error = err * REMNANT_SCALE
            if math.isnan(c.target) and not math.isnan(c.remnant):
                c.target = c.remnant - c.error
            if state == ChannelState.FAULT and before != ChannelState.FAULT:
                self._event(node, ch, RunEvent.FAULT, c.cause, f"channel fault: {_error_name(c.cause)}")
            elif before == ChannelState.FAULT and state != ChannelState.FAULT:
                c.cause = 0
                self._event(node, ch, RunEvent.CLEAR, 0, "channel fault cleared")
            elif before in ACTIVE and state in (ChannelState.HOLD, ChannelState.IDLE):
                self._event(node, ch, RunEvent.STOP, 0, f"channel stopped: {_stop_name(stop)}")
            self._publish_channel(node, ch, c, nv)

    def _set_targets(self, node: int, data: bytes) -> None:
        nv = self.node(node)
        _, slots = self._fast["SetTargets"].unpack(data)
        for ch, raw in slots:
            nv.ch(ch).target = raw * REMNANT_SCALE

    def _command(self, node: int, data: bytes) -> None:
        s = self.p.decode(self.p.frame_id("NodeCommand", node), data, scaling=False).signals
        nv = self.node(node)
        nv.commands[int(s["Seq"])] = s
        if s["Opcode"] == Opcode.SET_TARGET_ALL:  # a target write acts before its ack
            for ch in nv.span(s["ChannelFirst"], s["ChannelCount"]):
                nv.ch(ch).target = s["Value"] * REMNANT_SCALE

    _EVENTS = {Opcode.START: RunEvent.START, Opcode.STOP: RunEvent.STOP,
               Opcode.ABORT: RunEvent.STOP, Opcode.CLEAR_FAULT: RunEvent.CLEAR}

    def _ack(self, node: int, data: bytes) -> None:
        s = self.p.decode(self.p.frame_id("CommandAck", node), data, scaling=False).signals
        nv = self.node(node)
        cmd = nv.commands.pop(int(s["Seq"]), None)
        if cmd is None or cmd["Opcode"] != s["Opcode"] or s["Result"] != 0:
            return
        ev = self._EVENTS.get(int(cmd["Opcode"]))
        if ev is None:
            return
        first, count = int(cmd["ChannelFirst"]), int(cmd["ChannelCount"])
        if cmd["Opcode"] in (Opcode.START, Opcode.CLEAR_FAULT):
            for ch in nv.span(first, count):
                c = nv.ch(ch)
                c.cause = 0
                if cmd["Opcode"] == Opcode.START and c.state != ChannelState.FAULT:
                    c.iteration = 0
                    c.state = int(ChannelState.RESET)  # START begins with the reset pulse
        span = "every channel" if count == 0 else (f"channel {first}" if count == 1
                                                    else f"channels {first}-{first + count - 1}")
        self._event(node, first if count == 1 else NO_CHANNEL, ev, 0,
                    f"{Opcode(cmd['Opcode']).name} accepted, {span} ({s['Detail']} affected)")

    def _node_error(self, node: int, data: bytes) -> None:
        s = self.p.decode(self.p.frame_id("NodeError", node), data, scaling=False).signals
        code, ch = int(s["Code"]), int(s["Channel"])
        if ch != CHANNEL_NONE:
            self.node(node).ch(ch).cause = code
        self._event(node, NO_CHANNEL if ch == CHANNEL_NONE else ch, RunEvent.FAULT, code,
                    f"{_error_name(code)} (detail {s['Detail']})")

    def _heartbeat(self, node: int, data: bytes) -> None:
        s = self.p.decode(self.p.frame_id("Heartbeat", node), data, scaling=False).signals
        nv = self.node(node)
        nv.a_max = s["AMax"] * VOLT_SCALE
        nv.channels = int(s["Channels"])
        m = self.t.node_health_t()
        m.utime = self._now_us()
        m.node, m.state, m.channels = node, int(s["State"]), nv.channels
        m.uptime_ms = int(s["UptimeMs"])
        m.holding, m.active, m.faulted = int(s["Holding"]), int(s["Active"]), int(s["Faulted"])
        m.frames_dropped = int(s["FramesDropped"])
        # not on the wire (yet): -1 = not reported
        m.tick_overruns = m.tx_queue_depth = m.rx_queue_depth = -1
        m.can_tx_errors = m.can_rx_errors = -1
        m.bus_load = float(self.bus_load(node)) if self.bus_load else NAN
        m.a_max_v = nv.a_max
        self._send(NODE_HEALTH, m)

    # ------------------------------------------------------------------ output
    def _publish_channel(self, node: int, ch: int, c: ChannelView, nv: NodeView) -> None:
        m = self.t.channel_telemetry_t()
        m.utime = self._now_us()
        m.node, m.channel, m.state, m.law, m.iteration = node, ch, c.state, c.law, c.iteration
        m.amplitude_v = c.pulse_frac * nv.a_max
        m.voltage_v = c.voltage_frac * nv.a_max
        m.remnant, m.error, m.target = c.remnant, c.error, c.target
        m.stop_reason, m.cause = c.stop_reason, c.cause
        self._send(CHANNEL_TELEMETRY, m)

    def _event(self, node: int, ch: int, event: RunEvent, code: int, text: str) -> None:
        m = self.t.run_event_t()
        m.utime = self._now_us()
        m.node, m.channel, m.event, m.code, m.text = node, ch, int(event), code, text
        self._send(RUN_EVENT, m)

    def _send(self, channel: str, msg) -> None:
        self.publish(channel, msg.encode())
        self.published += 1


def _error_name(code: int) -> str:
    try:
        return Error(code).name
    except ValueError:
        return f"error {code}"


def _stop_name(code: int) -> str:
    try:
        return StopReason(code).name
    except ValueError:
        return f"stop reason {code}"
