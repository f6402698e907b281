"""``remnant node ARGS...``: runs the firmware node ``remnant-node`` with ARGS (exec: the same
process, so signals, output and the exit status are the node's own: 0 on a clean stop, 1 on a
runtime error, 2 on bad options). ``remnant node --help`` is the node's help.

The binary: $REMNANT_NODE, else build/firmware/port/linux/remnant-node (the current directory's,
then the source tree's), else ``remnant-node`` on PATH (scripts/setup links it into .venv/bin).
"""
import argparse
import os

NAME = "node"
HELP = "run the firmware node remnant-node with the given arguments (its --help lists them)"


def add_arguments(p):
    p.add_argument("args", nargs=argparse.REMAINDER, help="arguments of remnant-node")


def exec_node(argv: list[str]) -> None:
    """Replace this process with remnant-node ``argv`` (CliFailure when there is no binary)."""
    from remnant.demo import find_node_binary

    binary = str(find_node_binary(None))
    os.execv(binary, [binary, *argv])


def run(args) -> int:
    exec_node(list(args.args))
    return 1  # not reached: exec replaced the process
