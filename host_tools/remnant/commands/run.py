"""``remnant run``: the main demo (table, one 256-channel node, the plant, a Zernike target,
convergence, summary, PNGs; everything stopped at the end). Normally run inside the VM:

    tests/e2e/vm/run .venv/bin/remnant run
"""
from __future__ import annotations

import os
from pathlib import Path

from remnant.argtypes import finite, float_in, int_in, interface_name, lcm_url, output_dir, seconds
from remnant.commands._types import channels_count, node_number, zernike_mode
from remnant.telemetry.channels import DEFAULT_URL
from remnant.wire import PARAMS, Law

NAME = "run"
HELP = "the demo: node + plant on vcan, set a Zernike shape, converge, the truth at the end, CSV and PNGs"
EPILOG = """A channel counts as converged only if its final true |e| (the plant's truth, read after
the whole mirror stopped) is <= tol + 3 sigma (sigma = the plant's --noise); the node's own view
(stop reason CONVERGED) is shown beside it. Exit 0 when every channel converged, 1 otherwise."""


def add_arguments(p):
    p.add_argument("--bus", type=interface_name, default=os.environ.get("REMNANT_BUS", "vcan0"), help="CAN FD interface")
    p.add_argument("-o", "--out", type=output_dir, default="out/run",
                   help="output folder (default out/run): each run writes OUT/<UTC time>_<law>_<shape>/, "
                        "OUT/latest links to the newest")
    p.add_argument("--node", type=node_number, default=0, help="node number (default 0)")
    p.add_argument("--channels", type=channels_count, default=256, help="channels of the node (256)")
    p.add_argument("--node-binary", help="remnant-node (default $REMNANT_NODE or "
                   "build/firmware/port/linux/remnant-node)")
    p.add_argument("--tick-us", type=int_in(50, 1_000_000),
                   help="node control period, 50..1000000 us (node default)")
    p.add_argument("--amplifiers", type=int_in(1, 1024), help="node amplifiers, 1..1024 (node default)")
    p.add_argument("--law", default="safe_secant", choices=[law.name.lower() for law in Law])
    p.add_argument("--zernike", type=zernike_mode, default="2,0", metavar="J|N,M",
                   help="target mode: Noll index J or N,M (default 2,0 = Noll 4, defocus)")
    p.add_argument("--amplitude", type=finite, default=0.1, help="mode amplitude [FS] (0.1)")
    p.add_argument("--offset", type=finite, default=0.1, help="target offset [FS] (0.1)")
    p.add_argument("--timeout", type=seconds, default=120.0, help="seconds to converge (120)")
    p.add_argument("--measurement-timeout-ms", type=float_in(0.0, lo_open=True), default=None,
                   help="node's measurement timeout in ms (default: the node's, "
                        f"{PARAMS['timeout_us'].default / 1000:g} ms)")
    p.add_argument("--unpaced", action="store_true", help="plant at vcan speed")
    p.add_argument("--log", action="store_true", help="also log the bus to the run folder's run.blf")
    p.add_argument("--telemetry", nargs="?", const=DEFAULT_URL, default=None, metavar="URL", type=lcm_url,
                   help=f"also run `remnant telemetry` into this LCM URL (default {DEFAULT_URL})")
    from remnant.can.codec import add_ids_argument

    add_ids_argument(p)
    p.add_argument("--plant-arg", action="append", default=[], metavar="ARG",
                   help="extra argument for `remnant plant` (repeatable), e.g. --plant-arg=--coupling=0.02")


def check_plant_args(plant_args: list[str]) -> None:
    """The --plant-arg values, checked by `remnant plant`'s own parser now, not once the plant
    starts (its one-line usage error, exit 2)."""
    from remnant.cli import build_parser

    build_parser().parse_args(["plant", *plant_args])


def run(args):
    from remnant.demo import DemoConfig, print_summary, run_demo

    check_plant_args(args.plant_arg)
    cfg = DemoConfig(bus=args.bus, out=Path(args.out), node=args.node, channels=args.channels,
                     node_binary=args.node_binary, tick_us=args.tick_us, amplifiers=args.amplifiers,
                     law=args.law, zernike="{},{}".format(*args.zernike), amplitude=args.amplitude,
                     offset=args.offset, timeout=args.timeout, unpaced=args.unpaced,
                     log=args.log, plant_args=list(args.plant_arg), telemetry=args.telemetry,
                     measurement_timeout_ms=args.measurement_timeout_ms, ids=args.ids)
    res = run_demo(cfg)
    print_summary(res)
    return 0 if res.converged == len(res.rows) and not res.summary["timed_out"] else 1
