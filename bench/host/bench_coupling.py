"""The coupled mirror over CAN (issue 9 items 2 and 6): remnant-node(s) + the plant on vcan for a
sweep of the neighbour coupling c, judged by the plant's truth (run inside tests/e2e/vm/run):

    tests/e2e/vm/run .venv/bin/python bench/host/bench_coupling.py [--nodes 1] [--amplifiers 8]
        [--couplings 0,0.02,0.05,0.10,0.15,0.30] [--noise 1e-4] [--json out.json]
        [--drive-mode independent|mirror] [--coupling-estimate C] [--settle-us US]

``--drive-mode mirror`` (needs ``--amplifiers 256``) sets the node parameters drive_mode = MIRROR,
layout_rows x layout_cols = the plant's grid (16 x 16), coupling = the plant's c (or
``--coupling-estimate``; the node refuses 4c >= 1, so c = 0.30 is inverted with 0.2499) and
settle_us (the barrier's margin for the bus's skew, default 20000 us in mirror mode: 18 drive frames of a phase are 3 ms of bus
time at 256 channels, the rest is a loaded host's scheduling) and
status_each_iteration = 0 (status frames would delay the drive frames of the next phase): every
channel in one synchronised whole-mirror pulse per iteration (docs/coupling.md). Its rows add
the node's mirror_iterations and mirror_clamped. The node binary is $REMNANT_NODE (default
build/firmware/port/linux/remnant-node).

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

``--study``: the options of issue 9 item 2 in double precision, no CAN, no firmware (the same
plant as ``remnant plant`` with the time-true coupling, BatchPlant.schedule; one bracketed
secant per channel on its measured remnant, started from a nominal model (gain 1, the plant's
channels have +-5 %), tol 1e-3, cap 20 mirror iterations, slew 100 V/ms). Schedules:

* ``simultaneous``: every unfinished channel pulsed at once (reset -A_max, 0, A, 0, measure);
* ``colour5``: distance-2 colouring (colour (r + 2 col) mod 5: no two neighbours of a channel
  driven at once), the five classes one after another;
* ``colour5+tail``: and each pulse ends with an excursion down to -d, up to +d, back to 0,
  d = c A_max (one neighbour's reset or pulse at a time);
* ``sync``: every channel every mirror iteration, all ramps synchronised (each pulse ramp lasts
  4 ms whatever its height), so u = (I + c L) A is one monotone pulse per channel: the law runs
  on the effective amplitude and A = (I + c L)^-1 A_eff (c and L known: the sparse influence
  matrix, identified exactly here); ``sync+skew``: the same with frame k of 15 channels
  starting k x 169.6 us later (the bus spreads the pulse), ``sync+skew,T=40ms`` with pulse
  ramps of 40 ms instead of 4 ms (the skew a smaller share of them); ``sync,c+20%``: inverted with a
  coupling 20 % too high (an identification error).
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


C_EST_MAX = 0.2499  # the node's coupling parameter: 4c < 1


def set_mirror(c, node: int, coupling: float, settle_us: int) -> None:
    """The node parameters of the MIRROR drive on the plant's layout."""
    rows, cols = grid_shape(CHANNELS)
    c.set_param(node, "drive_mode", 1)
    c.set_param(node, "layout_rows", rows)
    c.set_param(node, "layout_cols", cols)
    c.set_param(node, "coupling", min(coupling, C_EST_MAX))
    c.set_param(node, "settle_us", settle_us)
    # status on stops only: a ChannelStatus per channel per iteration is 37 frames (6 ms) on the
    # bus among the drive frames of the next phases, which would arrive after the node's barrier
    c.set_param(node, "status_each_iteration", 0)


def run_once(bus_name: str, tmp: Path, coupling: float, noise: float, nodes: tuple, amplifiers: int | None,
             law: str, timeout_s: float, seed: int, mirror: dict | None = None) -> dict:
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
                if mirror is not None:
                    est = coupling if mirror["estimate"] is None else mirror["estimate"]
                    set_mirror(c, n, est, mirror["settle_us"])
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
            mirror_its = [int(c.get_param_raw(n, "mirror_iterations")) for n in nodes] if mirror else [0]
            clamped = sum(int(c.get_param_raw(n, "mirror_clamped")) for n in nodes) if mirror else 0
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
            "wall_s": wall, "unsafe_segments": plant_summary["unsafe_segments"],
            "drive_mode": "mirror" if mirror else "independent", "mirror_iterations": max(mirror_its),
            "mirror_clamped": clamped}


# ---------------------------------------------------------------------- the double-precision study
SCHEDULES = ("simultaneous", "colour5", "colour5+tail", "sync", "sync+skew", "sync+skew,T=40ms", "sync,c+20%")
SLEW_V_PER_S = 1e5  # 100 V/ms, the node's default
TOL, CAP, A_MAX = 1e-3, 20, 400.0


class SecantLaws:
    """One bracketed secant per channel (vectorised) on y(A) increasing: start at the nominal
    model's inverse, secant of the last two points inside the bracket, else the model's slope,
    else bisection; |e| <= tol stops a channel."""

    def __init__(self, targets, model_A, model_y, noise):
        self.t = np.asarray(targets, dtype=float)
        self.mA, self.my = model_A, model_y
        n = len(self.t)
        self.A = np.interp(self.t, model_y, model_A)
        self.lo, self.hi = np.full(n, -A_MAX), np.full(n, A_MAX)
        self.prev_A = np.full(n, np.nan)
        self.prev_y = np.full(n, np.nan)
        self.done = np.zeros(n, dtype=bool)
        self.iterations = np.zeros(n, dtype=int)
        self.floor = 3 * noise

    def update(self, ch, y):
        A, e = self.A[ch], y - self.t[ch]
        self.iterations[ch] += 1
        ok = np.abs(e) <= TOL
        self.done[ch[ok]] = True
        self.lo[ch] = np.where(e < 0, np.maximum(self.lo[ch], A), self.lo[ch])
        self.hi[ch] = np.where(e > 0, np.minimum(self.hi[ch], A), self.hi[ch])
        dy = y - self.prev_y[ch]
        secant = A - e * (A - self.prev_A[ch]) / np.where(np.abs(dy) > self.floor, dy, np.nan)
        slope = np.maximum(np.gradient(self.my, self.mA)[np.clip(np.searchsorted(self.mA, A), 0, len(self.mA) - 1)], 1e-6)
        step = np.where(np.isfinite(secant), secant, A - e / slope)
        inside = (step > self.lo[ch]) & (step < self.hi[ch])
        nxt = np.where(inside, step, 0.5 * (self.lo[ch] + self.hi[ch]))
        self.prev_A[ch], self.prev_y[ch] = A, y
        self.A[ch] = np.where(ok, A, np.clip(nxt, -A_MAX, A_MAX))


def colour_classes(rows, cols):
    r, c = np.divmod(np.arange(rows * cols), cols)
    return (r + 2 * c) % 5


FRAME_S = 169.6e-6  # a 64-byte CAN FD frame at 1/5 Mbit/s, worst case


def pulse(plant, chans, amps, *, tail=0.0, slews=None, skew=False):
    """Reset, 0, A, (tail -d, +d,) 0 + measure for ``chans`` from the plant's settled time;
    returns the measurements. ``skew``: channels 15 a frame, frame k's ramps start k frame
    times later (the bus spreads a whole-mirror pulse)."""
    legs = [np.full(len(chans), -A_MAX), np.zeros(len(chans)), amps]
    if tail:
        legs += [np.full(len(chans), -tail), np.full(len(chans), tail)]
    legs.append(np.zeros(len(chans)))
    t0 = max(plant.now, plant.settled_time)
    frame = np.arange(len(chans)) // 15 if skew else np.zeros(len(chans), dtype=int)
    tickets = np.zeros(len(chans), dtype=np.int64)
    for f in np.unique(frame):
        sel = np.nonzero(frame == f)[0]
        for k, v in enumerate(legs):
            last = k == len(legs) - 1
            s = np.full(len(sel), SLEW_V_PER_S) if slews is None or k < 2 else slews[sel]
            _end, tk = plant.schedule(chans[sel], v[sel], s, np.full(len(sel), int(last)), t0 + f * FRAME_S)
            if last:
                tickets[sel] = tk
    plant.advance(plant.settled_time)
    return np.asarray(plant.take(tickets))


def study_once(schedule: str, coupling: float, noise: float, seed: int):
    from remnant import _sim
    from remnant.plant_node import PlantConfig, build_plant

    plant = build_plant(PlantConfig(nodes=[0], channels_per_node=CHANNELS, coupling=coupling,
                                    noise_sigma=noise, seed=seed))
    rows, cols = grid_shape(CHANNELS)
    nominal = _sim.BatchPlant(channels=1, weights=_sim.weights_uniform(2000), a_max=A_MAX)
    model_A = np.linspace(-A_MAX, A_MAX, 801)
    model_y = np.array([nominal.remnant(0, float(a), -1) for a in model_A])
    targets = targets_of(CHANNELS)
    laws = SecantLaws(targets, model_A, model_y, noise)
    all_ch = np.arange(CHANNELS)
    colours = colour_classes(rows, cols)
    # adjacency of the 4-neighbour layout, for the synchronised pulse's influence matrix
    L = np.zeros((CHANNELS, CHANNELS))
    r, q = np.divmod(all_ch, cols)
    for dr, dq in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        ok = (r + dr >= 0) & (r + dr < rows) & (q + dq >= 0) & (q + dq < cols)
        L[all_ch[ok], ((r + dr) * cols + q + dq)[ok]] = 1.0
    M_est = np.eye(CHANNELS) + coupling * (1.2 if schedule.endswith("c+20%") else 1.0) * L
    mirror_its = 0
    clipped = 0
    for _ in range(CAP):
        todo = all_ch[~laws.done]
        if not len(todo):
            break
        mirror_its += 1
        if schedule.startswith("sync"):
            A = np.linalg.solve(M_est, laws.A)
            clipped += int(np.count_nonzero(np.abs(A) > A_MAX))
            A = np.clip(A, -A_MAX, A_MAX)
            ramp_s = 40e-3 if "T=40ms" in schedule else 4e-3
            slews = np.maximum(np.abs(A) / ramp_s, 1.0)
            y = pulse(plant, all_ch, A, slews=slews, skew="skew" in schedule)
            laws.update(todo, y[todo])
            continue
        groups = [todo] if schedule == "simultaneous" else [todo[colours[todo] == k] for k in range(5)]
        tail = coupling * A_MAX if schedule.endswith("tail") else 0.0
        for g in groups:
            if len(g):
                laws.update(g, pulse(plant, g, laws.A[g], tail=tail))
    truth = np.asarray(plant.outputs())
    err = np.abs(truth - targets)
    return {"schedule": schedule, "coupling": coupling, "converged_law": int(laws.done.sum()),
            "converged_truth": int(np.count_nonzero(err <= TOL + 3 * noise)),
            "iterations_median": float(np.median(laws.iterations)), "iterations_max": int(laws.iterations.max()),
            "mirror_iterations": mirror_its, "true_error_max": float(err.max()), "amplitudes_clipped": clipped}


def study(couplings, noise, seed) -> list:
    rows = []
    print(f"double-precision study: 1 x {CHANNELS} channels (16 x 16), time-true coupling, noise {noise:g}, "
          f"tol {TOL:g}, cap {CAP} mirror iterations; converged (truth) = final true |e| <= tol + 3 sigma")
    print(f"{'schedule':>17} | {'c':>5} | {'conv law':>8} | {'conv truth':>10} | {'it med':>6} | {'it max':>6} | "
          f"{'mirror its':>10} | {'true|e| max':>11} | A clipped")
    for sched in SCHEDULES:
        for c in couplings:
            r = study_once(sched, c, noise, seed)
            rows.append(r)
            print(f"{sched:>17} | {c:5.2f} | {r['converged_law']:8d} | {r['converged_truth']:10d} | "
                  f"{r['iterations_median']:6.1f} | {r['iterations_max']:6d} | {r['mirror_iterations']:10d} | "
                  f"{r['true_error_max']:11.2e} | {r['amplitudes_clipped']}", flush=True)
    return rows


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
    ap.add_argument("--drive-mode", choices=("independent", "mirror"), default="independent",
                    help="the node's drive_mode (independent); mirror needs --amplifiers 256")
    ap.add_argument("--coupling-estimate", type=float, default=None,
                    help="mirror: the coupling fraction c the node inverts, 0 <= c < 0.25 (default: the plant's c, "
                         "at most 0.2499)")
    ap.add_argument("--settle-us", type=int, default=None,
                    help="mirror: the node's settle_us in microseconds, the barrier's margin for the bus's skew (20000)")
    ap.add_argument("--study", action="store_true",
                    help="the double-precision study of the schedules (no CAN; see the module doc)")
    args = ap.parse_args()
    couplings = [float(x) for x in args.couplings.split(",") if x.strip()]
    if args.study:
        rows = study(couplings, args.noise, args.seed)
        if args.json:
            args.json.write_text(json.dumps(rows, indent=1))
        return 0
    nodes = tuple(range(args.nodes))
    mirror = None
    if args.drive_mode == "mirror":
        if args.amplifiers != CHANNELS:
            ap.error(f"--drive-mode mirror needs --amplifiers {CHANNELS} (every channel driven at once)")
        if args.coupling_estimate is not None and not 0.0 <= args.coupling_estimate <= C_EST_MAX:
            ap.error(f"--coupling-estimate must be in [0, {C_EST_MAX}] (the node refuses 4c >= 1)")
        settle = 20000 if args.settle_us is None else args.settle_us
        if settle < 0:
            ap.error("--settle-us must be >= 0")
        mirror = {"estimate": args.coupling_estimate, "settle_us": settle}
    rows = []
    print(f"coupled mirror: {len(nodes)} x {CHANNELS} channels, law {args.law}, noise {args.noise:g}, "
          f"amplifiers {args.amplifiers or 'node default'}, paced CAN FD 1/5 Mbit/s, time-true coupling, "
          f"drive {args.drive_mode}" + (f" (settle {mirror['settle_us']} us, c estimate "
                                       f"{'= c' if mirror['estimate'] is None else mirror['estimate']})"
                                       if mirror else ""))
    print(f"{'c':>5} | {'conv node':>9} | {'conv truth':>10} | {'cap':>4} | {'unreach':>7} | {'other':>5} | "
          f"{'it med':>6} | {'it max':>6} | {'true|e| med':>11} | {'true|e| max':>11} | {'wall s':>6} | unsafe | "
          f"mirror its | clamped")
    with tempfile.TemporaryDirectory() as d:
        for cpl in couplings:
            r = run_once(args.bus, Path(d), cpl, args.noise, nodes, args.amplifiers, args.law, args.timeout, args.seed,
                         mirror)
            rows.append(r)
            print(f"{cpl:5.2f} | {r['converged_node']:9d} | {r['converged_truth']:10d} | {r['iteration_cap']:4d} | "
                  f"{r['unreachable']:7d} | {r['other']:5d} | {r['iterations_median']:6.1f} | "
                  f"{r['iterations_max']:6d} | {r['true_error_median']:11.2e} | {r['true_error_max']:11.2e} | "
                  f"{r['wall_s']:6.1f} | {r['unsafe_segments']:6d} | {r['mirror_iterations']:10d} | "
                  f"{r['mirror_clamped']}", flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
