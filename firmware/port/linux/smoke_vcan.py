#!/usr/bin/env python3
"""Smoke check of remnant-node over a real vcan (run it where SocketCAN exists):

    tests/e2e/vm/run .venv/bin/python firmware/port/linux/smoke_vcan.py build/firmware/port/linux/remnant-node

Starts the node, then plays host and plant with python-can + cantools (protocol/remnant.dbc):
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

ROOT = Path(__file__).resolve().parents[3]
NODE = 2
CH = 16
DB = cantools.database.load_file(str(ROOT / "protocol" / "remnant.dbc"), frame_id_mask=0x7F0)
M = {m.name: m for m in DB.messages}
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
    bus.send(can.Message(arbitration_id=m.frame_id + node, data=data, is_fd=True,
                         bitrate_switch=True, is_extended_id=False))


def collect(bus, seconds, until=None):
    out = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        msg = bus.recv(timeout=max(0.0, end - time.monotonic()))
        if msg is None:
            break
        try:
            m = DB.get_message_by_frame_id(msg.arbitration_id)
        except KeyError:
            continue
        d = m.decode(msg.data, decode_choices=False, scaling=False)
        out.append((msg.timestamp, m.name, msg.arbitration_id & 0xF, d, msg))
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
            send(bus, "NodeCommand", node=0, Opcode=6, Seq=1, ParamId=32, Value=65535)  # fast
            send(bus, "NodeCommand", node=0, Opcode=7, Seq=2, Value=int(0.2 * 2 ** 20))
            send(bus, "NodeCommand", node=0, Opcode=1, Seq=3)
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
    check(len(hb) >= 8, f"heartbeats in 1.2 s: {len(hb)}")
    if len(hb) >= 3:
        period = (hb[-1][0] - hb[0][0]) / (len(hb) - 1)
        check(0.08 < period < 0.13, f"heartbeat period {period * 1000:.1f} ms")
        check(hb[-1][1]["Channels"] == CH and hb[-1][1]["ProtocolVersion"] == 1,
              f"heartbeat content {hb[-1][1]}")
    raw = [msg for _, n, nd, _, msg in f if n == "Heartbeat"]
    check(all(m.is_fd and m.bitrate_switch and len(m.data) == 16 for m in raw),
          "heartbeats are CAN FD with BRS, 16 bytes")

    send(bus, "NodeCommand", Opcode=4, Seq=1)  # QUERY all
    f = collect(bus, 0.5)
    a = acks(f, 1)
    check(len(a) == 1 and a[0]["Result"] == 0 and a[0]["Detail"] == CH and a[0]["Opcode"] == 4,
          f"QUERY ack {a}")
    chs = set()
    for _, n, nd, d, _ in f:
        if n == "ChannelStatus" and nd == NODE:
            chs |= {d[f"Ch{k}_Channel"] for k in range(d["Count"])}
    check(chs == set(range(CH)), f"QUERY -> ChannelStatus for {len(chs)} channels")

    send(bus, "NodeCommand", Opcode=64, Seq=2)
    send(bus, "NodeCommand", Opcode=5, Seq=3, Law=9)
    send(bus, "NodeCommand", Opcode=1, Seq=4, ChannelFirst=10, ChannelCount=10)
    send(bus, "NodeCommand", Opcode=1, Seq=5, length=8)
    send(bus, "NodeCommand", node=NODE + 1, Opcode=4, Seq=6)
    send(bus, "SetTargets", Seq=7, Count=16)
    f = collect(bus, 0.5)
    res = {d["Seq"]: d["Result"] for d in acks(f)}
    check(res == {2: -15, 3: -16, 4: -14, 5: -32, 7: -33},
          f"malformed commands -> negative acks {res} (node {NODE + 1} frame ignored)")

    for first in (0, 15):
        vals = {"Seq": 10 + first, "Count": min(15, CH - first)}
        for k in range(vals["Count"]):
            vals[f"Tgt{k}_Channel"] = first + k
            vals[f"Tgt{k}_Target"] = int((0.05 + 0.02 * (first + k)) * 2 ** 20)
        send(bus, "SetTargets", **vals)
    send(bus, "NodeCommand", Opcode=1, Seq=20)  # START all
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
                    if d[f"Ch{k}_State"] == 5 and d[f"Ch{k}_StopReason"] == 1:
                        converged.add(d[f"Ch{k}_Channel"])
            if n != "DriveSegments":
                continue
            meas = []
            for k in range(d["Count"]):
                c, v = d[f"Seg{k}_Channel"], d[f"Seg{k}_Voltage"]
                last_v[c] = v
                if v == -400 * 2048:
                    amp[c] = 0
                else:
                    amp[c] = max(amp.get(c, 0), v)
                if d[f"Seg{k}_Measure"]:
                    y = -0.5 + (amp[c] / (400 * 2048)) ** 2  # toy monotone remnant curve
                    meas.append((c, int(round(y * 2 ** 20))))
            for i in range(0, len(meas), 15):
                part = meas[i:i + 15]
                vals = {"Count": len(part), "Seq": d["Seq"]}
                for k, (c, y) in enumerate(part):
                    vals[f"Meas{k}_Channel"], vals[f"Meas{k}_Remnant"] = c, y
                seen_meas += len(part)
                send(bus, "Measurements", **vals)
    check(ok_acks == 3, f"SetTargets x2 + START acked ({ok_acks})")
    check(seen_meas > 0, f"plant answered {seen_meas} measure=1 segments")
    check(len(converged) == CH, f"channels converged (HOLD/CONVERGED): {len(converged)}/{CH}")

    # restart with new targets and stop it mid-way with SIGTERM
    send(bus, "NodeCommand", Opcode=7, Seq=30, Value=int(0.3 * 2 ** 20))
    send(bus, "NodeCommand", Opcode=1, Seq=31)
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
