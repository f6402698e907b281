"""``remnant set``: targets, law and parameters of a node's channels (every frame acked).

    remnant set --node 0 --channel 5 --target 0.12      SetTargets for one channel
    remnant set --node 0 --channels 0-15 --target 0.1   SetTargets, 15 channels per frame
    remnant set --node 0 --all --target 0.12            NodeCommand SET_TARGET_ALL
    remnant set --node 0 --all --law secant             NodeCommand SELECT_LAW
    remnant set --node 0 --param 3 --value 100          NodeCommand SET_PARAM (raw core format)
"""
from remnant.cli import CliError
from remnant.commands._operator import LAWS, add_bus_args, add_channel_args, channel_range, connect

NAME = "set"
HELP = "set targets (remnant, normalized full scale), the update law or a parameter of a node"


def add_arguments(p):
    add_bus_args(p)
    add_channel_args(p)
    p.add_argument("--target", type=float, help="target remnant in normalized full scale [-2, 2)")
    p.add_argument("--law", choices=sorted(LAWS), help="update law of the selected channels")
    p.add_argument("--param", type=int, help="SET_PARAM: parameter id (firmware core)")
    p.add_argument("--value", type=int, help="SET_PARAM: raw value (i32, the core's format)")


def run(args):
    from remnant.can.client import Q20, TARGET_MAX, TARGET_MIN

    if args.target is None and args.law is None and args.param is None:
        raise CliError("nothing to set: give --target, --law or --param/--value")
    if (args.param is None) != (args.value is None):
        raise CliError("--param and --value go together")
    first, count = channel_range(args)
    with connect(args) as c:
        if args.target is not None:
            if not TARGET_MIN <= args.target <= TARGET_MAX:
                raise CliError(f"target {args.target} outside [-2, 2)")
            if count == 0:
                ack = c.command(args.node, "SET_TARGET_ALL", value=int(round(args.target / Q20)))
                print(f"node {args.node}: target {args.target:g} for all channels ({ack.detail})")
            else:
                c.set_targets(args.node, [(ch, args.target) for ch in range(first, first + count)])
                print(f"node {args.node}: target {args.target:g} for {count} channel(s) from {first}")
        if args.law is not None:
            ack = c.command(args.node, "SELECT_LAW", channel_first=first, channel_count=count,
                            law=LAWS[args.law])
            print(f"node {args.node}: law {args.law} ({ack.detail} channels)")
        if args.param is not None:
            ack = c.command(args.node, "SET_PARAM", channel_first=first, channel_count=count,
                            param_id=args.param, value=args.value)
            print(f"node {args.node}: parameter {args.param} = {args.value} ({ack.detail})")
    return 0
