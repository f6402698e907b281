"""Benchmarks of the plant node over vcan (run inside tests/e2e/vm/run where the host has no CAN):

    tests/e2e/vm/run .venv/bin/python bench/host/bench_plant.py [--iterations 10]

1. Full-mirror iteration, 1024 channels = 4 nodes x 256, driven by the Python node emulator
   (reset, 0, pulse, 0 + measure per channel: 276 DriveSegments + 72 Measurements frames):
   paced to CAN FD 1/5 Mbit/s (bus time, goal <= 100 ms) and unpaced (vcan wall time).
2. Plant throughput: bursts of DriveSegments with 15 measured segments each (one Measurements
   frame back per frame), unpaced: frames per second and CPU per frame of the plant process,
   against the 5896 frames/s of a saturated CAN FD 1/5 Mbit/s bus (64-byte frames, worst case).
Prints the figures and the bus load the plant accounted.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests" / "e2e"))
import helpers as h  # noqa: E402

from remnant.can.bitlen import frame_seconds  # noqa: E402
from remnant.can.bus import pack_fd, recv_records  # noqa: E402
from remnant.can.pacing import frames_per_second  # noqa: E402


def iteration_bench(bus, tmp: Path, paced: bool, iterations: int) -> dict:
    summary = tmp / f"plant-{'paced' if paced else 'unpaced'}.json"
    extra = ["--summary-json", str(summary)] + ([] if paced else ["--unpaced"])
    with h.start_plant(bus, tmp / "plant.log", nodes=(0, 1, 2, 3), channels=256, extra=extra) as p:
        em = h.NodeEmulator(bus, nodes=(0, 1, 2, 3), channels=256)
        rng = np.random.default_rng(0)
        times = []
        try:
            for k in range(iterations + 1):
                A = {n: rng.uniform(0, 400, 256) for n in range(4)}
                _, dt = em.iteration(A)
                if k:  # first one warms up
                    times.append(dt)
        finally:
            em.close()
        p.stop()
    s = json.loads(summary.read_text())
    return {"median_ms": 1e3 * statistics.median(times), "min_ms": 1e3 * min(times),
            "max_ms": 1e3 * max(times), "plant_cpu_us_per_frame": s["cpu_us_per_frame"],
            "bus_load_percent": s["bus_load_percent"]}


def throughput_bench(bus, tmp: Path, frames: int, window: int) -> dict:
    summary = tmp / "plant-tp.json"
    with h.start_plant(bus, tmp / "plant-tp.log", nodes=(0,), channels=1024,
                       extra=["--unpaced", "--summary-json", str(summary),
                              *os.environ.get("BENCH_PLANT_EXTRA", "").split()]) as p:
        em = h.NodeEmulator(bus, nodes=(0,), channels=1024)
        drive = em.drive
        seg_id = em.p.frame_id("DriveSegments", 0)
        recs = []
        for k in range(256):
            chans = [(k * 15 + i) % 1024 for i in range(15)]
            data = drive.pack({"Count": 15, "Seq": k, "Slew": 65535},  # ramps of us: CPU-bound
                              [(c, 1, (k * 37 + i) % 800000 - 400000) for i, c in enumerate(chans)])
            recs.append(pack_fd(seg_id, data))
        sent = got = 0
        t0 = time.monotonic()
        while got < frames:
            while sent < frames and sent - got < window:
                em.tx.send_raw(recs[sent % len(recs)])
                sent += 1
            got += len(recv_records(em.bus.socket, 5.0, max_frames=window))
            if time.monotonic() - t0 > 120:
                raise TimeoutError(f"{got} of {frames} answers")
        wall = time.monotonic() - t0
        em.close()
        p.stop()
    s = json.loads(summary.read_text())
    fps_cpu = 1e6 / s["cpu_us_per_frame"] if s["cpu_us_per_frame"] else float("inf")
    return {"frames_rx": s["frames_rx"], "frames_tx": s["frames_tx"], "wall_s": wall,
            "frames_per_s_wall": (s["frames_rx"] + s["frames_tx"]) / wall,
            "cpu_us_per_frame": s["cpu_us_per_frame"], "frames_per_s_per_core": fps_cpu,
            "bus_load_percent_if_paced": s["bus_load_percent"]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bus", default="vcan0")
    ap.add_argument("--iterations", type=int, default=10)
    ap.add_argument("--frames", type=int, default=20000)
    ap.add_argument("--window", type=int, default=64)
    args = ap.parse_args()
    frame = frame_seconds(64, fd=True, brs=True, bitrate=1e6, data_bitrate=5e6)
    ideal = (4 * 69 + 4 * 18) * frame
    sat = frames_per_second(64)
    print(f"CAN FD 1/5 Mbit/s, 64-byte frame worst case {frame * 1e6:.1f} us -> saturated bus "
          f"{sat:.0f} frames/s; 1024-channel iteration = 348 frames = {ideal * 1e3:.1f} ms of bus time")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for paced in (True, False):
            r = iteration_bench(args.bus, tmp, paced, args.iterations)
            name = "paced 1/5 Mbit/s" if paced else "unpaced (vcan)"
            print(f"full-mirror iteration, 1024 ch, {name}: median {r['median_ms']:.1f} ms "
                  f"(min {r['min_ms']:.1f}, max {r['max_ms']:.1f}) over {args.iterations}; "
                  f"plant {r['plant_cpu_us_per_frame']:.1f} us CPU/frame, bus load "
                  f"{r['bus_load_percent']:.1f} %")
        r = throughput_bench(args.bus, tmp, args.frames, args.window)
        print(f"plant throughput (unpaced, 15 measured segments per frame): "
              f"{r['frames_rx']} rx + {r['frames_tx']} tx frames in {r['wall_s']:.2f} s = "
              f"{r['frames_per_s_wall']:.0f} frames/s wall; {r['cpu_us_per_frame']:.1f} us CPU per "
              f"frame = {r['frames_per_s_per_core']:.0f} frames/s per core "
              f"({100 * r['frames_per_s_per_core'] / sat:.0f} % of a saturated 1/5 Mbit/s bus); "
              f"bus load the traffic would be {r['bus_load_percent_if_paced']:.0f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
