"""``remnant set``: targets, law and parameters of a node's channels (every frame acked).

    remnant set --node 0 --channel 5 --target 0.12      SetTargets for one channel
    remnant set --node 0 --channels 0-15 --target 0.1   SetTargets, 15 channels per frame
    remnant set --node 0 --all --target 0.12            NodeCommand SET_TARGET_ALL
    remnant set --node 0 --all --law secant             NodeCommand SELECT_LAW
    remnant set --node 0 --param tol 1e-3               NodeCommand SET_PARAM (physical value)
    remnant set --node 0 --channel 3 --param a0 50V --param max_iter 30
"""
from remnant import params
from remnant.cli import CliError
from remnant.commands._operator import LAWS, add_bus_args, add_channel_args, channel_range, connect, hold_target_note
from remnant.commands._types import target
from remnant.wire import REMNANT_SCALE

NAME = "set"
HELP = "set targets (remnant, normalized full scale), the update law or a parameter of a node"
EPILOG = params.help_table() + """

channel parameters apply to the selected channels (default every channel), node parameters
to the node; read them back with `remnant get`."""


def add_arguments(p):
    add_bus_args(p)
    add_channel_args(p)
    p.add_argument("--target", type=target, help="target remnant in normalized full scale [-2, 2)")
    p.add_argument("--law", choices=sorted(LAWS), help="update law of the selected channels")
    p.add_argument("--param", nargs=2, action="append", metavar=("NAME", "VALUE"), default=[],
                   help="SET_PARAM: parameter NAME to VALUE in its unit (list below); repeatable")


def parse_params(pairs) -> list[tuple[object, int]]:
    """(Param, raw value) of every ``--param NAME VALUE``, checked before anything is sent."""
    out = []
    for name, text in pairs:
        p = params.lookup(name)
        out.append((p, params.to_raw(p, params.parse(p, text))))
    return out


def run(args):
    if args.target is None and args.law is None and not args.param:
        raise CliError("nothing to set: give --target, --law or --param NAME VALUE")
    settings = parse_params(args.param)
    first, count = channel_range(args)
    with connect(args) as c:
        if args.target is not None:
            if count == 0:
                ack = c.command(args.node, "SET_TARGET_ALL",
                                value=int(round(args.target / REMNANT_SCALE)))
                print(f"node {args.node}: target {args.target:g} for all channels ({ack.detail})")
            else:
                c.set_targets(args.node, [(ch, args.target) for ch in range(first, first + count)])
                print(f"node {args.node}: target {args.target:g} for {count} channel(s) from {first}")
            print(hold_target_note(c, args.node))
        if args.law is not None:
            ack = c.command(args.node, "SELECT_LAW", channel_first=first, channel_count=count,
                            law=LAWS[args.law])
            print(f"node {args.node}: law {args.law} ({ack.detail} channels)")
        for p, raw in settings:
            ack = c.set_param_raw(args.node, p, raw, channel_first=first, channel_count=count)
            where = f"{ack.detail} channels" if p.scope == "channel" else "node"
            print(f"node {args.node}: {p.name} = {params.show(p, raw)} ({where})")
    return 0
