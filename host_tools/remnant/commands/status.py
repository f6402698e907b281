"""``remnant status``: a table of channel states (QUERY -> ChannelStatus frames). Amplitudes
travel as fractions of the node's A_max; the table shows volts with the node's A_max."""
from remnant.commands._operator import add_bus_args, add_channel_args, channel_range, connect

NAME = "status"
HELP = "show the state, law, iteration, amplitude and error of a node's channels"


def add_arguments(p):
    add_bus_args(p)
    add_channel_args(p)
    p.add_argument("--json", action="store_true", help="print JSON lines instead of a table")


def run(args):
    import json

    first, count = channel_range(args)
    with connect(args) as c:
        rows = c.query(args.node, first, count, timeout=max(args.timeout, 0.5))
        a_max = c.a_max(args.node)
    if args.json:
        for r in rows:
            print(json.dumps(r))
        return 0
    print_status_table(rows, title=f"node {args.node} on {args.bus}, A_max {a_max:g} V")
    return 0


def print_status_table(rows, title=""):
    from collections import Counter

    from rich.console import Console
    from rich.table import Table

    from remnant.wire import ChannelState, Law, StopReason

    names = {"State": ChannelState, "StopReason": StopReason, "Law": Law}
    names = {k: {int(m): m.name for m in e} for k, e in names.items()}

    t = Table(title=title, show_lines=False, pad_edge=False)
    for col in ("ch", "state", "stop", "law", "iter", "A [V]", "error"):
        t.add_column(col, justify="right" if col in ("ch", "iter", "A [V]", "error") else "left")
    for r in rows:
        t.add_row(str(r["channel"]), names["State"].get(r["state"], str(r["state"])),
                  names["StopReason"].get(r["stop_reason"], str(r["stop_reason"])),
                  names["Law"].get(r["law"], str(r["law"])), str(r["iteration"]),
                  f"{r['amplitude']:.2f}", f"{r['error']:+.2e}")
    con = Console()
    con.print(t)
    states = Counter(names["State"].get(r["state"], "?") for r in rows)
    con.print(", ".join(f"{v} {k}" for k, v in sorted(states.items())))
