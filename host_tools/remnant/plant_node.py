"""The plant simulator node: amplifiers + Preisach actuators + sensor on the CAN bus.

It serves one or more firmware nodes (global channel = node * C + local channel, C channels per
node) with one :class:`remnant._sim.BatchPlant`. Drive voltages travel as fractions of A_max
(raw x 2^-19); the plant converts them with its own A_max and warns once per node (one line on
stderr) when a node's Heartbeat.AMax differs from it by more than 1 LSB. It receives DriveSegments frames (kernel
filter: only ``0x100 + node`` of the served nodes), applies their segments as batches, and answers
every ``Measure = 1`` segment with a Measurements frame (up to 15 results, same node, the Seq of
the DriveSegments frame answered).

Without coupling, segments of one frame are applied as simultaneous batches of distinct
channels (BatchPlant's rule; exact, since each channel's input is then its own monotone ramp):
a channel that appears again starts the next batch, and measurements are taken at the end of the
batch that holds their segment (after the segment, before the channel's next one).

With coupling (``timed``), every segment is a ramp in time (BatchPlant.schedule): it starts when
its frame has arrived (or when the channel's previous ramp ends, if later) and runs at the
frame's slew, so a neighbour's ramp acts on a channel exactly as far as the two overlap in time;
a measured segment is measured at the end of its ramp (the answer's due time).

Timing: an answer is due once the measured segment has ramped (``|dV| / Slew`` after the
DriveSegments frame ended on the bus), like a real amplifier and sensor (``--no-ramp-delay``
answers at once; the timed plant then measures ahead of the wall clock).

Safety (:mod:`remnant.plant_limits`): every segment is checked against the node's A_max, the
plant's ``max_slew`` and the node's channel count; violations are counted
(``unsafe_segments``) and never applied beyond the limit. The amplifier watchdog
(:mod:`remnant.plant_watchdog`) ramps a silent node's channels to 0 V. The truth
(:mod:`remnant.plant_truth`) is every channel's noise-free remnant, as CSV and on LCM.

Bus down: the plant says so in one line, drops the answers that fall due meanwhile, waits for
the interface to come back up and serves again.

Pacing: a :class:`~remnant.can.pacing.BusClock` accounts every frame the plant sees and sends at
its worst-case length (CAN FD, BRS, e.g. 1/5 Mbit/s); the plant reserves each own frame's slot
in order and holds it back until its end on the emulated bus (a due queue: receiving goes on
meanwhile), so answers never come faster than physical. ``--unpaced`` answers
at once (vcan speed) but still reports the bus load the traffic would have been.

Every other protocol frame (commands, acks, ChannelStatus, heartbeats) is seen on a second raw
socket and only accounted for bus time (``--no-account-all`` to skip), so the pacing and the load
include the node's status traffic.

Hot path: raw ``recv`` of 72-byte records from the python-can socket, drained in bursts; the
DriveSegments layout compiled from the DBC (:class:`~remnant.can.codec.FastLayout`, checked
against cantools by the unit tests); numpy batch decode for bursts; raw ``send`` with ENOBUFS
retries.
"""
from __future__ import annotations

import select
import signal
import socket
import struct
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from remnant.can.bus import (BUS_DOWN_ERRNOS, CAN_EFF_FLAG, CAN_RTR_FLAG, CANFD_MTU, RawSender,
                             interface_up, kernel_filters, pack_fd, recv_records)
from remnant.can.codec import Protocol, protocol
from remnant.can.pacing import BusClock
from remnant.plant_limits import DEFAULT_MAX_SLEW, slew_applied, slew_violations
from remnant.plant_truth import write_truth_csv
from remnant.plant_watchdog import Watchdog
from remnant.wire import (AFRAC_SCALE, BASE_MASK, FIELDS, MAX_NODES, NODE_MASK,
                          REMNANT_SENSOR_LOST, VOLT_SCALE)
_SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
_ANC_TS = socket.CMSG_SPACE(16)
_HDR = struct.Struct("=IBB2x")


@dataclass
class PlantStats:
    frames_rx: int = 0
    frames_bad: int = 0  # wrong length / node / count
    segments: int = 0
    segments_bad: int = 0  # channel outside the node's range (dropped)
    voltages_clipped: int = 0  # segment voltage beyond +-A_max (clipped to it)
    slews_clipped: int = 0  # segments of frames with slew 0 or above max_slew (run at max_slew)
    unsafe_segments: int = 0  # segments with at least one of the three violations (goal 0)
    watchdog_trips: int = 0  # nodes gone silent whose channels were ramped to 0 V
    watchdog_channels: int = 0  # channels the watchdog ramped to 0 V
    bus_down_events: int = 0
    answers_dropped: int = 0  # Measurements frames due while the bus was down
    truth_writes: int = 0
    batches: int = 0
    measurements: int = 0
    frames_tx: int = 0
    bursts: int = 0
    max_burst: int = 0
    max_backlog_s: float = 0.0
    frames_other: int = 0  # other protocol frames seen (accounted for bus time only)
    max_rx_lag_s: float = 0.0  # kernel receive timestamp of a burst's first frame -> handling
    started: float = field(default_factory=time.monotonic)
    cpu_started: float = field(default_factory=time.process_time)

    def as_dict(self) -> dict:
        d = {k: v for k, v in self.__dict__.items() if k not in ("started", "cpu_started")}
        d["elapsed_s"] = time.monotonic() - self.started
        d["cpu_s"] = time.process_time() - self.cpu_started
        frames = self.frames_rx + self.frames_tx
        d["cpu_us_per_frame"] = 1e6 * d["cpu_s"] / frames if frames else 0.0
        return d


class PlantServer:
    """Protocol logic of the plant, free of I/O: :meth:`handle` turns received DriveSegments
    records into Measurements records."""

    def __init__(self, plant, *, nodes: list[int], channels_per_node: int, a_max: float,
                 proto: Protocol | None = None, sensor_lost: set[int] | None = None,
                 timed: bool = False, max_slew: float = DEFAULT_MAX_SLEW, out=sys.stderr) -> None:
        if not max_slew > 0:
            raise ValueError(f"max_slew must be > 0 V/ms, not {max_slew!r}")
        self.plant = plant
        self.timed = timed
        self.max_slew = float(max_slew)
        self.a_max = float(a_max)
        self.out = out
        self._a_max_warned: set[int] = set()
        self.nodes = sorted(nodes)
        self.C = channels_per_node
        self.p = proto or protocol()
        self.drive = self.p.fast("DriveSegments")
        self.meas = self.p.fast("Measurements")
        self.drive_base = self.p.base("DriveSegments")
        self.meas_base = self.p.base("Measurements")
        self.vscale = AFRAC_SCALE * self.a_max  # raw drive voltage -> volts
        self.rscale = self.meas.slot_scale("Remnant")
        self.raw_max = FIELDS["Measurements"]["Remnant"].max_raw
        self.heartbeat = self.p.fast("Heartbeat")
        self.node_ok = np.zeros(MAX_NODES, dtype=bool)
        self.node_ok[self.nodes] = True
        self.node_index = {n: i for i, n in enumerate(self.nodes)}
        self.sensor_lost = set(sensor_lost or ())
        self.stats = PlantStats()
        fields = self.drive.slot_fields
        self._ci, self._mi, self._vi = (fields.index("Channel"), fields.index("Measure"),
                                        fields.index("Voltage"))
        self._slots = np.arange(self.drive.n_slots)
        self.v = np.zeros(len(self.nodes) * channels_per_node)  # drive voltage per global channel

    def global_channel(self, node: int, local: int) -> int:
        return self.node_index[node] * self.C + local

    def check_heartbeat(self, node: int, data: bytes) -> str | None:
        """A served node's Heartbeat: the one-line warning (printed once per node) when its
        AMax differs from the plant's A_max by more than 1 LSB, else None."""
        if node not in self.node_index or node in self._a_max_warned \
                or len(data) != self.heartbeat.length:
            return None
        a_raw = self.heartbeat.unpack_header(data).get("AMax")
        if a_raw is None or abs(a_raw - self.a_max / VOLT_SCALE) <= 1:
            return None
        self._a_max_warned.add(node)
        msg = (f"plant: warning: node {node} has A_max {a_raw * VOLT_SCALE:g} V, the plant "
               f"{self.a_max:g} V: its drive fractions are applied as fractions of {self.a_max:g} V")
        print(msg, file=self.out, flush=True)
        return msg

    # ------------------------------------------------------------------ decode
    def _segments(self, ids: np.ndarray, data: np.ndarray):
        """Flattened (frame index, node, local channel, measure, volts) of the valid frames."""
        n = len(ids)
        nodes = ids & NODE_MASK
        if n >= 6:
            d = self.drive.unpack_batch(data)
            count = np.clip(d["Count"], 0, self.drive.n_slots)
            bad_count = (d["Count"] < 1) | (d["Count"] > self.drive.n_slots)
            mask = self._slots[None, :] < count[:, None]
            frame = np.broadcast_to(np.arange(n)[:, None], mask.shape)[mask]
            volts, clipped = self._volts(d["Voltage"][mask])
            return (frame, nodes[frame], d["Channel"][mask], d["Measure"][mask],
                    volts, clipped, d["Seq"], d["Slew"], int(bad_count.sum()))
        frames, chans, meas, volts, seqs, slews, bad = [], [], [], [], [], [], 0
        ci, mi, vi = self._ci, self._mi, self._vi
        for k in range(n):
            hdr, slots = self.drive.unpack(data[k].tobytes())
            seqs.append(hdr["Seq"])
            slews.append(hdr["Slew"])
            if not 1 <= hdr["Count"] <= self.drive.n_slots:
                bad += 1
            for s in slots:
                frames.append(k)
                chans.append(s[ci])
                meas.append(s[mi])
                volts.append(s[vi])
        frame = np.array(frames, dtype=np.intp)
        v, clipped = self._volts(np.array(volts, dtype=np.float64))
        return (frame, nodes[frame], np.array(chans, dtype=np.int64), np.array(meas, dtype=np.int64),
                v, clipped, np.array(seqs), np.array(slews), bad)

    def _volts(self, raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Volts of raw drive fractions, clipped to +-A_max, and the mask of the clipped."""
        v = raw * self.vscale
        out = np.clip(v, -self.a_max, self.a_max)
        clipped = out != v
        self.stats.voltages_clipped += int(np.count_nonzero(clipped))
        return out, clipped

    def _decode(self, ids: np.ndarray, data: np.ndarray):
        """The valid segments of a burst, checked and limited (:mod:`remnant.plant_limits`):
        (frame, local channel, measure, volts, global channel, frame seqs, frame slews applied
        (V/ms)); the counters updated."""
        st = self.stats
        frame, node, local, meas, volts, clipped, seqs, slews, bad = self._segments(ids, data)
        st.frames_bad += bad
        slews, slew_bad = slew_violations(slews, self.max_slew)
        seg_slew_bad = slew_bad[frame]
        ok = local < self.C
        st.slews_clipped += int(np.count_nonzero(seg_slew_bad))
        st.unsafe_segments += int(np.count_nonzero(clipped | seg_slew_bad | ~ok))
        if not ok.all():
            st.segments_bad += int((~ok).sum())
            frame, node, local, meas, volts = frame[ok], node[ok], local[ok], meas[ok], volts[ok]
        st.segments += len(frame)
        gidx = np.fromiter((self.node_index[int(x)] for x in node), dtype=np.int64, count=len(node)) \
            if len(self.nodes) > 1 else np.zeros(len(node), dtype=np.int64)
        glob = np.ascontiguousarray(gidx * self.C + local, dtype=np.int64)
        return frame, local, meas, volts, glob, seqs, slews

    # ------------------------------------------------------------------ handle
    def _handle_one(self, can_id: int, data: bytes) -> list[tuple[int, bytes, float]]:
        """One DriveSegments frame with plain Python (cheaper than numpy for small bursts)."""
        st = self.stats
        hdr, slots = self.drive.unpack(data)
        if not 1 <= hdr["Count"] <= self.drive.n_slots:
            st.frames_bad += 1
        node = can_id & NODE_MASK
        base = self.node_index[node] * self.C
        ci, mi, vi, C, vscale, a_max = self._ci, self._mi, self._vi, self.C, self.vscale, self.a_max
        slew, slew_bad = slew_applied(hdr["Slew"], self.max_slew)
        batches: list[list[tuple]] = []
        rank: dict[int, int] = {}
        for sl in slots:
            ch = sl[ci]
            unsafe = slew_bad
            if slew_bad:
                st.slews_clipped += 1
            if ch >= C:
                st.segments_bad += 1
                st.unsafe_segments += 1
                continue
            r = rank.get(ch, 0)
            rank[ch] = r + 1
            if r == len(batches):
                batches.append([])
            v = sl[vi] * vscale
            if not -a_max <= v <= a_max:
                v = max(-a_max, min(a_max, v))
                st.voltages_clipped += 1
                unsafe = True
            st.unsafe_segments += unsafe
            batches[r].append((base + ch, v, sl[mi], ch))
            st.segments += 1
        res_ch, res_raw = [], []
        lo, hi, rs = REMNANT_SENSOR_LOST + 1, self.raw_max, self.rscale
        vm = self.v
        ramp = 0.0
        for b in batches:
            g = np.fromiter((x[0] for x in b), dtype=np.int64, count=len(b))
            v = np.fromiter((x[1] for x in b), dtype=np.float64, count=len(b))
            for x in b:
                if x[2]:
                    dv = abs(x[1] - vm[x[0]])
                    if dv > ramp:
                        ramp = dv
            vm[g] = v
            self.plant.apply(g, v)
            st.batches += 1
            mg = [x for x in b if x[2]]
            if mg:
                y = self.plant.measure(np.fromiter((x[0] for x in mg), dtype=np.int64, count=len(mg)))
                for x, yy in zip(mg, y.tolist()):
                    res_ch.append(x[3])
                    res_raw.append(REMNANT_SENSOR_LOST if x[0] in self.sensor_lost
                                   else max(lo, min(hi, round(yy / rs))))
        if not res_ch:
            return []
        # back to segment order is batch order per channel; the node only needs channel + value
        st.measurements += len(res_ch)
        out = []
        n_slots = self.meas.n_slots
        mid = self.meas_base + node
        ramp_s = ramp / (slew * 1000.0)
        for i in range(0, len(res_ch), n_slots):
            out.append((mid, self.meas.pack({"Count": min(n_slots, len(res_ch) - i), "Seq": hdr["Seq"]},
                                            list(zip(res_ch[i:i + n_slots], res_raw[i:i + n_slots]))),
                        ramp_s))
        return out

    def handle(self, ids: np.ndarray, data: np.ndarray, t: float | None = None) -> list[tuple]:
        """Apply the DriveSegments frames (``ids`` (N,), ``data`` (N, 64) uint8, already checked
        for length) that arrived at time ``t`` (s, the plant's clock: time.monotonic in the node
        loop; None: the plant's own time) and return the Measurements frames to send as
        (can_id, payload, ramp seconds): the answer is due once the longest measured segment of
        its DriveSegments frame has ramped (|dV| / Slew) after the frame arrived. The payload is
        the 64-byte data, or (timed plant) a :class:`PendingAnswer` that :meth:`answer` turns
        into it once its time has come."""
        st = self.stats
        n = len(ids)
        if n == 0:
            return []
        good = self.node_ok[ids & NODE_MASK] & ((ids & BASE_MASK) == self.drive_base)
        if not good.all():
            st.frames_bad += int((~good).sum())
            ids, data = ids[good], data[good]
            n = len(ids)
            if n == 0:
                return []
        st.frames_rx += n
        if self.timed:
            return self._handle_timed(ids, data, t)
        if n < 8:
            out = []
            for k in range(n):
                out += self._handle_one(int(ids[k]), data[k].tobytes())
            return out
        frame, local, meas, volts, glob, seqs, slews = self._decode(ids, data)
        if len(frame) == 0:
            return []

        # Batches of distinct channels: batch r holds every segment that is the r-th of its
        # channel in this burst (a channel's segments keep their order; BatchPlant takes a
        # channel once per batch). A measured segment is measured at the end of its batch,
        # before the channel's next segment.
        nseg = len(glob)
        pos = np.arange(nseg)
        order = np.argsort(glob, kind="stable")
        g = glob[order]
        first = np.empty(nseg, dtype=bool)
        first[0] = True
        np.not_equal(g[1:], g[:-1], out=first[1:])
        rank_sorted = pos - np.maximum.accumulate(np.where(first, pos, 0))
        rank = np.empty(nseg, dtype=np.int64)
        rank[order] = rank_sorted
        nb = int(rank_sorted.max()) + 1
        m_pos, m_val = [], []
        ramp_v = np.zeros(nseg)  # |dV| of each segment
        for r in range(nb):
            sel = pos if nb == 1 else np.nonzero(rank == r)[0]
            gs = glob[sel]
            ramp_v[sel] = np.abs(volts[sel] - self.v[gs])
            self.v[gs] = volts[sel]
            self.plant.apply(np.ascontiguousarray(gs), np.ascontiguousarray(volts[sel]))
            st.batches += 1
            ms = sel[meas[sel] != 0]
            if len(ms):
                m_pos.append(ms)
                m_val.append(np.asarray(self.plant.measure(np.ascontiguousarray(glob[ms])),
                                        dtype=np.float64))
        if not m_pos:
            return []
        mp = np.concatenate(m_pos)
        y = np.concatenate(m_val)
        o = np.argsort(mp, kind="stable")  # back to segment order (grouped by frame)
        mp, y = mp[o], y[o]
        raw = self._remnant_raw(y, glob[mp])
        mf = frame[mp]
        mch = local[mp]
        ramp_seg = ramp_v[mp] / (slews[mf] * 1000.0)  # s; applied slews are > 0
        st.measurements += len(mp)
        # one Measurements frame per answered DriveSegments frame (15 slots >= its segments)
        n_slots = self.meas.n_slots
        starts = np.r_[0, np.nonzero(mf[1:] != mf[:-1])[0] + 1]
        counts = np.diff(np.r_[starts, len(mf)])
        fr = mf[starts]
        can_ids = (self.meas_base + (ids[fr] & NODE_MASK)).tolist()
        seq_f = np.asarray(seqs)[fr]
        ramp_f = np.maximum.reduceat(ramp_seg, starts).tolist()
        out = []
        if len(fr) >= 4 and counts.max() <= n_slots:
            slot_i = np.arange(len(mf)) - np.repeat(starts, counts)
            chan = np.zeros((len(fr), n_slots), dtype=np.int64)
            rem = np.zeros((len(fr), n_slots), dtype=np.int64)
            row = np.repeat(np.arange(len(fr)), counts)
            chan[row, slot_i] = mch
            rem[row, slot_i] = raw
            data = self.meas.pack_batch({"Count": counts, "Seq": seq_f}, {"Channel": chan, "Remnant": rem},
                                        len(fr))
            return [(cid, data[k].tobytes(), ramp_f[k]) for k, cid in enumerate(can_ids)]
        mch_l, raw_l = mch.tolist(), raw.tolist()
        for k, (a, c) in enumerate(zip(starts.tolist(), counts.tolist())):
            for i in range(a, a + c, n_slots):
                j = min(i + n_slots, a + c)
                out.append((can_ids[k], self.meas.pack({"Count": j - i, "Seq": int(seq_f[k])},
                                                       list(zip(mch_l[i:j], raw_l[i:j]))), ramp_f[k]))
        return out

    def _remnant_raw(self, y: np.ndarray, glob: np.ndarray) -> np.ndarray:
        """Raw Measurements remnants of outputs ``y`` of global channels ``glob``: clipped above
        the sensor-lost code, which the --sensor-lost channels report."""
        raw = np.clip(np.rint(y / self.rscale), REMNANT_SENSOR_LOST + 1, self.raw_max).astype(np.int64)
        if self.sensor_lost:
            raw[np.isin(glob, list(self.sensor_lost))] = REMNANT_SENSOR_LOST
        return raw

    # ------------------------------------------------------------------ timed (coupled) plant
    def _handle_timed(self, ids: np.ndarray, data: np.ndarray, t: float | None) -> list[tuple]:
        """Every segment a ramp from time ``t`` (BatchPlant.schedule); one PendingAnswer per
        DriveSegments frame with measured segments (more if a frame held over 15)."""
        frame, local, meas, volts, glob, seqs, slews = self._decode(ids, data)
        if len(frame) == 0:
            return []
        t = self.plant.now if t is None else float(t)
        self.v[glob] = volts  # later segments of a channel come later: the last target wins
        end, tickets = self.plant.schedule(glob, volts, slews[frame] * 1000.0, meas, t)
        mp = np.nonzero(meas)[0]
        if not len(mp):
            return []
        self.stats.measurements += len(mp)
        mf = frame[mp]
        starts = np.r_[0, np.nonzero(mf[1:] != mf[:-1])[0] + 1].tolist()
        out = []
        n_slots = self.meas.n_slots
        for a, b in zip(starts, starts[1:] + [len(mp)]):
            f = int(mf[a])
            can_id = self.meas_base + (int(ids[f]) & NODE_MASK)
            for i in range(a, b, n_slots):
                sel = mp[i:min(i + n_slots, b)]
                pa = PendingAnswer(can_id, int(seqs[f]), local[sel], glob[sel], tickets[sel],
                                   float(end[sel].max()))
                out.append((can_id, pa, max(0.0, pa.end - t)))
        return out

    def answer(self, pending: "PendingAnswer") -> bytes:
        """The Measurements data of a pending answer: the plant advanced to the end of its
        measured ramps, their measurements taken."""
        self.plant.advance(pending.end)
        raw = self._remnant_raw(np.asarray(self.plant.take(pending.tickets)), pending.glob)
        return self.meas.pack({"Count": len(raw), "Seq": pending.seq},
                              list(zip(pending.local.tolist(), raw.tolist())))

    # ------------------------------------------------------------------ truth, watchdog
    def truth(self, t: float | None = None, *, settled: bool = False) -> np.ndarray:
        """True (noise-free) remnants (FS), (len(nodes), channels per node): at time ``t``
        (timed plant; None: its own time), or once every ramp received has ended (``settled``)."""
        if self.timed:
            when = self.plant.now if t is None else float(t)
            if settled:
                when = max(when, self.plant.settled_time)
            self.plant.advance(when)
        return np.asarray(self.plant.outputs(), dtype=np.float64).reshape(len(self.nodes), self.C)

    def park(self, node: int, slew_v_per_ms: float, t: float | None = None) -> int:
        """Ramp every channel of ``node`` that is not at 0 V to 0 V at ``slew_v_per_ms`` (the
        amplifier watchdog); returns how many."""
        base = self.node_index[node] * self.C
        g = base + np.nonzero(self.v[base:base + self.C])[0]
        if len(g):
            zeros = np.zeros(len(g))
            if self.timed:
                self.plant.schedule(g, zeros, np.full(len(g), slew_v_per_ms * 1000.0), None,
                                    self.plant.now if t is None else float(t))
            else:  # uncoupled: each channel's own monotone ramp, its end value is exact
                self.plant.apply(g, zeros)
            self.v[g] = 0.0
        self.stats.watchdog_channels += len(g)
        return len(g)


@dataclass
class PendingAnswer:
    """A Measurements frame of the timed plant, waiting for the end of its measured ramps."""
    can_id: int
    seq: int
    local: np.ndarray  # local channels, in segment order
    glob: np.ndarray  # their global channels
    tickets: np.ndarray  # BatchPlant.schedule tickets
    end: float  # s: when the last of them has ended


def records_to_arrays(records: list[bytes]):
    """(ids, lens, data) of raw ``struct canfd_frame`` records (classic records are dropped)."""
    recs = [r for r in records if len(r) == CANFD_MTU]
    if not recs:
        return np.zeros(0, np.uint32), np.zeros(0, np.uint8), np.zeros((0, 64), np.uint8)
    arr = np.frombuffer(b"".join(recs), dtype=np.uint8).reshape(len(recs), CANFD_MTU)
    ids = arr[:, :4].copy().view("<u4")[:, 0] & 0x1FFFFFFF
    return ids, arr[:, 4], arr[:, 8:]


class BusDown(Exception):
    """The CAN interface went down (ENETDOWN on a socket)."""


class PlantNode:
    """The I/O loop around a :class:`PlantServer` on an open python-can socketcan bus: pacing,
    due answers, stats lines, the amplifier watchdog, the truth (file on exit and SIGUSR1, LCM
    each second with segments) and surviving the bus going down."""

    def __init__(self, bus, server: PlantServer, clock: BusClock, *, channel_name: str = "vcan0",
                 stats_interval: float = 0.0, ramp_delay: bool = True, account_all: bool = True,
                 watchdog_s: float = 0.0, watchdog_slew: float = 100.0,
                 truth_out: str | None = None, truth_publish=None, out=sys.stderr) -> None:
        self.bus = bus
        self.server = server
        self.clock = clock
        self.name = channel_name
        self.tx = RawSender(bus)
        self.stats_interval = stats_interval
        self.ramp_delay = ramp_delay
        self.account_all = account_all
        self.watchdog = Watchdog(server.nodes, watchdog_s)
        self.watchdog_slew = float(watchdog_slew)  # V/ms
        self.truth_out = truth_out
        self.truth_publish = truth_publish
        # a second socket sees the rest of the protocol's frames: bus-time accounting, AMax
        # check, heartbeats for the watchdog
        self.other = self._open_other(channel_name) if account_all or self.watchdog.enabled else None
        self._rsocks = [bus.socket] + ([self.other] if self.other is not None else [])
        self.out = out
        self.stop = False
        self.truth_requested = False

    def install_signal_handlers(self) -> None:
        def handler(signum, frame):
            self.stop = True

        def usr1(signum, frame):
            self.truth_requested = True

        signal.signal(signal.SIGTERM, handler)
        signal.signal(signal.SIGINT, handler)
        signal.signal(signal.SIGUSR1, usr1)

    # ------------------------------------------------------------------ the truth
    def write_truth(self, *, settled: bool = False) -> None:
        """The truth now (or once every ramp has ended) into --truth-out, atomically."""
        if self.truth_out is None:
            return
        srv = self.server
        write_truth_csv(self.truth_out, srv.nodes, srv.truth(time.monotonic(), settled=settled))
        srv.stats.truth_writes += 1

    def publish_truth(self, *, settled: bool = False) -> None:
        if self.truth_publish is not None:
            srv = self.server
            self.truth_publish(srv.nodes, srv.truth(time.monotonic(), settled=settled))

    # ------------------------------------------------------------------ the loop
    def serve(self, duration: float = 0.0) -> dict:
        t_end = time.monotonic() + duration if duration > 0 else float("inf")
        self._due: list = []  # heap of (due time, n, can_id, payload): answers waiting for their ramp
        self._n_due = 0
        self._segments_seen = 0
        while not self.stop:
            try:
                self._serve_until(t_end)
                break
            except BusDown as exc:
                self._wait_for_bus(str(exc), t_end)
        self.publish_truth(settled=True)
        self.write_truth(settled=True)
        return self.summary()

    def _wait_for_bus(self, why: str, t_end: float) -> None:
        st = self.server.stats
        st.bus_down_events += 1
        dropped = len(self._due)
        st.answers_dropped += dropped
        for entry in self._due:  # the timed plant's tickets of the dropped answers are taken
            if isinstance(entry[3], PendingAnswer):
                self.server.answer(entry[3])
        self._due.clear()
        t0 = time.monotonic()
        print(f"plant: bus {self.name} is down ({why}): {dropped} answers dropped, waiting for it "
              "to come back up", file=self.out, flush=True)
        while not self.stop and time.monotonic() < t_end and not interface_up(self.name):
            time.sleep(0.05)
        if interface_up(self.name):
            for s in self._rsocks:  # the pending ENETDOWN (SO_ERROR clears it) and what queued are stale
                s.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
                recv_records(s, 0.0, max_frames=100000)
            print(f"plant: bus {self.name} is back up after {time.monotonic() - t0:.1f} s: serving again",
                  file=self.out, flush=True)

    def _send(self, can_id: int, payload) -> None:
        if isinstance(payload, PendingAnswer):
            payload = self.server.answer(payload)
        try:
            self.tx.send_raw(pack_fd(can_id, payload))
        except OSError as exc:
            if exc.errno in BUS_DOWN_ERRNOS:
                self.server.stats.answers_dropped += 1
                raise BusDown(f"send: {exc.strerror}") from None
            raise
        self.server.stats.frames_tx += 1

    def _serve_until(self, t_end: float) -> None:
        import heapq

        sock = self.bus.socket
        srv, clk, st, wd = self.server, self.clock, self.server.stats, self.watchdog
        due = self._due
        next_stats = time.monotonic() + self.stats_interval if self.stats_interval > 0 else float("inf")
        next_truth = time.monotonic() + 1.0
        meas_len = srv.meas.length
        while not self.stop:
            now = time.monotonic()
            if now >= t_end:
                break
            if now >= next_stats:
                self.print_stats()
                next_stats = now + self.stats_interval
            if self.truth_requested:
                self.truth_requested = False
                self.write_truth()
            if now >= next_truth:
                if st.segments != self._segments_seen:
                    self._segments_seen = st.segments
                    self.publish_truth()
                next_truth = now + 1.0
            for node, silent_s in wd.silent(now):
                n = srv.park(node, self.watchdog_slew, now)
                st.watchdog_trips = wd.trips
                print(f"plant: watchdog: node {node} silent for {silent_s * 1e3:.0f} ms (no drive, no "
                      f"heartbeat): {n} channels ramped to 0 V at {self.watchdog_slew:g} V/ms",
                      file=self.out, flush=True)
            while due and due[0][0] <= now:
                _, _, can_id, payload = heapq.heappop(due)
                self._send(can_id, payload)
                now = time.monotonic()
            wait = min(0.1, t_end - now, max(0.0, wd.next_check(now) - now))
            if due:
                wait = max(0.0, min(wait, due[0][0] - now))
            r, _, _ = select.select(self._rsocks, [], [], wait)
            if not r:
                continue
            if self.other is not None and self.other in r:
                self._account_other()
                if sock not in r:
                    continue
            try:  # the burst's first frame with its kernel timestamp: how far behind are we?
                first, anc, _f, _a = sock.recvmsg(CANFD_MTU, _ANC_TS)
            except (BlockingIOError, InterruptedError):
                continue
            except OSError as exc:
                if exc.errno in BUS_DOWN_ERRNOS:
                    raise BusDown(f"receive: {exc.strerror}") from None
                raise
            for level, typ, cdata in anc:
                if typ == _SO_TIMESTAMPNS and len(cdata) >= 16:
                    sec, ns = struct.unpack_from("@qq", cdata)
                    lag = time.time() - (sec + ns * 1e-9)
                    if lag > st.max_rx_lag_s:
                        st.max_rx_lag_s = lag
            recs = [first] + recv_records(sock, 0.0, max_frames=511)
            now = time.monotonic()
            st.bursts += 1
            st.max_burst = max(st.max_burst, len(recs))
            ids, lens, data = records_to_arrays(recs)
            st.frames_bad += len(recs) - len(ids)
            if not len(ids):
                continue
            # account for everything seen (FD with BRS as sent by the nodes)
            if (lens == 64).all():
                end = clk.seen_many(len(ids), 64, now=now)
            else:
                for L in lens.tolist():
                    end = clk.seen(L, now=now)
            ok = lens == srv.drive.length
            st.frames_bad += int((~ok).sum())
            if wd.enabled:
                for node in np.unique(ids & NODE_MASK).tolist():
                    wd.heard(node, now)
            base = end if clk.paced else now  # the frames arrived at the end of their bus time
            for can_id, payload, ramp in srv.handle(ids[ok], data[ok], t=base):
                # due: after the ramp, then its own slot on the emulated bus (reserved now, in
                # order); never blocking, so receiving goes on while answers wait
                ready = base + ramp if self.ramp_delay else now
                t_done = clk.reserve(meas_len, now=max(ready, time.monotonic()))
                if t_done - now > st.max_backlog_s:
                    st.max_backlog_s = t_done - now
                if clk.paced or ready > now:
                    self._n_due += 1
                    heapq.heappush(due, (t_done if clk.paced else ready, self._n_due, can_id, payload))
                else:
                    self._send(can_id, payload)

    def _account_other(self) -> None:
        """Bus time of the other protocol traffic (commands, acks, status, heartbeats); the
        heartbeats' AMax checked against the plant's A_max; heartbeats feed the watchdog."""
        srv, clk, st = self.server, self.clock, self.server.stats
        hb_base = srv.p.base("Heartbeat")
        now = time.monotonic()
        try:
            recs = recv_records(self.other, 0.0, max_frames=1024)
        except OSError as exc:
            if exc.errno in BUS_DOWN_ERRNOS:
                raise BusDown(f"receive: {exc.strerror}") from None
            raise
        for rec in recs:
            fd = len(rec) == CANFD_MTU
            cid = int.from_bytes(rec[:4], "little")
            if self.account_all:
                clk.seen(rec[4], fd=fd, brs=fd and bool(rec[5] & 1), eff=bool(cid & CAN_EFF_FLAG), now=now)
                st.frames_other += 1
            if cid & BASE_MASK == hb_base and not cid & CAN_EFF_FLAG:
                srv.check_heartbeat(cid & NODE_MASK, rec[8:8 + rec[4]])
                self.watchdog.heard(cid & NODE_MASK, now)

    def _open_other(self, channel: str) -> socket.socket:
        p = self.server.p
        bases = [m.frame_id for m in p.db.messages if m.name not in ("DriveSegments", "Measurements")]
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
        s.setsockopt(socket.SOL_CAN_RAW, socket.CAN_RAW_FD_FRAMES, 1)
        flt = b"".join(struct.pack("=II", b, BASE_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG) for b in bases)
        s.setsockopt(socket.SOL_CAN_RAW, socket.CAN_RAW_FILTER, flt)
        s.bind((channel,))
        return s

    def close(self) -> None:
        if self.other is not None:
            self.other.close()
            self.other = None

    def summary(self) -> dict:
        d = self.server.stats.as_dict()
        d["enobufs_retries"] = self.tx.stats.enobufs
        d["bus_load_percent"] = self.clock.load_percent(d["elapsed_s"])
        d["bus_frames"] = self.clock.frames
        d["bus_busy_s"] = self.clock.busy
        d["frames_per_s"] = (d["frames_rx"] + d["frames_tx"]) / max(d["elapsed_s"], 1e-9)
        return d

    def print_stats(self) -> None:
        d = self.summary()
        print(f"plant: {d['elapsed_s']:.1f} s: rx {d['frames_rx']} frames, tx {d['frames_tx']} frames, "
              f"{d['segments']} segments, {d['measurements']} measurements, "
              f"bus load {d['bus_load_percent']:.1f} %, cpu {d['cpu_us_per_frame']:.1f} us/frame, "
              f"unsafe {d['unsafe_segments']} segments, watchdog {d['watchdog_trips']} trips",
              file=self.out, flush=True)


# ---------------------------------------------------------------------- building the plant
@dataclass
class PlantConfig:
    nodes: list[int] = field(default_factory=lambda: [0])
    channels_per_node: int = 256
    levels: int = 2000  # Preisach grid n (n x n): remnant steps ~2/n, below the 1e-3 tolerance
    a_max: float = 400.0
    weights: str = "uniform"  # uniform | gaussian
    tables: int = 1  # several tables: channels use table (global channel % tables)
    gain_spread: float = 0.05  # per-channel gain uniform in [1 - s, 1 + s]
    offset_spread: float = 0.0
    noise_sigma: float = 1e-4
    seed: int = 1
    coupling: float = 0.0
    interface_depth: int = 6  # random initial interfaces (0: negative saturation)
    weights_files: list[str] = field(default_factory=list)  # tables from files (remnant.weights)
    thresholds: str = "centres"


def make_weights(kind: str, n: int, k: int, seed: int, a_max: float):
    """The ``k``-th weight table of the plant: ``uniform`` (table 0 exactly uniform, further
    tables uniform mixed with a seeded Gaussian bump) or ``gaussian`` (seeded parameters)."""
    from remnant import _sim

    rng = np.random.default_rng(seed * 1000 + k)

    def bump():
        return np.asarray(_sim.weights_gaussian(
            n, a_max, float(rng.uniform(0.05, 0.25) * a_max), float(rng.uniform(0.15, 0.35) * a_max),
            float(rng.uniform(0.3, 0.6) * a_max)))

    if kind == "uniform":
        w = np.asarray(_sim.weights_uniform(n))
        if k == 0:
            return w
        mix = 0.5 * bump() + 0.5 * w
        return mix / mix.sum()
    if kind == "gaussian":
        return bump()
    raise ValueError(f"unknown weights {kind!r} (uniform or gaussian)")


def build_plant(cfg: PlantConfig):
    """A BatchPlant for every served channel."""
    from remnant import _sim
    from remnant.shapes import grid_shape

    total = len(cfg.nodes) * cfg.channels_per_node
    if cfg.weights_files:
        from remnant.weights import load_weights, resample

        tables = []
        for f in cfg.weights_files:
            W = load_weights(f)
            tables.append(W if W.shape[0] == cfg.levels else resample(W, cfg.levels))
    else:
        tables = [make_weights(cfg.weights, cfg.levels, k, cfg.seed, cfg.a_max)
                  for k in range(max(1, cfg.tables))]
    rng = np.random.default_rng(cfg.seed)
    gain = 1.0 + rng.uniform(-cfg.gain_spread, cfg.gain_spread, total)
    offset = rng.uniform(-cfg.offset_spread, cfg.offset_spread, total) if cfg.offset_spread \
        else np.zeros(total)
    rows, cols = grid_shape(cfg.channels_per_node)
    kwargs = dict(channels=total, weights=tables if len(tables) > 1 else tables[0],
                  table_index=np.arange(total, dtype=np.int64) % len(tables), gain=gain, offset=offset,
                  a_max=cfg.a_max, thresholds=cfg.thresholds, noise_sigma=cfg.noise_sigma,
                  seed=cfg.seed, coupling=cfg.coupling, rows=rows * len(cfg.nodes), cols=cols)
    plant = _sim.BatchPlant(**kwargs)
    if cfg.interface_depth > 0:
        plant.set_random_interfaces(cfg.seed, cfg.interface_depth)
    return plant


def plant_filters(proto: Protocol, nodes: list[int]) -> list[dict]:
    return kernel_filters([proto.base("DriveSegments")], nodes=nodes)
