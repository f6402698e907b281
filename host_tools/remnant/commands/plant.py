"""``remnant plant``: the simulated mirror (amplifiers, Preisach actuators, sensor) on the bus.

    remnant plant --bus vcan0 --nodes 0,1,2,3 --channels-per-node 256 \\
                  --bitrate 1000000 --data-bitrate 5000000        (paced, the default)
    remnant plant --bus vcan0 --unpaced

Prints ``remnant plant ready`` once it listens; SIGTERM / SIGINT stop it with a summary (JSON
with --summary-json PATH).
"""
from __future__ import annotations

import json
import os

from remnant.cli import CliError
from remnant.wire import A_MAX_LIMIT_V, FIELDS, MAX_NODES

CHANNELS_MAX = FIELDS["Heartbeat"]["Channels"].max_raw

NAME = "plant"
HELP = "run the simulated plant node (Preisach actuators + sensor) for one or more firmware nodes"


def parse_nodes(text: str) -> list[int]:
    try:
        nodes = sorted({int(v) for v in text.split(",") if v.strip() != ""})
    except ValueError:
        raise CliError(f"--nodes must be a comma list of node numbers, got {text!r}") from None
    if not nodes or any(not 0 <= n < MAX_NODES for n in nodes):
        raise CliError(f"--nodes must name nodes 0..{MAX_NODES - 1}, got {text!r}")
    return nodes


def add_arguments(p):
    p.add_argument("--bus", default=os.environ.get("REMNANT_BUS", "vcan0"), help="CAN FD interface")
    p.add_argument("--nodes", default="0", help="firmware nodes served, e.g. 0,1,2,3 (default 0)")
    p.add_argument("--channels-per-node", type=int, default=256, help="channels of each node (256)")
    p.add_argument("--levels", type=int, default=2000,
                   help="Preisach grid n (default 2000: remnant steps 1e-3, within the tolerance)")
    p.add_argument("--a-max", type=float, default=400.0,
                   help=f"saturation amplitude in V, 1..{A_MAX_LIMIT_V} (400); drive fractions "
                        "from the nodes are fractions of it (the node's table A_max)")
    p.add_argument("--weights", choices=("uniform", "gaussian"), default="uniform")
    p.add_argument("--weights-file", action="append", default=[], metavar="PATH",
                   help="weight matrix (.npy/.csv, remnant.weights) as a table; repeat for several "
                        "(channel %% K); resampled to --levels")
    p.add_argument("--tables", type=int, default=1, help="number of weight tables (channel %% K)")
    p.add_argument("--gain-spread", type=float, default=0.05, help="per-channel gain 1 +- s (0.05)")
    p.add_argument("--offset-spread", type=float, default=0.0, help="per-channel offset +- s")
    p.add_argument("--noise", type=float, default=1e-4, help="sensor noise sigma (FS, 1e-4)")
    p.add_argument("--coupling", type=float, default=0.0, help="neighbour coupling fraction")
    p.add_argument("--interface-depth", type=int, default=6,
                   help="random initial interface depth (0: start at negative saturation)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--sensor-lost", default="", help="global channels whose sensor reports lost")
    p.add_argument("--bitrate", type=float, default=1_000_000, help="nominal bit rate (1e6)")
    p.add_argument("--data-bitrate", type=float, default=5_000_000, help="data bit rate (5e6)")
    p.add_argument("--unpaced", action="store_true", help="answer at vcan speed (no pacing)")
    p.add_argument("--no-account-all", action="store_true",
                   help="account only DriveSegments + own frames for bus time (no second socket)")
    p.add_argument("--no-ramp-delay", action="store_true",
                   help="answer measurements at once instead of after the segment's ramp (|dV|/slew)")
    p.add_argument("--duration", type=float, default=0.0, help="stop after S seconds (0: never)")
    p.add_argument("--stats-interval", type=float, default=0.0, help="print stats every S s")
    p.add_argument("--summary-json", help="write the summary as JSON to this file at exit")


def run(args):
    from remnant.can.bus import check_interface, open_bus
    from remnant.can.codec import protocol
    from remnant.can.pacing import BusClock
    from remnant.plant_node import PlantConfig, PlantNode, PlantServer, build_plant, plant_filters

    nodes = parse_nodes(args.nodes)
    if not 1.0 <= args.a_max <= A_MAX_LIMIT_V:
        raise CliError(f"--a-max {args.a_max:g} outside [1, {A_MAX_LIMIT_V}] V")
    check_interface(args.bus)  # before building the plant: a missing bus fails at once
    if not 1 <= args.channels_per_node <= CHANNELS_MAX:
        raise CliError(f"--channels-per-node must be 1..{CHANNELS_MAX}")
    cfg = PlantConfig(nodes=nodes, channels_per_node=args.channels_per_node, levels=args.levels,
                      a_max=args.a_max, weights=args.weights, tables=args.tables,
                      gain_spread=args.gain_spread, offset_spread=args.offset_spread,
                      noise_sigma=args.noise, seed=args.seed, coupling=args.coupling,
                      interface_depth=args.interface_depth, weights_files=list(args.weights_file))
    try:
        plant = build_plant(cfg)
    except ImportError as exc:
        raise CliError(f"the sim extension is missing ({exc}); run scripts/setup") from None
    except (ValueError, TypeError) as exc:
        raise CliError(f"bad plant configuration: {exc}") from None
    proto = protocol()
    lost = {int(v) for v in args.sensor_lost.split(",") if v.strip()}
    server = PlantServer(plant, nodes=nodes, channels_per_node=args.channels_per_node,
                         a_max=args.a_max, proto=proto, sensor_lost=lost)
    bus = open_bus(args.bus, can_filters=plant_filters(proto, nodes), rcvbuf=4 << 20)
    clock = BusClock(args.bitrate, args.data_bitrate, paced=not args.unpaced)
    node = PlantNode(bus, server, clock, channel_name=args.bus, stats_interval=args.stats_interval,
                     ramp_delay=not args.no_ramp_delay, account_all=not args.no_account_all)
    node.install_signal_handlers()
    pace = "unpaced" if args.unpaced else f"paced {args.bitrate / 1e6:g}/{args.data_bitrate / 1e6:g} Mbit/s"
    print(f"remnant plant ready: {args.bus}, nodes {','.join(map(str, nodes))} x "
          f"{args.channels_per_node} channels, {pace}", flush=True)
    try:
        summary = node.serve(args.duration)
    finally:
        node.close()
        bus.shutdown()
    summary.update(nodes=nodes, channels=len(nodes) * args.channels_per_node, paced=not args.unpaced)
    print("plant summary: " + ", ".join(
        f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in summary.items()),
        flush=True)
    if args.summary_json:
        with open(args.summary_json, "w") as f:
            json.dump(summary, f, indent=1)
    return 0
