"""``remnant abort``: ABORT (ramp every selected channel to 0 V now), acked."""
from remnant.commands._operator import add_bus_args, add_channel_args, channel_range, connect

NAME = "abort"
HELP = "abort: ramp the selected channels of a node to 0 V now"


def add_arguments(p):
    add_bus_args(p)
    add_channel_args(p)


def run(args):
    first, count = channel_range(args)
    with connect(args) as c:
        ack = c.command(args.node, "ABORT", channel_first=first, channel_count=count)
    print(f"node {args.node}: ABORT accepted ({ack.detail} channels)")
    return 0
