"""``remnant status``: what a node says of its channels (QUERY -> ChannelStatus frames, plus the
read-only channel parameters ``target``, ``v_now`` and ``fault_cause`` by GET_PARAM where the
node has them).

    remnant status --node 0                     one table
    remnant status --node 0 --watch             the table refreshed every second until Ctrl-C
    remnant status --node 0 --channels 0-15 --json   JSON lines (enums by name), one per channel

Columns: ``A_last [V]`` is the last pulse amplitude, ``V_now [V]`` the voltage applied now (0
after ABORT or once a pulse cycle ended: the remnant is what stays at 0 V); ``target`` and
``achieved`` (= target + e) are remnants in normalized full scale [FS]; ``cause`` is why a FAULT
channel faulted (MEASUREMENT_TIMEOUT, SENSOR_LOST, ...; ``remnant clear`` clears it).
Amplitudes travel as fractions of the node's A_max; volts use the node's A_max.
"""
from remnant.argtypes import count, float_in
from remnant.cli import console
from remnant.commands._operator import add_bus_args, add_channel_args, channel_range, channel_view, connect

NAME = "status"
HELP = "show the state, stop reason and cause, law, iteration, voltages, target and error of a node's channels"
EPILOG = __doc__.split("\n\n", 1)[1]

#: table columns: header, row key, format
COLUMNS = (("ch", "channel", "{}"), ("state", "state", "{}"), ("stop", "stop_reason", "{}"),
           ("cause", "fault_cause", "{}"), ("law", "law", "{}"), ("iter", "iteration", "{}"),
           ("A_last [V]", "a_last_v", "{:.2f}"), ("V_now [V]", "v_now", "{:.2f}"),
           ("target [FS]", "target", "{:+.4f}"), ("achieved [FS]", "achieved", "{:+.4f}"),
           ("error [FS]", "error", "{:+.2e}"))


def add_arguments(p):
    add_bus_args(p)
    add_channel_args(p)
    p.add_argument("--json", action="store_true",
                   help="print JSON lines (one per channel, enums by name) instead of a table")
    p.add_argument("--watch", action="store_true",
                   help="refresh the table until Ctrl-C (with --json: JSON lines per refresh, with time t)")
    p.add_argument("--interval", type=float_in(0.05, 3600), default=1.0,
                   help="seconds between refreshes with --watch, 0.05..3600 (default 1)")
    p.add_argument("--refreshes", type=count, default=0, help="with --watch: stop after this many "
                   "tables (default 0 = until Ctrl-C)")


def run(args):
    import json

    first, n = channel_range(args)
    with connect(args) as c:
        if args.watch and args.json:
            return watch_json(args, c, first, n)
        if args.watch:
            return watch(args, c, first, n)
        c.check_unique(args.node)  # two nodes with this number: one clear error, not a mixed table
        rows, notes = channel_view(c, args.node, first, n)
        a_max = c.a_max(args.node)
    if args.json:
        for r in rows:
            print(json.dumps(r))
        return 0
    con = console()
    con.print(status_table(rows, title(args, a_max)))
    con.print(state_counts(rows))
    for note in notes:
        con.print(f"[dim]{note}[/dim]")
    return 0


def title(args, a_max: float) -> str:
    return f"node {args.node} on {args.bus}, A_max {a_max:g} V"


def watch(args, c, first: int, n: int) -> int:
    """The table, refreshed every ``args.interval`` s (rich Live) until Ctrl-C or ``--refreshes``."""
    import time

    from rich.console import Group
    from rich.live import Live

    shown = 0
    try:
        with Live(console=console(), refresh_per_second=4, auto_refresh=False) as live:
            while True:
                t0 = time.monotonic()
                rows, notes = channel_view(c, args.node, first, n)
                stamp = time.strftime("%H:%M:%S")
                live.update(Group(status_table(rows, f"{title(args, c.a_max(args.node))}, {stamp}"),
                                  state_counts(rows), health(c, args.node), *notes), refresh=True)
                shown += 1
                if args.refreshes and shown >= args.refreshes:
                    return 0
                time.sleep(max(0.0, args.interval - (time.monotonic() - t0)))
    except KeyboardInterrupt:
        return 0


def watch_json(args, c, first: int, n: int) -> int:
    """``--watch --json``: every refresh's rows as JSON lines, each with its UTC time ``t``."""
    import json
    import time

    shown = 0
    try:
        while not args.refreshes or shown < args.refreshes:
            t0 = time.monotonic()
            rows, _ = channel_view(c, args.node, first, n)
            stamp = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
            for r in rows:
                print(json.dumps({"t": stamp, **r}), flush=True)
            shown += 1
            time.sleep(max(0.0, args.interval - (time.monotonic() - t0)))
    except KeyboardInterrupt:
        pass
    return 0


def health(c, node: int) -> str:
    """The node's next Heartbeat as a line: state, uptime, channel counts, frames dropped."""
    from remnant.cli import CliError
    from remnant.commands._operator import enum_name
    from remnant.wire import NodeState

    try:
        hb = c.heartbeat(node, timeout=0.3)
    except CliError:
        return f"node {node}: no heartbeat within 0.3 s"
    return (f"node {node} {enum_name(NodeState, hb['State'])}, up {hb['UptimeMs'] / 1000:.1f} s: "
            f"{hb['Active']} active, {hb['Holding']} holding, {hb['Faulted']} faulted, "
            f"{hb['FramesDropped']} frames dropped")


def cell(row: dict, key: str, fmt: str) -> str:
    v = row.get(key)
    if v is None:
        return "n/a"
    if key == "fault_cause" and v == "OK":
        return ""
    return fmt.format(v)


def status_table(rows, title=""):
    from rich.table import Table

    t = Table(title=title, show_lines=False, pad_edge=False)
    for head, key, fmt in COLUMNS:
        t.add_column(head, justify="left" if fmt == "{}" and key != "channel" and key != "iteration" else "right")
    for r in rows:
        t.add_row(*(cell(r, key, fmt) for _, key, fmt in COLUMNS))
    return t


def state_counts(rows) -> str:
    from collections import Counter

    states = Counter(r["state"] for r in rows)
    return ", ".join(f"{v} {k}" for k, v in sorted(states.items()))

