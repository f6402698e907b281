"""``remnant start``: START remnant control on a node's channels (acked)."""
from remnant.commands._operator import add_bus_args, add_channel_args, channel_range, connect

NAME = "start"
HELP = "start iterating the selected channels of a node towards their targets"


def add_arguments(p):
    add_bus_args(p)
    add_channel_args(p)


def run(args):
    first, count = channel_range(args)
    with connect(args) as c:
        ack = c.command(args.node, "START", channel_first=first, channel_count=count)
    print(f"node {args.node}: START accepted ({ack.detail} channels)")
    return 0
