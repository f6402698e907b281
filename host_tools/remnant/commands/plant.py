"""``remnant plant``: the simulated mirror (amplifiers, Preisach actuators, sensor) on the bus.

    remnant plant --bus vcan0 --nodes 0,1,2,3 --channels-per-node 256 \\
                  --bitrate 1000000 --data-bitrate 5000000        (paced, the default)
    remnant plant --bus vcan0 --unpaced

Prints ``remnant plant ready`` once it listens; SIGTERM / SIGINT stop it with a summary (JSON
with --summary-json PATH: ``unsafe_segments`` (goal 0), ``watchdog_trips``, ``bus_down_events``
among the counters). ``--truth-out FILE`` writes every channel's true remnant
(``node,channel,true_remnant``, FS; :mod:`remnant.plant_truth`) at exit, once every received
ramp has ended, and on SIGUSR1 (the truth at that moment); ``--lcm-url`` publishes it as
``plant_truth_t`` on REMNANT_TRUTH after each second with segments and at exit.
"""
from __future__ import annotations

import argparse
import json
import os

from remnant.argtypes import duration, float_in, input_file, int_in, interface_name, lcm_url, output_file
from remnant.cli import CliError, CliFailure
from remnant.commands._types import CHANNELS_MAX, LEVELS_MAX, a_max_volts, channels_count, int_list, levels, node_list
from remnant.plant_limits import DEFAULT_MAX_SLEW
from remnant.wire import A_MAX_LIMIT_V, MAX_NODES

NAME = "plant"
HELP = "run the simulated plant node (Preisach actuators + sensor) for one or more firmware nodes"


def add_arguments(p):
    from remnant.can.codec import add_ids_argument

    add_ids_argument(p)
    p.add_argument("--bus", type=interface_name, default=os.environ.get("REMNANT_BUS", "vcan0"), help="CAN FD interface")
    p.add_argument("--nodes", type=node_list, default="0", help="firmware nodes served, e.g. 0,1,2,3 (default 0)")
    p.add_argument("--channels-per-node", type=channels_count, default=256, help="channels of each node (256)")
    p.add_argument("--levels", type=levels, default=2000,
                   help=f"Preisach grid n, 2..{LEVELS_MAX} (default 2000: remnant steps 1e-3, "
                        "within the tolerance)")
    p.add_argument("--a-max", type=a_max_volts, default=400.0,
                   help=f"saturation amplitude in V, 1..{A_MAX_LIMIT_V} (400); drive fractions "
                        "from the nodes are fractions of it (the node's table A_max)")
    p.add_argument("--weights", choices=("uniform", "gaussian"), default="uniform")
    p.add_argument("--weights-file", type=input_file, action="append", default=[], metavar="PATH",
                   help="weight matrix (.npy/.csv, remnant.weights) as a table; repeat for several "
                        "(channel %% K); resampled to --levels")
    p.add_argument("--tables", type=int_in(1, 64), default=1, help="number of weight tables (channel %% K)")
    p.add_argument("--gain-spread", type=float_in(0.0, 1.0, hi_open=True), default=0.05,
                   help="per-channel gain 1 +- s, 0 <= s < 1 (0.05)")
    p.add_argument("--offset-spread", type=float_in(0.0, 1.0), default=0.0,
                   help="per-channel offset +- s, 0..1 FS (0)")
    p.add_argument("--noise", type=float_in(0.0, 1.0), default=1e-4, help="sensor noise sigma (FS, 1e-4)")
    p.add_argument("--coupling", type=float_in(0.0, 1.0, hi_open=True), default=0.0,
                   help="neighbour coupling: fraction of each 4-neighbour's drive voltage a channel sees, "
                        "0 <= c < 1 (0); > 0: the ramps couple as they overlap in time (docs/plant.md)")
    p.add_argument("--interface-depth", type=int_in(0, 1000), default=6,
                   help="random initial interface depth (0: start at negative saturation)")
    p.add_argument("--seed", type=int_in(0, 2**32 - 1), default=1)
    p.add_argument("--sensor-lost", type=int_list(0, MAX_NODES * CHANNELS_MAX - 1, "global channels", empty=True),
                   default="", help="global channels whose sensor reports lost")
    p.add_argument("--bitrate", type=float_in(1e3, 1e6), default=1_000_000,
                   help="nominal bit rate, 1e3..1e6 (1e6)")
    p.add_argument("--data-bitrate", type=float_in(1e3, 20e6), default=5_000_000,
                   help="data bit rate, 1e3..20e6 (5e6)")
    p.add_argument("--unpaced", action="store_true", help="answer at vcan speed (no pacing)")
    p.add_argument("--no-account-all", action="store_true",
                   help="account only DriveSegments + own frames for bus time (no second socket)")
    p.add_argument("--no-ramp-delay", action="store_true",
                   help="answer measurements at once instead of after the segment's ramp (|dV|/slew)")
    p.add_argument("--duration", type=duration, default=0.0, help="stop after S seconds (0: never)")
    p.add_argument("--stats-interval", type=duration, default=0.0,
                   help="print a stats line (frames, segments, bus load %%, us/frame, unsafe segments) "
                        "on stderr every S seconds (0: never)")
    p.add_argument("--summary-json", type=output_file, help="write the summary as JSON to this file at exit")
    p.add_argument("--truth-out", type=truth_file, metavar="FILE",
                   help="CSV node,channel,true_remnant (FS) of every channel, written atomically at "
                        "exit (after the last ramp) and on SIGUSR1")
    p.add_argument("--lcm-url", type=lcm_url, metavar="URL",
                   help="publish the truth (plant_truth_t on REMNANT_TRUTH) on this LCM URL after each "
                        "second with segments and at exit, e.g. udpm://239.255.76.67:7667?ttl=0")
    p.add_argument("--watchdog-ms", type=float_in(0.0, 3.6e6), default=500.0, metavar="MS",
                   help="amplifier watchdog: ramp a node's channels to 0 V when it sent no drive and no "
                        "heartbeat for MS milliseconds, 0..3.6e6 (500; 0 = off)")
    p.add_argument("--watchdog-slew", type=float_in(1.0, 65535.0), default=100.0, metavar="V_PER_MS",
                   help="ramp rate of the watchdog's ramps to 0 V in V/ms, 1..65535 (100)")
    p.add_argument("--max-slew", type=float_in(1.0, 65535.0), default=DEFAULT_MAX_SLEW, metavar="V_PER_MS",
                   help=f"amplifier slew limit in V/ms, 1..65535 ({DEFAULT_MAX_SLEW:g}): a frame with slew 0 "
                        "or above it is unsafe (counted, ramped at the limit)")


def truth_file(text: str) -> str:
    """--truth-out: a file (not stdout: it is replaced atomically)."""
    if text == "-":
        raise argparse.ArgumentTypeError("the truth is a file, not stdout (-)")
    return output_file(text)


def run(args):
    from remnant.can.bus import check_interface, open_bus
    from remnant.can.codec import protocol
    from remnant.can.pacing import BusClock
    from remnant.plant_node import PlantConfig, PlantNode, PlantServer, build_plant, plant_filters

    nodes = args.nodes
    total = len(nodes) * args.channels_per_node
    if any(ch >= total for ch in args.sensor_lost):
        raise CliError(f"--sensor-lost names channels beyond the plant's {total}")
    if args.data_bitrate < args.bitrate:
        raise CliError(f"--data-bitrate {args.data_bitrate:g} below --bitrate {args.bitrate:g}")
    check_interface(args.bus)  # before building the plant: a missing bus fails at once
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
    if args.coupling and not hasattr(plant, "schedule"):
        raise CliFailure("the sim extension predates the time-true coupling (no BatchPlant.schedule); "
                         "run scripts/setup to rebuild it")
    proto = protocol(args.ids)
    lost = set(args.sensor_lost)
    publish = None
    if args.lcm_url:
        from remnant.plant_truth import TruthPublisher
        from remnant.telemetry.publisher import Publisher, open_lcm

        publish = TruthPublisher(Publisher(open_lcm(args.lcm_url), args.lcm_url))
    # coupling: ramps in time (BatchPlant.schedule); without it the batches are exact and faster
    server = PlantServer(plant, nodes=nodes, channels_per_node=args.channels_per_node,
                         a_max=args.a_max, proto=proto, sensor_lost=lost, timed=args.coupling != 0,
                         max_slew=args.max_slew)
    bus = open_bus(args.bus, can_filters=plant_filters(proto, nodes), rcvbuf=4 << 20)
    clock = BusClock(args.bitrate, args.data_bitrate, paced=not args.unpaced)
    node = PlantNode(bus, server, clock, channel_name=args.bus, stats_interval=args.stats_interval,
                     ramp_delay=not args.no_ramp_delay, account_all=not args.no_account_all,
                     watchdog_s=args.watchdog_ms / 1000.0, watchdog_slew=args.watchdog_slew,
                     truth_out=args.truth_out, truth_publish=publish)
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
        os.makedirs(os.path.dirname(os.path.abspath(args.summary_json)), exist_ok=True)
        with open(args.summary_json, "w") as f:
            json.dump(summary, f, indent=1)
    return 0
