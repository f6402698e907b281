"""``remnant dbc``: the protocol's DBC with the identifiers of one node.

The committed DBC lists every message at its node-0 identifier (ID = base + node); tools that
cannot mask the node bits off (cantools decode/monitor without ``frame_id_mask``, SavvyCAN,
Wireshark) decode a node-N capture with the DBC this writes:

    remnant dbc --node 5 -o remnant-node5.dbc
    candump -L vcan0 | cantools decode remnant-node5.dbc
"""
from __future__ import annotations

import sys

from remnant.argtypes import output_file
from remnant.cli import CliFailure
from remnant.commands._operator import check_node
from remnant.commands._types import node_number

NAME = "dbc"
HELP = "write the protocol's DBC with node N's identifiers (decode a node's capture without a mask)"


def add_arguments(p):
    p.add_argument("--node", type=node_number, required=True, help="node number whose identifiers to use")
    p.add_argument("-o", "--output", type=output_file, default="-", help="output file (default - = stdout)")


def node_dbc(node: int) -> str:
    """The DBC text with every message at ``base + node``."""
    import cantools

    from remnant.can.dbc import dbc_path

    check_node(node)
    db = cantools.database.load_file(str(dbc_path()), database_format="dbc", strict=True)
    for m in db.messages:
        m.frame_id += node
        if m.comment and node:  # the generator's note on where a message is listed
            m.comment = m.comment.replace("Listed at its node-0 identifier",
                                          f"Listed at node {node}'s identifier (base + {node})")
    return db.as_dbc_string()


def run(args):
    text = node_dbc(args.node)
    if args.output == "-":
        sys.stdout.write(text)
        return 0
    try:
        with open(args.output, "w") as f:
            f.write(text)
    except OSError as exc:
        raise CliFailure(f"cannot write {args.output}: {exc.strerror or exc}") from None
    print(f"{args.output}: the DBC with node {args.node}'s identifiers")
    return 0
