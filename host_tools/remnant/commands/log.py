"""``remnant log``: log every frame of the bus to a file (format by suffix), report drops.

    remnant log --bus vcan0 -o run.blf            (also .asc, .log = candump, .txt; .asc/.log/.txt.gz)
    remnant log --bus vcan0 -o run.blf --rotate-mb 50

Prints ``remnant log ready`` once it listens; stops on SIGTERM/SIGINT, --duration or --count and
prints the frames written and the kernel's drop counter (SO_RXQ_OVFL). Exit status 1 if the
kernel dropped frames. The bus going down and up is said in one line each way and recorded in
the file as two error frames (CAN_ERR_BUSOFF at the start of the gap, CAN_ERR_RESTARTED at its
end; .asc/.blf also get a comment); logging carries on.
"""
from __future__ import annotations

import argparse
import json
import os

from remnant.argtypes import count, duration, float_in, interface_name, output_file
from remnant.cli import CliError

NAME = "log"
HELP = "log every CAN frame of the bus to a .blf/.asc/.log/.txt file and report dropped frames"
# python-can writers that keep CAN FD frames whole (FDF, BRS, ESI, 64 bytes; checked by
# tests/python/test_cli_bad_inputs.py); .gz compresses the text ones.
FD_SUFFIXES = (".blf", ".asc", ".log", ".txt")
GZ_SUFFIXES = (".asc", ".log", ".txt")
NOT_FD = {".csv": "python-can's CSV has no FD flags", ".trc": "python-can's TRC writer drops FD frames",
          ".mf4": "python-can's MF4 writer needs asammdf, not installed"}


def _has_asammdf() -> bool:
    import importlib.util

    return importlib.util.find_spec("asammdf") is not None


def log_file(text: str) -> str:
    """An output file whose suffix names a format that python-can writes CAN FD frames in."""
    low = text.lower()
    gz = low.endswith(".gz")
    name = low[:-3] if gz else low
    suffix = os.path.splitext(name)[1]
    if suffix == ".mf4" and not gz and _has_asammdf():
        return output_file(text)
    ok = GZ_SUFFIXES if gz else FD_SUFFIXES
    if suffix not in ok:
        why = NOT_FD.get(suffix, "unknown log format")
        if gz and suffix in FD_SUFFIXES:
            why = f"python-can cannot gzip {suffix}"
        raise argparse.ArgumentTypeError(
            f"cannot log CAN FD to {text} ({why}); use {', '.join(FD_SUFFIXES)} or "
            f"{', '.join(s + '.gz' for s in GZ_SUFFIXES)}")
    return output_file(text)


def add_arguments(p):
    p.add_argument("--bus", type=interface_name, default=os.environ.get("REMNANT_BUS", "vcan0"), help="CAN FD interface")
    p.add_argument("-o", "--output", type=log_file, required=True,
                   help=f"log file; the suffix picks the format: {', '.join(FD_SUFFIXES)} "
                        f"(or {', '.join(s + '.gz' for s in GZ_SUFFIXES)})")
    p.add_argument("--rotate-mb", type=float_in(0.0, 1e6), default=0.0,
                   help="start a new file every N MB (0: never)")
    p.add_argument("--duration", type=duration, default=0.0, help="stop after S seconds (0: never)")
    p.add_argument("--count", type=count, default=0, help="stop after N frames (0: never)")
    p.add_argument("--rcvbuf-mb", type=float_in(0.0, 2047.0, lo_open=True), default=32.0,
                   help="socket receive buffer (32 MB)")
    p.add_argument("--summary-json", type=output_file,
                   help="write the summary as JSON to this file at exit")


def run(args):
    from remnant.logger import BusLogger

    if args.rotate_mb > 0 and args.output.lower().endswith(".gz"):
        raise CliError(f"--rotate-mb cannot rotate {args.output}: python-can rotates no .gz files")
    lg = BusLogger(args.bus, args.output, rotate_mb=args.rotate_mb,
                   rcvbuf=int(args.rcvbuf_mb * (1 << 20)))
    lg.install_signal_handlers()
    summary = lg.run(args.duration, args.count,
                     on_ready=lambda: print(f"remnant log ready: {args.bus} -> {args.output}",
                                            flush=True))
    drops = summary["kernel_drops"]
    how = "SO_RXQ_OVFL" if summary["drops_reachable"] else "not reachable"
    print(f"log summary: {summary['frames']} frames written ({summary['fd_frames']} FD) in "
          f"{summary['elapsed_s']:.2f} s to {args.output}; kernel drops {drops} ({how})"
          + (f"; bus down {summary['bus_gaps']} time(s), {summary['bus_down_s']:.1f} s in all"
             if summary["bus_gaps"] else ""), flush=True)
    if args.summary_json:
        with open(args.summary_json, "w") as f:
            json.dump(summary, f, indent=1)
    return 1 if drops else 0
