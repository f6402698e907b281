"""Full-mirror iteration with the real firmware: 4 remnant-node processes x 256 channels = 1024
channels and the plant on vcan (run inside tests/e2e/vm/run):

    tests/e2e/vm/run .venv/bin/python bench/host/bench_mirror.py [--iterations 10] [--unpaced]

Every node gets 256 amplifiers (all channels driven at once), slew 10000 V/ms, the node's hard limit
(ramps of tens of us: the bus, not the amplifiers, sets the pace), tolerance 1 LSB and an iteration cap of N, so
every channel runs exactly N iterations (reset, pulse, measure each; a parking pulse is not
counted). Time per iteration = (time from START until no channel is active) / N, to the kernel
receive timestamp of the first Heartbeat with Active = 0 (heartbeats come every 100 ms: up to
100 ms / N late) and, with --stop-times, of the last channel's stop ChannelStatus, paced to
CAN FD 1/5 Mbit/s by the plant
(the bus time of 4 x (69 drive + 18 measurement) frames is 59 ms; goal <= 100 ms) or unpaced
(vcan wall time). Also prints the plant's bus load and CPU per frame, the floor (drive and
measurement frames only, full) and the bus time per iteration of each kind of frame: drive,
measurements (counted by the plant), status, heartbeats, acks and errors (counted here, every
frame at its worst-case length). --status-each-iteration 0 sets the node parameter of that name
(ChannelStatus only for stops and QUERY: issue 11 item 3, goal <= 65 ms per iteration).
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests" / "e2e"))
import helpers as h  # noqa: E402

from remnant.can.bitlen import frame_seconds, message_seconds  # noqa: E402
from remnant.can.bus import open_bus  # noqa: E402
from remnant.can.client import NodeClient, operator_filters  # noqa: E402
from remnant.can.codec import protocol  # noqa: E402
from remnant.wire import ChannelState, Error, Law, StopReason  # noqa: E402
from remnant.wire import BASE_MASK, PARAMS, REMNANT_SCALE, Message  # noqa: E402
from collections import Counter  # noqa: E402

NODES = (0, 1, 2, 3)
# the node's hard limit (firmware/core/include/remnant/limits.h RM_SLEW_LIMIT): ramps of tens of us
SLEW = int(__import__("os").environ.get("BENCH_SLEW", "10000"))
BITRATES = {"bitrate": 1e6, "data_bitrate": 5e6}
FRAME_64_S = frame_seconds(64, fd=True, brs=True, **BITRATES)
# the floor of one full-mirror iteration: 4 segments (15 a frame) and 1 measurement (15 a frame)
# per channel, each node's frames full but its own: 4 x (69 + 18) frames
FLOOR_FRAMES = len(NODES) * (-(-256 * 4 // 15) + -(-256 // 15))


def bus_shares(plant: dict, seen_s: Counter, iterations: int) -> dict:
    """Bus time per iteration (ms) by kind: drive and measurements from the plant's counts (every
    such frame is 64 bytes), the rest from the frames this bench received."""
    ms = {"drive": plant["frames_rx"] * FRAME_64_S, "measurements": plant["frames_tx"] * FRAME_64_S}
    ms.update(seen_s)
    return {k: 1e3 * v / iterations for k, v in ms.items()}


def run_once(bus_name: str, tmp: Path, iterations: int, paced: bool, tick_us: int, amps: int,
             timeout_us: int = 2_000_000, stop_times: bool = False,
             status_each_iteration: int | None = None) -> dict:
    summary = tmp / "plant.json"
    extra = ["--summary-json", str(summary)] + ([] if paced else ["--unpaced"])
    procs = [h.start_plant(bus_name, tmp / "plant.log", nodes=NODES, channels=256, extra=extra)]
    try:
        table = h.build_table(tmp / "table.bin")
        for n in NODES:
            procs.append(h.start_node(bus_name, tmp / f"node{n}.log", node=n, channels=256,
                                      amplifiers=amps, tick_us=tick_us, table=table))
        p = protocol()
        # the idle Heartbeat (every 100 ms) ends the run; with stop_times also the last channel's
        # stop ChannelStatus (precise, but decoding every status costs CPU next to the plant);
        # every status frame is counted for its bus time
        kinds = ("CommandAck", "Heartbeat", "NodeError", "ChannelStatus")
        bus = open_bus(bus_name, can_filters=operator_filters(p, NODES, kinds), rcvbuf=8 << 20)
        c = NodeClient(bus, channel_name=bus_name, proto=p, timeout=1.0)
        try:
            for n in NODES:
                if SLEW:
                    c.set_param(n, "slew", SLEW)
                c.set_param(n, "tol", PARAMS["tol"].min)  # 1 LSB: every channel runs N iterations
                # a measurement late on a CPU-starved VM must not fault channels
                c.set_param(n, "timeout_us", timeout_us)
                c.set_param(n, "max_iter", iterations)
                if status_each_iteration is not None:
                    c.set_param(n, "status_each_iteration", status_each_iteration)
                c.command(n, "SELECT_LAW", law=Law.BASELINE)
                c.command(n, "SET_TARGET_ALL", value=round(0.1 / REMNANT_SCALE))
            stop_states = {ChannelState.IDLE, ChannelState.HOLD, ChannelState.FAULT}
            t0 = time.monotonic()
            t0_wall = time.time()
            for n in NODES:
                c.command(n, "START")
            errors = Counter()
            seen_active = set()
            idle = set()
            stopped: dict = {}  # (node, channel) -> kernel timestamp of its stop status
            t_idle = t0_wall
            dropped: dict = {}  # node -> Heartbeat.FramesDropped
            seen_s: Counter = Counter()  # kind -> bus seconds of the frames received since START
            kind_of = {"ChannelStatus": "status", "Heartbeat": "heartbeats", "CommandAck": "acks",
                       "NodeError": "errors"}
            while len(idle) < len(NODES):
                if time.monotonic() - t0 > 60 + 2 * iterations:
                    raise TimeoutError("nodes still active")
                msg = bus.recv(timeout=0.05)
                if msg is None or msg.is_error_frame:
                    continue
                if not stop_times and msg.arbitration_id & BASE_MASK == Message.CHANNEL_STATUS:
                    seen_s["status"] += message_seconds(msg, **BITRATES)
                    continue  # counted, not decoded
                d = p.decode(msg, scaling=False)
                if d is None:
                    continue
                seen_s[kind_of.get(d.name, d.name)] += message_seconds(msg, **BITRATES)
                if d.name == "ChannelStatus":
                    for sl in p.slots_of("ChannelStatus", d.signals):
                        if sl["State"] in stop_states:
                            stopped[(d.node, sl["Channel"])] = msg.timestamp
                        else:
                            stopped.pop((d.node, sl["Channel"]), None)
                elif d.name == "NodeError":
                    code = d.signals["Code"]
                    errors[Error(code).name if code in Error._value2member_map_ else code] += 1
                elif d.name == "Heartbeat":
                    dropped[d.node] = max(dropped.get(d.node, 0), d.signals["FramesDropped"])
                    if d.signals["Active"]:
                        seen_active.add(d.node)
                    elif d.node in seen_active or msg.timestamp - t0_wall > 0.5:
                        idle.add(d.node)
                        t_idle = msg.timestamp
            # kernel receive timestamps: the bench's own backlog (it decodes every frame) does not count
            elapsed = t_idle - t0_wall
            last_stop = (max(stopped.values()) - t0_wall) if len(stopped) == 256 * len(NODES) else float("nan")
        finally:
            bus.shutdown()
        bus = open_bus(bus_name, can_filters=operator_filters(p, NODES), rcvbuf=8 << 20)
        try:
            c = NodeClient(bus, channel_name=bus_name, proto=p, timeout=1.0)
            rows = [r for n in NODES for r in c.query(n, 0, 0, timeout=1.0)]
        finally:
            bus.shutdown()
    finally:
        for pr in reversed(procs):
            pr.stop()
    s = json.loads(summary.read_text())
    its = dict(Counter(f"{r['iteration']} it {StopReason(r['stop_reason']).name}" for r in rows))
    return {"elapsed_s": elapsed, "per_iteration_ms": 1e3 * elapsed / iterations, "iterations": its,
            "last_stop_s": last_stop, "per_iteration_last_stop_ms": 1e3 * last_stop / iterations,
            "plant": s, "node_errors": dict(errors), "frames_dropped": sum(dropped.values()),
            "bus_ms": bus_shares(s, seen_s, iterations)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bus", default="vcan0")
    ap.add_argument("--iterations", type=int, default=10)
    ap.add_argument("--tick-us", type=int, default=1000)
    ap.add_argument("--amplifiers", type=int, default=256, help="amplifiers per node (256)")
    ap.add_argument("--timeout-us", type=int, default=2_000_000,
                    help="node measurement timeout (2 s; a tiny one faults channels: late measurements "
                         "then flood NodeErrors, none may be dropped)")
    ap.add_argument("--stop-times", action="store_true",
                    help="also time the run to the last channel's stop ChannelStatus (the bench then "
                         "decodes every status: more CPU in the VM)")
    ap.add_argument("--status-each-iteration", type=int, choices=(0, 1), default=None,
                    help="set the nodes' parameter status_each_iteration (1: a ChannelStatus per "
                         "completed iteration; 0: only stops and QUERY); default: the nodes' own (1)")
    ap.add_argument("--unpaced", action="store_true", help="only the unpaced run")
    ap.add_argument("--paced", action="store_true", help="only the paced run")
    args = ap.parse_args()
    print(f"floor: bus time of one 1024-channel iteration at CAN FD 1/5 Mbit/s (worst-case stuffing), "
          f"drive + measurements in full frames: {FLOOR_FRAMES * FRAME_64_S * 1e3:.1f} ms "
          f"({FLOOR_FRAMES} frames of {FRAME_64_S * 1e6:.1f} us)")
    modes = [True, False]
    if args.unpaced:
        modes = [False]
    if args.paced:
        modes = [True]
    with tempfile.TemporaryDirectory() as d:
        for paced in modes:
            r = run_once(args.bus, Path(d), args.iterations, paced, args.tick_us, args.amplifiers, args.timeout_us,
                         args.stop_times, args.status_each_iteration)
            s = r["plant"]
            print(f"{'paced 1/5 Mbit/s' if paced else 'unpaced (vcan)'}: 4 nodes x 256 channels, "
                  f"{args.iterations} iterations in {r['elapsed_s']:.2f} s = "
                  f"{r['per_iteration_ms']:.1f} ms per full-mirror iteration until the idle heartbeat"
                  + (f", {r['per_iteration_last_stop_ms']:.1f} ms until the last channel's stop status"
                     if args.stop_times else "") +
                  f" (resets included; {args.amplifiers} amplifiers per node, "
                  f"node tick {args.tick_us} us); plant: {s['frames_rx']} rx + {s['frames_tx']} tx "
                  f"frames (+ {s['frames_other']} status/other frames accounted), {s['cpu_us_per_frame']:.1f} us CPU/frame, bus load "
                  f"{s['bus_load_percent']:.1f} %, bus time of all accounted frames "
                  f"{1e3 * s['bus_busy_s'] / args.iterations:.1f} ms per iteration, "
                  f"{s['enobufs_retries']} ENOBUFS retries; "
                  f"max answer backlog {1e3 * s['max_backlog_s']:.1f} ms, max rx lag "
                  f"{1e3 * s['max_rx_lag_s']:.1f} ms; channels: {r['iterations']}; "
                  f"node errors: {r['node_errors'] or 'none'}; frames dropped by the nodes: {r['frames_dropped']}")
            b = r["bus_ms"]
            total = sum(b.values())
            floor = FLOOR_FRAMES * FRAME_64_S * 1e3
            print(f"  bus time per iteration by kind (status_each_iteration "
                  f"{'node default' if args.status_each_iteration is None else args.status_each_iteration}): "
                  + ", ".join(f"{k} {v:.1f} ms ({100 * v / total:.0f} %)" for k, v in sorted(b.items()))
                  + f"; total {total:.1f} ms = {total / floor:.2f} x the floor of {floor:.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
