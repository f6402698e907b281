"""``remnant get``: read parameters back from a node (GET_PARAM), in physical units.

    remnant get --node 0 --param tol --channel 5     one channel parameter of channel 5
    remnant get --node 0 --param timeout_us          a node parameter
    remnant get --node 0 --all [--channel 5] --json  every parameter (channel ones of channel 5)
"""
from remnant import params
from remnant.cli import CliError
from remnant.commands._operator import add_bus_args, channel_range, connect
from remnant.commands._types import channel_number
from remnant.wire import Error

NAME = "get"
HELP = "read parameters of a node or channel back (GET_PARAM), with their units"
EPILOG = params.help_table()


def add_arguments(p):
    add_bus_args(p)
    p.add_argument("--param", action="append", default=[], metavar="NAME",
                   help="parameter to read (repeatable; list below)")
    p.add_argument("--all", action="store_true", help="every parameter")
    p.add_argument("--channel", type=channel_number, default=0,
                   help="channel of the channel parameters (default 0)")
    p.add_argument("--json", action="store_true", help="print JSON lines")


def run(args):
    import json

    from remnant.can.client import Rejected

    if not args.param and not args.all:
        raise CliError("nothing to get: give --param NAME or --all")
    wanted = [params.lookup(n) for n in (params.names() if args.all else args.param)]
    channel, _ = channel_range(args)
    with connect(args) as c:
        rows = []
        for p in wanted:
            try:
                raw = c.get_param_raw(args.node, p.name, channel)
            except Rejected as exc:
                # --all on a node built before a parameter: say so for that one, go on
                if not (args.all and exc.result == Error.BAD_PARAM):
                    raise
                raw = None
            rows.append({"node": args.node, "channel": channel if p.scope == "channel" else None,
                         "name": p.name, "value": None if raw is None else p.to_physical(raw),
                         "unit": p.unit, "raw": raw})
    for p, r in zip(wanted, rows):
        if args.json:
            print(json.dumps(r))
        else:
            where = f"channel {channel}" if r["channel"] is not None else "node"
            shown = "(not on this node)" if r["raw"] is None else params.show(p, r["raw"])
            print(f"{p.name:<16} {shown:<22} ({where})")
    return 0
