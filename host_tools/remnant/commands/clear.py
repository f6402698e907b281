"""``remnant clear``: CLEAR_FAULT on a node's channels (acked): FAULT channels go to IDLE and
can be started again (``remnant start``). It prints how many were faulted and their causes."""
from remnant.commands._operator import causes_text, channel_view, node_command

NAME = "clear"
HELP = "clear the faults of the selected channels of a node (CLEAR_FAULT: FAULT -> IDLE)"


def clear(c, args, first: int, count: int) -> int:
    rows, _ = channel_view(c, args.node, first, count, extras=())
    faulted = [r["channel"] for r in rows if r["state"] == "FAULT"]
    causes = causes_text(c, args.node, faulted)
    ack = c.command(args.node, "CLEAR_FAULT", channel_first=first, channel_count=count)
    what = (f"{len(faulted)} faulted -> IDLE{f' (causes: {causes})' if causes else ''}"
            if faulted else "no channel was faulted")
    print(f"node {args.node}: CLEAR_FAULT accepted ({ack.detail} channels): {what}")
    return 0


add_arguments, run = node_command(clear)
