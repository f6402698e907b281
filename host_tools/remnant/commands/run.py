"""``remnant run``: the main demo (table, one 256-channel node, the plant, a Zernike target,
convergence, summary, PNGs; everything stopped at the end). Normally run inside the VM:

    tests/e2e/vm/run .venv/bin/remnant run
"""
from __future__ import annotations

import os
from pathlib import Path

from remnant.wire import PARAMS, Law

NAME = "run"
HELP = "the demo: node + plant on vcan, set a Zernike shape, converge, summary and PNGs"


def add_arguments(p):
    p.add_argument("--bus", default=os.environ.get("REMNANT_BUS", "vcan0"), help="CAN FD interface")
    p.add_argument("-o", "--out", default="out/run", help="output folder (default out/run)")
    p.add_argument("--node", type=int, default=0, help="node number (default 0)")
    p.add_argument("--channels", type=int, default=256, help="channels of the node (256)")
    p.add_argument("--node-binary", help="remnant-node (default $REMNANT_NODE or "
                   "build/firmware/port/linux/remnant-node)")
    p.add_argument("--tick-us", type=int, help="node control period (node default)")
    p.add_argument("--amplifiers", type=int, help="node amplifiers (node default)")
    p.add_argument("--law", default="safe_secant", choices=[law.name.lower() for law in Law])
    p.add_argument("--zernike", default="2,0", help="target mode n,m (default 2,0)")
    p.add_argument("--amplitude", type=float, default=0.1, help="mode amplitude (0.1)")
    p.add_argument("--offset", type=float, default=0.1, help="target offset (0.1)")
    p.add_argument("--timeout", type=float, default=120.0, help="seconds to converge (120)")
    p.add_argument("--measurement-timeout-ms", type=float, default=None,
                   help="node's measurement timeout in ms (default: the node's, "
                        f"{PARAMS['timeout_us'].default / 1000:g} ms)")
    p.add_argument("--unpaced", action="store_true", help="plant at vcan speed")
    p.add_argument("--log", action="store_true", help="also log the bus to OUT/run.blf")
    p.add_argument("--plant-arg", action="append", default=[], metavar="ARG",
                   help="extra argument for `remnant plant` (repeatable), e.g. --plant-arg=--coupling=0.02")


def run(args):
    from remnant.demo import DemoConfig, print_summary, run_demo

    cfg = DemoConfig(bus=args.bus, out=Path(args.out), node=args.node, channels=args.channels,
                     node_binary=args.node_binary, tick_us=args.tick_us, amplifiers=args.amplifiers,
                     law=args.law, zernike=args.zernike, amplitude=args.amplitude,
                     offset=args.offset, timeout=args.timeout, unpaced=args.unpaced,
                     log=args.log, plant_args=list(args.plant_arg),
                     measurement_timeout_ms=args.measurement_timeout_ms)
    res = run_demo(cfg)
    print_summary(res)
    return 0 if res.converged == len(res.rows) and not res.summary["timed_out"] else 1
