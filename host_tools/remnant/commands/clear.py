"""``remnant clear``: CLEAR_FAULT on a node's channels (acked): FAULT channels go to IDLE and
can be started again (``remnant start``). It prints how many were faulted and their causes."""
from remnant.commands._operator import add_bus_args, add_channel_args, causes_text, channel_range, channel_view, connect

NAME = "clear"
HELP = "clear the faults of the selected channels of a node (CLEAR_FAULT: FAULT -> IDLE)"


def add_arguments(p):
    add_bus_args(p)
    add_channel_args(p)


def run(args) -> int:
    first, count = channel_range(args)
    with connect(args) as c:
        rows, _ = channel_view(c, args.node, first, count, extras=())
        faulted = [r["channel"] for r in rows if r["state"] == "FAULT"]
        causes = causes_text(c, args.node, faulted)
        ack = c.command(args.node, "CLEAR_FAULT", channel_first=first, channel_count=count)
    what = (f"{len(faulted)} faulted -> IDLE{f' (causes: {causes})' if causes else ''}"
            if faulted else "no channel was faulted")
    print(f"node {args.node}: CLEAR_FAULT accepted ({ack.detail} channels): {what}")
    return 0
