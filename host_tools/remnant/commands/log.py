"""``remnant log``: log every frame of the bus to a file (format by suffix), report drops.

    remnant log --bus vcan0 -o run.blf            (also .asc, .log = candump, .csv, .trc, .gz)
    remnant log --bus vcan0 -o run.blf --rotate-mb 50

Prints ``remnant log ready`` once it listens; stops on SIGTERM/SIGINT, --duration or --count and
prints the frames written and the kernel's drop counter (SO_RXQ_OVFL). Exit status 1 if the
kernel dropped frames.
"""
from __future__ import annotations

import json
import os

from remnant.cli import CliError

NAME = "log"
HELP = "log every CAN frame of the bus to a .blf/.asc/.log file and report dropped frames"
SUFFIXES = (".blf", ".asc", ".log", ".csv", ".trc", ".txt", ".mf4")


def add_arguments(p):
    p.add_argument("--bus", default=os.environ.get("REMNANT_BUS", "vcan0"), help="CAN FD interface")
    p.add_argument("-o", "--output", required=True, help="log file; the suffix picks the format")
    p.add_argument("--rotate-mb", type=float, default=0.0, help="start a new file every N MB")
    p.add_argument("--duration", type=float, default=0.0, help="stop after S seconds")
    p.add_argument("--count", type=int, default=0, help="stop after N frames")
    p.add_argument("--rcvbuf-mb", type=float, default=32.0, help="socket receive buffer (32 MB)")
    p.add_argument("--summary-json", help="write the summary as JSON to this file at exit")


def run(args):
    from remnant.logger import BusLogger

    name = args.output[:-3] if args.output.endswith(".gz") else args.output
    if not name.lower().endswith(SUFFIXES):
        raise CliError(f"unknown log format for {args.output} (use one of {', '.join(SUFFIXES)})")
    lg = BusLogger(args.bus, args.output, rotate_mb=args.rotate_mb,
                   rcvbuf=int(args.rcvbuf_mb * (1 << 20)))
    lg.install_signal_handlers()
    summary = lg.run(args.duration, args.count,
                     on_ready=lambda: print(f"remnant log ready: {args.bus} -> {args.output}",
                                            flush=True))
    drops = summary["kernel_drops"]
    how = "SO_RXQ_OVFL" if summary["drops_reachable"] else "not reachable"
    print(f"log summary: {summary['frames']} frames written ({summary['fd_frames']} FD) in "
          f"{summary['elapsed_s']:.2f} s to {args.output}; kernel drops {drops} ({how})", flush=True)
    if args.summary_json:
        with open(args.summary_json, "w") as f:
            json.dump(summary, f, indent=1)
    return 1 if drops else 0
