"""Logger under load (inside tests/e2e/vm/run): a raw sender floods vcan0 with N CAN FD 64-byte
frames as fast as it can; ``remnant log`` writes them (.blf by default); prints the send rate,
the frames written, the kernel drop counter and the logger's CPU per frame.

    tests/e2e/vm/run .venv/bin/python bench/host/bench_logger.py [--frames 50000] [--suffix .asc]
"""
from __future__ import annotations

import argparse
import json
import socket
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests" / "e2e"))
import helpers as h  # noqa: E402

from remnant.can.bus import pack_fd  # noqa: E402
from remnant.wire import NODE_MASK, Message  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bus", default="vcan0")
    ap.add_argument("--frames", type=int, default=50000)
    ap.add_argument("--suffix", default=".blf")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        out = tmp / f"bench{args.suffix}"
        summary = tmp / "log.json"
        lg = h.start_logger(args.bus, out, tmp / "log.out", extra=["--summary-json", str(summary)])
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
        s.setsockopt(socket.SOL_CAN_RAW, socket.CAN_RAW_FD_FRAMES, 1)
        s.bind((args.bus,))
        t0 = time.monotonic()
        enobufs = 0
        for i in range(args.frames):
            rec = pack_fd(Message.DRIVE_SEGMENTS + (i & NODE_MASK), i.to_bytes(4, "little") * 16)
            while True:
                try:
                    s.send(rec)
                    break
                except OSError:
                    enobufs += 1
                    time.sleep(0.0002)
        send_s = time.monotonic() - t0
        s.close()
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            time.sleep(0.5)
            # the logger has caught up when its file stops growing
            size = out.stat().st_size if out.exists() else 0
            time.sleep(0.5)
            if out.exists() and out.stat().st_size == size and size > 0:
                break
        drained_s = time.monotonic() - t0 - 1.0  # the file stopped growing up to ~1 s ago
        rc = lg.stop()
        r = json.loads(summary.read_text())
        print(f"sent {args.frames} CAN FD 64-byte frames in {send_s:.2f} s "
              f"({args.frames / send_s:.0f} frames/s, {enobufs} ENOBUFS retries); logger wrote "
              f"{r['frames']} to {args.suffix} (exit {rc}; caught up after <= {drained_s:.1f} s: "
              f">= {r['frames'] / max(drained_s, 1e-3):.0f} frames/s sustained), kernel drops {r['kernel_drops']} "
              f"(SO_RXQ_OVFL {'on' if r['drops_reachable'] else 'off'}); "
              f"{'ALL FRAMES LOGGED' if r['frames'] == args.frames and not r['kernel_drops'] else 'FRAMES MISSING'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
