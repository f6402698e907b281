"""The coupled mirror over CAN (issue 9 items 2 and 6): remnant-node(s) + the plant on vcan for a
sweep of the neighbour coupling c, judged by the plant's truth (run inside tests/e2e/vm/run):

    tests/e2e/vm/run .venv/bin/python bench/host/bench_coupling.py [--nodes 1] [--amplifiers 8]
        [--couplings 0,0.02,0.05,0.10,0.15,0.30] [--noise 1e-4] [--json out.json]

Per c: one run of the node(s) (256 channels each, law safe_secant, the node's defaults: tol
1e-3, max_iter 20, slew 100 V/ms; --amplifiers channels driven at once) against ``remnant plant
--coupling c --noise SIGMA`` (paced CAN FD 1/5 Mbit/s; with c > 0 the plant couples the ramps
as they overlap in time), targets the demo's shape (Zernike (2,0), amplitude 0.1, offset 0.1 on
each node's 16 x 16 grid), from START until every node's heartbeat says no channel is active.
Then QUERY (the node's view), the node stopped, the plant stopped: its truth file holds every
channel's true remnant once every ramp has ended. Printed per c:

* converged (node): channels the node stopped with CONVERGED;
* converged (truth): channels whose final true |e| <= tol + 3 sigma;
* cap / unreachable / other: the node's other stop reasons (other = FAULT, STOPPED, none);
* iterations median / max: ChannelStatus.Iteration of every channel (pulses up to the stop;
  the most a channel got is the number of mirror iterations the run needed);
* true |e| median / max, wall time (s) and the plant's unsafe segments.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests" / "e2e"))
import helpers as h  # noqa: E402

from remnant.can.bus import open_bus  # noqa: E402
from remnant.can.client import NodeClient, operator_filters  # noqa: E402
from remnant.can.codec import protocol  # noqa: E402
from remnant.commands._operator import LAWS  # noqa: E402
from remnant.plant_truth import read_truth_csv  # noqa: E402
from remnant.shapes import grid_shape, zernike_map  # noqa: E402
from remnant.wire import StopReason  # noqa: E402

CHANNELS = 256


def targets_of(channels: int) -> np.ndarray:
    rows, cols = grid_shape(channels)
    return zernike_map(2, 0, rows, cols, amplitude=0.1, offset=0.1)


def run_once(bus_name: str, tmp: Path, coupling: float, noise: float, nodes: tuple, amplifiers: int | None,
             law: str, timeout_s: float, seed: int) -> dict:
    truth_path, summary = tmp / "truth.csv", tmp / "plant.json"
    truth_path.unlink(missing_ok=True)
    plant = h.start_plant(bus_name, tmp / "plant.log", nodes=nodes, channels=CHANNELS, extra=[
        "--coupling", str(coupling), "--noise", str(noise), "--seed", str(seed),
        "--truth-out", str(truth_path), "--summary-json", str(summary), "--watchdog-ms", "0"])
    procs = [plant]
    targets = targets_of(CHANNELS)
    try:
        table = h.build_table(tmp / "table.bin")
        node_procs = [h.start_node(bus_name, tmp / f"node{n}.log", node=n, channels=CHANNELS, table=table,
                                   amplifiers=amplifiers) for n in nodes]
        procs += node_procs
        p = protocol()
        bus = open_bus(bus_name, can_filters=operator_filters(p, nodes), rcvbuf=8 << 20)
        try:
            c = NodeClient(bus, channel_name=bus_name, proto=p, timeout=1.0)
            for n in nodes:
                c.command(n, "SELECT_LAW", law=LAWS[law])
                c.set_targets(n, list(enumerate(float(v) for v in targets)))
            tol = c.get_param(nodes[0], "tol", 0)
            t0 = time.monotonic()
            for n in nodes:
                c.command(n, "START")
            idle: set = set()
            while len(idle) < len(nodes):
                if time.monotonic() - t0 > timeout_s:
                    raise TimeoutError(f"channels still active after {timeout_s:g} s")
                for d in c.frames(time.monotonic() + 0.2, {"Heartbeat"}):
                    if time.monotonic() - t0 > 0.3 and d.signals["Active"] == 0:
                        idle.add(d.node)
            wall = time.monotonic() - t0
            status = {n: c.query(n, 0, 0, timeout=2.0) for n in nodes}
        finally:
            bus.shutdown()
        for pr in reversed(node_procs):
            pr.stop()
        plant.stop()
    finally:
        for pr in reversed(procs):
            pr.stop()
    truth = read_truth_csv(str(truth_path))
    reasons, iters, err = Counter(), [], []
    band = tol + 3 * noise
    for n in nodes:
        for r in status[n]:
            reasons[r["stop_reason"]] += 1
            iters.append(r["iteration"])
            err.append(abs(truth[(n, r["channel"])] - targets[r["channel"]]))
    err = np.array(err)
    plant_summary = json.loads(summary.read_text())
    total = len(nodes) * CHANNELS
    known = reasons[StopReason.CONVERGED] + reasons[StopReason.ITERATION_CAP] + reasons[StopReason.UNREACHABLE]
    return {"coupling": coupling, "channels": total, "converged_node": reasons[StopReason.CONVERGED],
            "converged_truth": int(np.count_nonzero(err <= band)), "iteration_cap": reasons[StopReason.ITERATION_CAP],
            "unreachable": reasons[StopReason.UNREACHABLE], "other": total - known,
            "iterations_median": float(np.median(iters)), "iterations_max": int(max(iters)),
            "true_error_median": float(np.median(err)), "true_error_max": float(err.max()), "band": band,
            "wall_s": wall, "unsafe_segments": plant_summary["unsafe_segments"]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bus", default="vcan0", help="CAN FD interface (vcan0)")
    ap.add_argument("--nodes", type=int, choices=(1, 2, 3, 4), default=1, help="nodes of 256 channels (1)")
    ap.add_argument("--amplifiers", type=int, default=None,
                    help="channels each node drives at once, 1..256 (default: the node's, 8)")
    ap.add_argument("--couplings", default="0,0.02,0.05,0.10,0.15,0.30", help="coupling fractions c, comma-separated")
    ap.add_argument("--noise", type=float, default=1e-4, help="sensor noise sigma (FS, 1e-4)")
    ap.add_argument("--law", default="safe_secant", choices=sorted(LAWS), help="update law (safe_secant)")
    ap.add_argument("--seed", type=int, default=1, help="plant seed (1)")
    ap.add_argument("--timeout", type=float, default=300.0, help="seconds a run may take (300)")
    ap.add_argument("--json", type=Path, help="write the rows as JSON to this file")
    args = ap.parse_args()
    couplings = [float(x) for x in args.couplings.split(",") if x.strip()]
    nodes = tuple(range(args.nodes))
    rows = []
    print(f"coupled mirror: {len(nodes)} x {CHANNELS} channels, law {args.law}, noise {args.noise:g}, "
          f"amplifiers {args.amplifiers or 'node default'}, paced CAN FD 1/5 Mbit/s, time-true coupling")
    print(f"{'c':>5} | {'conv node':>9} | {'conv truth':>10} | {'cap':>4} | {'unreach':>7} | {'other':>5} | "
          f"{'it med':>6} | {'it max':>6} | {'true|e| med':>11} | {'true|e| max':>11} | {'wall s':>6} | unsafe")
    with tempfile.TemporaryDirectory() as d:
        for cpl in couplings:
            r = run_once(args.bus, Path(d), cpl, args.noise, nodes, args.amplifiers, args.law, args.timeout, args.seed)
            rows.append(r)
            print(f"{cpl:5.2f} | {r['converged_node']:9d} | {r['converged_truth']:10d} | {r['iteration_cap']:4d} | "
                  f"{r['unreachable']:7d} | {r['other']:5d} | {r['iterations_median']:6.1f} | "
                  f"{r['iterations_max']:6d} | {r['true_error_median']:11.2e} | {r['true_error_max']:11.2e} | "
                  f"{r['wall_s']:6.1f} | {r['unsafe_segments']}", flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
