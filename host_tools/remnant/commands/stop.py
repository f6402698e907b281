"""``remnant stop``: STOP (finish the current pulse, then hold) on a node's channels (acked)."""
from remnant.commands._operator import add_bus_args, add_channel_args, channel_range, connect

NAME = "stop"
HELP = "stop the selected channels of a node (finish the current pulse, hold)"


def add_arguments(p):
    add_bus_args(p)
    add_channel_args(p)


def run(args):
    first, count = channel_range(args)
    with connect(args) as c:
        ack = c.command(args.node, "STOP", channel_first=first, channel_count=count)
    print(f"node {args.node}: STOP accepted ({ack.detail} channels)")
    return 0
