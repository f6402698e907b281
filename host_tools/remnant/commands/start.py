"""``remnant start``: START remnant control on a node's channels (acked).

IDLE and HOLD channels start iterating towards their targets; FAULT channels do not start (the
node refuses START on a range holding them; the command says how many and why; ``remnant clear``
clears them) and channels already iterating go on. A channel whose target is 0 FS is warned
about (a node that never got a target drives every channel to remnant 0). Exit 1 when nothing
started.
"""
from remnant.commands._operator import node_command, start_channels

NAME = "start"
HELP = "start iterating the selected channels of a node towards their targets"
EPILOG = __doc__.split("\n\n", 1)[1]



def start(c, args, first: int, count: int) -> int:
    start_channels(c, args.node, first, count)  # raises (exit 1) when nothing started
    return 0


add_arguments, run = node_command(start)
