#!/usr/bin/env python3
"""Smoke check of remnant-node over a real vcan (run it where SocketCAN exists):

    tests/e2e/vm/run .venv/bin/python firmware/port/linux/smoke_vcan.py build/firmware/port/linux/remnant-node

Starts the node, then plays host and plant with python-can + cantools (protocol/remnant.dbc);
identifiers, lengths, slot counts, enum values and scales come from remnant.wire (generated
from protocol/schema.toml):
heartbeat period, CommandAck for good and malformed commands, QUERY -> ChannelStatus, targets,
START with a toy plant answering measure=1 segments (remnant = a monotone curve of the pulse
amplitude) until channels converge, SIGTERM -> every channel's last segment is 0 V and exit 0.
Then a transmit stress run: 256 channels, every write() of the node refused now and then with
ENOBUFS or EAGAIN (an LD_PRELOAD shim built here with gcc): the DriveSegments sequence numbers
seen on the bus must have no gap and every segment the node counted must arrive.
Prints one line per check; exit status 0 when all pass. (The end-to-end tests with the real
plant simulator live in tests/e2e/.)"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import can
import cantools

from remnant import wire
from remnant.wire import ChannelState, Error, Message, Opcode, ParamId, StopReason

ROOT = Path(__file__).resolve().parents[3]
NODE = 2
CH = 16
DB = cantools.database.load_file(str(ROOT / "protocol" / "remnant.dbc"), frame_id_mask=wire.BASE_MASK)
M = {m.name: m for m in DB.messages}
BASE = {name: int(msg) for msg, name in wire.MESSAGE_NAMES.items()}
FULL = 1 / wire.AFRAC_SCALE  # raw DriveSegments.Voltage of +A_max
failures = []


def check(ok, what):
    print(("PASS " if ok else "FAIL ") + what, flush=True)
    if not ok:
        failures.append(what)


def send(bus, name, node=NODE, length=None, **values):
    m = M[name]
    full = {s.name: 0 for s in m.signals}
    if "Count" in full:
        full["Count"] = 1
    if "Slew" in full:
        full["Slew"] = 1
    full.update(values)
    data = m.encode(full, scaling=False, strict=False)
    if length is not None:
        data = data[:length]
    bus.send(can.Message(arbitration_id=BASE[name] + node, data=data, is_fd=True,
                         bitrate_switch=True, is_extended_id=False))


def collect(bus, seconds, until=None):
    out = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        msg = bus.recv(timeout=max(0.0, end - time.monotonic()))
        if msg is None:
            break
        try:
            name = wire.MESSAGE_NAMES[Message(msg.arbitration_id & wire.BASE_MASK)]
        except ValueError:
            continue
        d = M[name].decode(msg.data, decode_choices=False, scaling=False)
        out.append((msg.timestamp, name, msg.arbitration_id & wire.NODE_MASK, d, msg))
        if until is not None and until(out[-1]):
            break
    return out


def acks(frames, seq=None):
    return [d for _, n, node, d, _ in frames
            if n == "CommandAck" and node == NODE and (seq is None or d["Seq"] == seq)]


def main():
    exe = sys.argv[1] if len(sys.argv) > 1 else str(ROOT / "build/firmware/port/linux/remnant-node")
    bus = can.Bus(interface="socketcan", channel="vcan0", fd=True)
    node = subprocess.Popen([exe, "--bus", "vcan0", "--node", str(NODE), "--channels", str(CH),
                             "--amplifiers", "4", "--tick-us", "500", "--verbose"])
    try:
        run(bus, node)
    finally:
        if node.poll() is None:
            node.kill()
        bus.shutdown()
    stress(exe)
    print(f"{len(failures)} failure(s)")
    return 1 if failures else 0


SHIM = r"""
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <unistd.h>
static unsigned long calls;
ssize_t write(int fd, const void *buf, size_t n)
{
    static ssize_t (*real)(int, const void *, size_t);
    if (!real) real = (ssize_t (*)(int, const void *, size_t))dlsym(RTLD_NEXT, "write");
    if (n == 72 || n == 16) { /* CAN (FD) frames */
        calls++;
        if (calls % 3 == 0) { errno = ENOBUFS; return -1; }
        if (calls % 7 == 0) { errno = EAGAIN; return -1; }
    }
    return real(fd, buf, n);
}
"""


def stress(exe):
    with tempfile.TemporaryDirectory() as tmp:
        src, so = Path(tmp) / "shim.c", Path(tmp) / "shim.so"
        src.write_text(SHIM)
        subprocess.run(["gcc", "-O2", "-shared", "-fPIC", "-o", str(so), str(src), "-ldl"],
                       check=True)
        bus = can.Bus(interface="socketcan", channel="vcan0", fd=True)
        node = subprocess.Popen([exe, "--bus", "vcan0", "--node", "0", "--channels", "256",
                                 "--amplifiers", "256", "--verbose"],
                                env=dict(os.environ, LD_PRELOAD=str(so)),
                                stderr=subprocess.PIPE, text=True)
        try:
            collect(bus, 0.5)
            send(bus, "NodeCommand", node=0, Opcode=Opcode.SET_PARAM, Seq=1, ParamId=ParamId.SLEW,
                 Value=wire.PARAMS["slew"].max_raw)  # fast
            send(bus, "NodeCommand", node=0, Opcode=Opcode.SET_TARGET_ALL, Seq=2,
                 Value=round(0.2 / wire.REMNANT_SCALE))
            send(bus, "NodeCommand", node=0, Opcode=Opcode.START, Seq=3)
            seqs, segs = [], 0
            f = collect(bus, 1.5)
            node.send_signal(signal.SIGTERM)
            f += collect(bus, 2.0)
            for _, n, nd, d, _ in f:
                if n == "DriveSegments" and nd == 0:
                    seqs.append(d["Seq"])
                    segs += d["Count"]
            _, err = node.communicate(timeout=5)
        finally:
            if node.poll() is None:
                node.kill()
            bus.shutdown()
        m = re.search(r"segments (\d+)\) retries (\d+)", err)
        sent, retries = (int(m.group(1)), int(m.group(2))) if m else (-1, -1)
        gaps = sum(1 for a, b in zip(seqs, seqs[1:]) if (a + 1) & 255 != b)
        check(node.returncode == 0 and retries > 0,
              f"stress: exit {node.returncode}, {retries} sends refused and retried")
        check(gaps == 0 and segs == sent and sent >= 1024,
              f"stress: {len(seqs)} drive frames, {segs}/{sent} segments arrived, {gaps} seq gaps")


def run(bus, node):
    f = collect(bus, 1.2)
    hb = [(t, d) for t, n, nd, d, _ in f if n == "Heartbeat" and nd == NODE]
    check(len(hb) >= 8, f"heartbeats in 1.2 s: {len(hb)}")  # every wire.HEARTBEAT_MS
    if len(hb) >= 3:
        period = (hb[-1][0] - hb[0][0]) / (len(hb) - 1)
        check(0.8 * wire.HEARTBEAT_MS < period * 1000 < 1.3 * wire.HEARTBEAT_MS, f"heartbeat period {period * 1000:.1f} ms")
        check(hb[-1][1]["Channels"] == CH and hb[-1][1]["ProtocolVersion"] == wire.PROTOCOL_VERSION,
              f"heartbeat content {hb[-1][1]}")
    raw = [msg for _, n, nd, _, msg in f if n == "Heartbeat"]
    check(all(m.is_fd and m.bitrate_switch and len(m.data) == wire.LENGTHS["Heartbeat"] for m in raw),
          f"heartbeats are CAN FD with BRS, {wire.LENGTHS['Heartbeat']} bytes")
    if hb:
        check(hb[-1][1]["AMax"] == round(400 / wire.VOLT_SCALE), f"heartbeat A_max {hb[-1][1]['AMax']}")

    send(bus, "NodeCommand", Opcode=Opcode.QUERY, Seq=1)  # all channels
    f = collect(bus, 0.5)
    a = acks(f, 1)
    check(len(a) == 1 and a[0]["Result"] == 0 and a[0]["Detail"] == CH and a[0]["Opcode"] == Opcode.QUERY,
          f"QUERY ack {a}")
    chs = set()
    for _, n, nd, d, _ in f:
        if n == "ChannelStatus" and nd == NODE:
            chs |= {d[f"Ch{k}_Channel"] for k in range(d["Count"])}
    check(chs == set(range(CH)), f"QUERY -> ChannelStatus for {len(chs)} channels")

    send(bus, "NodeCommand", Opcode=Opcode.SET_TARGETS, Seq=2)
    send(bus, "NodeCommand", Opcode=Opcode.SELECT_LAW, Seq=3, Law=max(wire.Law) + 1)
    send(bus, "NodeCommand", Opcode=Opcode.START, Seq=4, ChannelFirst=10, ChannelCount=10)
    send(bus, "NodeCommand", Opcode=Opcode.START, Seq=5, length=8)
    send(bus, "NodeCommand", node=NODE + 1, Opcode=Opcode.QUERY, Seq=6)
    send(bus, "SetTargets", Seq=7, Count=wire.SLOTS["SetTargets"] + 1)
    send(bus, "NodeCommand", Opcode=Opcode.GET_PARAM, Seq=8, ParamId=ParamId.A_MAX)
    f = collect(bus, 0.5)
    res = {d["Seq"]: d["Result"] for d in acks(f)}
    got = [d["Detail"] for d in acks(f, 8)]
    check(got == [round(400 / wire.VOLT_SCALE)], f"GET_PARAM a_max -> Detail {got}")
    check(res == {2: Error.BAD_OPCODE, 3: Error.BAD_LAW, 4: Error.BAD_CHANNEL,
                  5: Error.BAD_LENGTH, 7: Error.BAD_COUNT, 8: Error.OK},
          f"malformed commands -> negative acks {res} (node {NODE + 1} frame ignored)")

    for first in (0, 15):
        vals = {"Seq": 10 + first, "Count": min(wire.SLOTS["SetTargets"], CH - first)}
        for k in range(vals["Count"]):
            vals[f"Tgt{k}_Channel"] = first + k
            vals[f"Tgt{k}_Target"] = round((0.05 + 0.02 * (first + k)) / wire.REMNANT_SCALE)
        send(bus, "SetTargets", **vals)
    send(bus, "NodeCommand", Opcode=Opcode.START, Seq=20)  # all channels
    last_v, converged, seen_meas = {}, set(), 0
    amp = {}
    end = time.monotonic() + 8.0
    ok_acks = 0
    while time.monotonic() < end and len(converged) < CH:
        for _, n, nd, d, msg in collect(bus, 0.05):
            if nd != NODE:
                continue
            if n == "CommandAck" and d["Seq"] in (10, 25, 20) and d["Result"] == 0:
                ok_acks += 1
            if n == "ChannelStatus":
                for k in range(d["Count"]):
                    if (d[f"Ch{k}_State"] == ChannelState.HOLD
                            and d[f"Ch{k}_StopReason"] == StopReason.CONVERGED):
                        converged.add(d[f"Ch{k}_Channel"])
            if n != "DriveSegments":
                continue
            meas = []
            for k in range(d["Count"]):
                c, v = d[f"Seg{k}_Channel"], d[f"Seg{k}_Voltage"]
                last_v[c] = v
                if v == -FULL:  # the reset to -A_max
                    amp[c] = 0
                else:
                    amp[c] = max(amp.get(c, 0), v)
                if d[f"Seg{k}_Measure"]:
                    y = -0.5 + (amp[c] / FULL) ** 2  # toy monotone remnant curve
                    meas.append((c, round(y / wire.REMNANT_SCALE)))
            per = wire.SLOTS["Measurements"]
            for i in range(0, len(meas), per):
                part = meas[i:i + per]
                vals = {"Count": len(part), "Seq": d["Seq"]}
                for k, (c, y) in enumerate(part):
                    vals[f"Meas{k}_Channel"], vals[f"Meas{k}_Remnant"] = c, y
                seen_meas += len(part)
                send(bus, "Measurements", **vals)
    check(ok_acks == 3, f"SetTargets x2 + START acked ({ok_acks})")
    check(seen_meas > 0, f"plant answered {seen_meas} measure=1 segments")
    check(len(converged) == CH, f"channels converged (HOLD/CONVERGED): {len(converged)}/{CH}")

    # restart with new targets and stop it mid-way with SIGTERM
    send(bus, "NodeCommand", Opcode=Opcode.SET_TARGET_ALL, Seq=30, Value=round(0.3 / wire.REMNANT_SCALE))
    send(bus, "NodeCommand", Opcode=Opcode.START, Seq=31)
    f = collect(bus, 0.02)
    for _, n, nd, d, _ in f:
        if n == "DriveSegments" and nd == NODE:
            for k in range(d["Count"]):
                last_v[d[f"Seg{k}_Channel"]] = d[f"Seg{k}_Voltage"]
    node.send_signal(signal.SIGTERM)
    f = collect(bus, 3.0)
    states = set()
    for _, n, nd, d, _ in f:
        if n == "DriveSegments" and nd == NODE:
            for k in range(d["Count"]):
                last_v[d[f"Seg{k}_Channel"]] = d[f"Seg{k}_Voltage"]
        if n == "Heartbeat" and nd == NODE:
            states.add(d["State"])
    try:
        rc = node.wait(timeout=5)
    except subprocess.TimeoutExpired:
        rc = None
    check(rc == 0, f"node exit status after SIGTERM: {rc}")
    nonzero = {c: v for c, v in last_v.items() if v != 0}
    check(not nonzero, f"last segment of every driven channel is 0 V (non-zero: {nonzero})")


if __name__ == "__main__":
    sys.exit(main())
