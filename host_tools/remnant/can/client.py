"""Request/answer helpers for talking to firmware nodes: commands acknowledged by Seq, targets,
status queries and heartbeats. Used by the operator commands (set, start, stop, abort, status,
shape) and the demo.

Every NodeCommand or SetTargets frame is answered by exactly one CommandAck with the same Seq and
Opcode (64 for SetTargets); no answer within the timeout raises :class:`NoAnswer` ("no answer
from node 0 on vcan0 within 0.5 s"), a negative Result raises :class:`Rejected`.

Authenticated commands (docs/security.md): with a key (``key=`` or the file named by
``$REMNANT_KEY_FILE``: 32 hex digits, the node's ``--key-file``), every command that moves the
mirror goes as SecuredCommand / SecuredTargets: a freshness counter (milliseconds of the host's
clock, strictly increasing; a node that answers REPLAYED tells its last value, and the command is
sent once more above it) and Mac = the first 4 bytes of AES-128-CMAC over the identifier (2
bytes little endian) and the frame packed with Mac = 0 (``cryptography``'s CMAC). QUERY,
GET_PARAM, STOP and ABORT are never signed (a node accepts them from anyone).

The bus going down (ENETDOWN) is said in one line on stderr and waited for (receiving: until
the caller's deadline; sending: up to 10 s), then the client carries on. Two senders of one
node's Heartbeat (two nodes set to one number) raise :class:`DuplicateNode`: every heartbeat of
a node is put on a track of consistent uptimes (the uptime grows with the host's clock, within
0.5 s, and the channel count stays); a heartbeat on an older track after a newer one started
means two senders (a restarted node opens a new track and the old one stays silent; a frame
sent after a track's last one but delivered late, e.g. a node's retry after the bus was down, is
that track's).
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Iterable, Sequence

from remnant import params
from remnant.can.bus import BusGap, TxStats, is_bus_down, kernel_filters, send_message
from remnant.can.codec import Protocol, protocol
from remnant.cli import CliError, CliFailure
from remnant.wire import AFRAC_SCALE, FIELDS, REMNANT_SCALE, VOLT_SCALE, Error, Opcode

KEY_ENV = "REMNANT_KEY_FILE"
UNSIGNED_OPS = {Opcode.QUERY, Opcode.GET_PARAM, Opcode.STOP, Opcode.ABORT}


def load_key(path) -> bytes:
    """The 16-byte command key of a key file (32 hex digits, whitespace around allowed)."""
    try:
        text = open(path, encoding="ascii", errors="replace").read().strip()
    except OSError as e:
        raise CliFailure(f"cannot read key file {path}: {e.strerror}") from None
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    if len(key) != 16:
        raise CliFailure(f"key file {path}: expected 32 hex digits (16 bytes, e.g. `openssl rand -hex 16`)")
    return key


def default_key() -> bytes | None:
    """The key named by $REMNANT_KEY_FILE, or None (no authentication)."""
    path = os.environ.get(KEY_ENV)
    return load_key(path) if path else None


def mac(key: bytes, can_id: int, frame: bytes) -> int:
    """Mac field of a secured frame (``frame`` packed with Mac = 0)."""
    from cryptography.hazmat.primitives.ciphers import algorithms
    from cryptography.hazmat.primitives.cmac import CMAC

    c = CMAC(algorithms.AES(key))
    c.update(can_id.to_bytes(2, "little") + frame)
    return int.from_bytes(c.finalize()[:4], "little")


TARGET_MIN, TARGET_MAX = (v * REMNANT_SCALE for v in (FIELDS["SetTargets"]["Target"].min_raw,
                                                       FIELDS["SetTargets"]["Target"].max_raw))


class NoAnswer(CliFailure):
    pass


class DuplicateNode(CliFailure):
    """Heartbeats of one node number from two senders."""


class HeartbeatTracks:
    """Per node, the tracks of consistent heartbeats (see the module's docstring)."""

    SLACK_MS = 500  # uptime against the host's clock: queueing and a loaded host stay well inside
    FORGET_S = 3.0  # a track silent this long is gone (a node that was restarted or unplugged)

    def __init__(self) -> None:
        self.tracks: dict[int, list[list]] = {}  # node -> [[host_t, uptime_ms, channels], ...], newest last

    def add(self, node: int, uptime_ms: int, channels: int, now: float) -> tuple | None:
        """Record a heartbeat received at ``now`` (s, the kernel's receive timestamp, so frames
        read late from the socket queue are not misjudged); returns (uptime of the other sender, this one) when two interleave."""
        tracks = [t for t in self.tracks.get(node, []) if now - t[0] < self.FORGET_S]
        hit, best, late = None, self.SLACK_MS, False
        for i, t in enumerate(tracks):  # the closest consistent track
            off = (uptime_ms - t[1] - (now - t[0]) * 1000.0 + 2**31) % 2**32 - 2**31
            if t[2] != channels:
                continue
            if abs(off) <= best:
                hit, best = i, abs(off)
            elif off < 0 and 0 < (uptime_ms - t[1]) % 2**32 < 2**31:
                late = True  # sent after the track's last one, delivered late (a node's retry after a gap)
        if hit is None and late:
            self.tracks[node] = tracks
            return None
        clash = None
        if hit is None:
            tracks.append([now, uptime_ms, channels])
        else:
            if hit != len(tracks) - 1:  # an older sender again after a newer one: two senders
                clash = (tracks[-1][1], uptime_ms)
            t = tracks.pop(hit)
            t[0], t[1] = now, uptime_ms
            tracks.append(t)
        self.tracks[node] = tracks
        return clash


class Rejected(CliFailure):
    def __init__(self, text: str, result: int, detail: int) -> None:
        super().__init__(text)
        self.result = result
        self.detail = detail


@dataclass
class Ack:
    node: int
    seq: int
    opcode: int
    result: int
    detail: int


def _seq_start() -> int:
    return (os.getpid() * 37 + int(time.monotonic() * 1000)) & 0xFF


class NodeClient:
    """Talks to nodes on one bus (python-can bus object: socketcan, or virtual in unit tests)."""

    def __init__(self, bus, *, channel_name: str = "vcan0", proto: Protocol | None = None,
                 timeout: float = 0.5, key: bytes | None | str = "env") -> None:
        self.bus = bus
        self.key = default_key() if key == "env" else key  # "env": $REMNANT_KEY_FILE
        self._fresh = 0
        self.name = channel_name
        self.p = proto or protocol()
        self.timeout = timeout
        self.seq = _seq_start()
        self.tx = TxStats()
        self._pending: list = []  # frames received while waiting for something else
        self._a_max: dict[int, float] = {}  # node -> its A_max (V), from Heartbeat.AMax / GET_PARAM
        self.gap = BusGap(channel_name)
        self.beats = HeartbeatTracks()

    # ------------------------------------------------------------ low level
    def _next_seq(self) -> int:
        self.seq = (self.seq + 1) & 0xFF
        return self.seq

    def send(self, name: str, node: int, signals: dict, *, scaling: bool = True) -> None:
        self._send_msg(self.p.encode(name, node, signals, scaling=scaling))

    def _send_msg(self, msg) -> None:
        send_message(self.bus, msg, self.tx, gap=self.gap)

    def _recv(self, deadline: float):
        """The next frame before ``deadline``, or None; a bus that went down is waited for."""
        import can

        while True:
            if self.gap.down and not self.gap.wait("still", deadline, socks=(self.bus.socket,)):
                return None
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            try:
                return self.bus.recv(timeout=left)
            except can.CanOperationError as exc:
                if not is_bus_down(exc):
                    raise
                if not self.gap.wait(str(exc), deadline, socks=(self.bus.socket,)):
                    return None

    def _heartbeat_seen(self, d, stamp: float) -> None:
        sig = d.signals
        if "AMax" in sig:
            self._a_max[d.node] = sig["AMax"] * VOLT_SCALE
        clash = self.beats.add(d.node, sig.get("UptimeMs", 0), sig.get("Channels", 0), stamp or time.time())
        if clash is not None:
            raise DuplicateNode(
                f"two senders of node {d.node}'s heartbeat on {self.name} (uptimes {clash[0]} ms and "
                f"{clash[1]} ms interleave): two nodes have the number {d.node}; give each its own --node")

    def frames(self, deadline: float, names: set[str] | None = None):
        """Decoded frames until ``deadline`` (monotonic); yields :class:`Decoded`. With ``names``
        only those messages are decoded (others are skipped by identifier, cheaply); heartbeats
        are always looked at (:class:`DuplicateNode`)."""
        bases = None if names is None else {self.p.base(n) for n in names}
        hb_base = self.p.base("Heartbeat")
        while True:
            if self._pending:
                msg = self._pending.pop(0)
            else:
                msg = self._recv(deadline)
                if msg is None:
                    return
            if msg.is_error_frame or msg.is_extended_id:
                continue
            base = self.p.split_id(msg.arbitration_id)[0]
            if bases is not None and base not in bases and base != hb_base:
                continue
            d = self.p.decode(msg, scaling=False)
            if d is not None:
                if d.name == "Heartbeat":
                    self._heartbeat_seen(d, msg.timestamp)
                    if bases is not None and base not in bases:
                        continue
                yield d

    def _wait_ack(self, node: int, seq: int, opcode: int, timeout: float, what: str,
                  collect: list | None = None) -> Ack:
        deadline = time.monotonic() + timeout
        names = {"CommandAck", "ChannelStatus"} if collect is not None else {"CommandAck"}
        for d in self.frames(deadline, names):
            if collect is not None and d.name == "ChannelStatus" and d.node == node:
                collect.append(d)
            if d.name == "CommandAck" and d.node == node and d.signals["Seq"] == seq \
                    and d.signals["Opcode"] == opcode:
                a = Ack(node, seq, opcode, d.signals["Result"], d.signals["Detail"])
                if a.result < 0:
                    label = self.p.choices("CommandAck", "Result").get(a.result, str(a.result))
                    raise Rejected(f"node {node} rejected {what}: {label} (detail {a.detail})",
                                   a.result, a.detail)
                return a
        raise NoAnswer(f"no answer from node {node} on {self.name} within {timeout:g} s ({what})")

    # ------------------------------------------------------------ commands
    def command(self, node: int, opcode: str | int, *, channel_first: int = 0,
                channel_count: int = 0, law: int = 0, param_id: int = 0, value: int = 0,
                timeout: float | None = None, collect: list | None = None,
                what: str | None = None) -> Ack:
        """One NodeCommand (``opcode``: an :class:`~remnant.wire.Opcode` or its name), acked."""
        op = Opcode[opcode] if isinstance(opcode, str) else Opcode(opcode)
        fields = {"Opcode": int(op), "ChannelFirst": channel_first, "ChannelCount": channel_count,
                  "Law": int(law), "ParamId": int(param_id), "Value": int(value)}
        timeout = self.timeout if timeout is None else timeout
        if self.key is None or op in UNSIGNED_OPS:
            seq = self._next_seq()
            self.send("NodeCommand", node, {**fields, "Seq": seq}, scaling=False)
            return self._wait_ack(node, seq, int(op), timeout, what or op.name, collect)
        return self._secured(node, "SecuredCommand", fields, (), int(op), timeout, what or op.name, collect)

    # ------------------------------------------------------------ authenticated frames
    def _freshness(self) -> int:
        self._fresh = max(self._fresh + 1, int(time.time() * 1000) & 0xFFFFFFFF)
        return self._fresh

    def _send_secured(self, node: int, name: str, header: dict, slots) -> None:
        import can

        lay = self.p.fast(name)
        can_id = self.p.frame_id(name, node)
        header = {**header, "Mac": 0}
        header["Mac"] = mac(self.key, can_id, lay.pack(header, slots))
        self._send_msg(can.Message(arbitration_id=can_id, is_extended_id=False, is_fd=True,
                                   bitrate_switch=True, data=lay.pack(header, slots)))

    def _secured(self, node: int, name: str, fields: dict, slots, opcode: int, timeout: float,
                 what: str, collect: list | None = None) -> Ack:
        """A secured frame, acked; on REPLAYED (another host or a restart moved the node's
        counter) once more above the counter the node reports."""
        for attempt in (0, 1):
            seq = self._next_seq()
            self._send_secured(node, name, {**fields, "Seq": seq, "Freshness": self._freshness()}, slots)
            try:
                return self._wait_ack(node, seq, opcode, timeout, what, collect)
            except Rejected as e:
                if attempt == 1 or e.result != Error.REPLAYED:
                    raise
                self._fresh = e.detail & 0xFFFFFFFF
        raise AssertionError("unreachable")

    def set_param(self, node: int, name: str, value: float, *, channel_first: int = 0,
                  channel_count: int = 0, timeout: float | None = None) -> Ack:
        """SET_PARAM ``name`` = ``value`` (physical, the parameter's unit) on the channel range
        (channel scope) or the node; :class:`CliError` naming the range when out of it."""
        p = params.lookup(name)
        return self.set_param_raw(node, p, params.to_raw(p, value), channel_first=channel_first,
                                  channel_count=channel_count, timeout=timeout)

    def set_param_raw(self, node: int, p, raw: int, *, channel_first: int = 0,
                      channel_count: int = 0, timeout: float | None = None) -> Ack:
        """SET_PARAM of the :class:`~remnant.wire.Param` ``p`` to ``raw`` (checked by the caller)."""
        return self.command(node, "SET_PARAM", channel_first=channel_first,
                            channel_count=channel_count, param_id=p.id, value=raw,
                            timeout=timeout, what=f"SET_PARAM {p.name}")

    def get_param_raw(self, node: int, name: str, channel: int = 0,
                      timeout: float | None = None) -> int:
        """GET_PARAM: the raw value of ``name`` (of ``channel`` for a channel parameter)."""
        p = params.lookup(name)
        ack = self.command(node, "GET_PARAM", channel_first=channel, channel_count=1,
                           param_id=p.id, timeout=timeout, what=f"GET_PARAM {p.name}")
        return ack.detail

    def get_param(self, node: int, name: str, channel: int = 0,
                  timeout: float | None = None) -> float:
        """GET_PARAM: ``name`` in its physical unit."""
        return params.lookup(name).to_physical(self.get_param_raw(node, name, channel, timeout))

    def a_max(self, node: int, timeout: float | None = None) -> float:
        """The node's A_max in volts (drive voltages on the wire are fractions of it): the last
        Heartbeat.AMax seen, else GET_PARAM a_max, else the next Heartbeat."""
        v = self._a_max.get(node)
        if v is None:
            try:
                v = self.get_param(node, "a_max", timeout=timeout)
            except Rejected:  # a node that does not answer GET_PARAM a_max
                v = self.heartbeat(node)["AMax"] * VOLT_SCALE
            self._a_max[node] = v
        return v

    def set_targets(self, node: int, targets: Iterable[tuple[int, float]],
                    timeout: float | None = None) -> list[Ack]:
        """SetTargets frames (15 targets each), each acked before the next is sent."""
        items = list(targets)
        for ch, t in items:
            if not TARGET_MIN <= t <= TARGET_MAX:
                raise CliError(f"target {t} of channel {ch} outside [-2, 2)")
        name = "SetTargets" if self.key is None else "SecuredTargets"
        lay = self.p.fast(name)
        acks = []
        for i in range(0, len(items), lay.n_slots):
            chunk = items[i:i + lay.n_slots]
            slots = [(ch, int(round(t / REMNANT_SCALE))) for ch, t in chunk]
            what = f"{name} ({len(chunk)} channels from {chunk[0][0]})"
            if self.key is not None:
                acks.append(self._secured(node, name, {"Count": len(chunk)}, slots, int(Opcode.SET_TARGETS),
                                          self.timeout if timeout is None else timeout, what))
                continue
            seq = self._next_seq()
            data = lay.pack({"Seq": seq, "Count": len(chunk)}, slots)
            import can

            self._send_msg(can.Message(arbitration_id=self.p.frame_id("SetTargets", node),
                                       is_extended_id=False, is_fd=True, bitrate_switch=True, data=data))
            acks.append(self._wait_ack(node, seq, int(Opcode.SET_TARGETS),
                                       self.timeout if timeout is None else timeout,
                                       f"SetTargets ({len(chunk)} channels from {chunk[0][0]})"))
        return acks

    def query(self, node: int, first: int = 0, count: int = 0, timeout: float | None = None) -> list[dict]:
        """QUERY -> ChannelStatus of the addressed channels (count 0 = all), sorted by channel.
        Each status: channel, state, stop_reason, law, iteration, amplitude (V, with the node's
        A_max), amplitude_frac (fraction of A_max), error (FS)."""
        timeout = self.timeout if timeout is None else timeout
        a_max = self.a_max(node, timeout)
        got: list = []
        ack = self.command(node, "QUERY", channel_first=first, channel_count=count,
                           timeout=timeout, collect=got)
        expected = ack.detail if ack.detail else count
        statuses: dict[int, dict] = {}

        def take(d):
            for s in self.p.slots_of("ChannelStatus", d.signals):
                statuses[s["Channel"]] = {
                    "channel": s["Channel"], "state": s["State"], "stop_reason": s["StopReason"],
                    "law": s["Law"], "iteration": s["Iteration"],
                    "amplitude": s["Amplitude"] * AFRAC_SCALE * a_max,
                    "amplitude_frac": s["Amplitude"] * AFRAC_SCALE,
                    "error": s["Error"] * REMNANT_SCALE}

        for d in got:
            take(d)
        # the node may spread its answer over ticks: wait while states keep coming
        # (``timeout`` without a new one ends the wait), at most 10 s plus 20 ms per channel
        hard = time.monotonic() + 10.0 + 0.02 * expected
        while len(statuses) < expected:
            deadline = min(hard, time.monotonic() + timeout)
            before = len(statuses)
            for d in self.frames(deadline, {"ChannelStatus"}):
                if d.name == "ChannelStatus" and d.node == node:
                    take(d)
                    if len(statuses) >= expected:
                        break
            if len(statuses) == before or time.monotonic() >= hard:
                break
        if len(statuses) < expected:
            raise NoAnswer(f"node {node} on {self.name} sent {len(statuses)} of {expected} "
                           f"channel states (none for {timeout:g} s)")
        return [statuses[k] for k in sorted(statuses)]

    def heartbeat(self, node: int, timeout: float = 1.0) -> dict:
        """The next Heartbeat of ``node`` (raw signals)."""
        deadline = time.monotonic() + timeout
        for d in self.frames(deadline, {"Heartbeat"}):
            if d.name == "Heartbeat" and d.node == node:
                return d.signals
        raise NoAnswer(f"no heartbeat from node {node} on {self.name} within {timeout:g} s")

    def check_unique(self, node: int, seconds: float = 0.25) -> None:
        """Listen to ``node``'s heartbeats for ``seconds`` (more than two 100 ms periods, so a
        second sender shows: :class:`DuplicateNode`); other frames of the window are dropped."""
        for _ in self.frames(time.monotonic() + seconds, {"Heartbeat"}):
            pass

    def statuses_until(self, deadline: float, sink) -> None:
        """Feed every ChannelStatus/NodeError/Heartbeat until ``deadline`` into ``sink(decoded)``."""
        for d in self.frames(deadline):
            sink(d)


def operator_filters(proto: Protocol, nodes: Sequence[int],
                     kinds: Sequence[str] = ("CommandAck", "ChannelStatus", "NodeError", "Heartbeat")) -> list[dict]:
    """Kernel filters for what the host listens to from ``nodes``."""
    return kernel_filters([proto.base(k) for k in kinds], nodes=list(nodes))
