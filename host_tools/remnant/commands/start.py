"""``remnant start``: START remnant control on a node's channels (acked).

IDLE and HOLD channels start iterating towards their targets; FAULT channels do not start (the
command says how many and why; ``remnant clear`` clears them) and channels already iterating go
on. A channel whose target is 0 FS is warned about (a node that never got a target drives every
channel to remnant 0). Exit 1 when nothing started.
"""
from remnant.commands._operator import add_bus_args, add_channel_args, channel_range, connect, start_channels

NAME = "start"
HELP = "start iterating the selected channels of a node towards their targets"
EPILOG = __doc__.split("\n\n", 1)[1]


def add_arguments(p):
    add_bus_args(p)
    add_channel_args(p)


def run(args) -> int:
    first, count = channel_range(args)
    with connect(args) as c:
        start_channels(c, args.node, first, count)
    return 0
