"""Shared arguments and connection of the operator commands (set, start, stop, abort, status,
shape): ``--bus``, ``--node``, ``--timeout`` and channel selection; :func:`channel_command` is
the whole of the one-NodeCommand commands (start, stop, abort); the argparse types are in
:mod:`remnant.commands._types`."""
from __future__ import annotations

import argparse
import os
from contextlib import contextmanager

from remnant.argtypes import interface_name, seconds
from remnant.cli import CliError
from remnant.commands._types import channel_number, channel_span, node_number
from remnant.wire import MAX_NODES, Law

#: CLI names of the laws: the schema's, lower case (``safe_secant``, also ``safe-secant``).
LAWS = {**{law.name.lower(): law for law in Law}, **{law.name.lower().replace("_", "-"): law for law in Law}}


def add_bus_args(p: argparse.ArgumentParser, *, node: bool = True) -> None:
    p.add_argument("--bus", type=interface_name, default=os.environ.get("REMNANT_BUS", "vcan0"),
                   help="CAN FD interface (default $REMNANT_BUS or vcan0)")
    if node:
        p.add_argument("--node", type=node_number, default=0,
                       help=f"node number 0..{MAX_NODES - 1} (default 0)")
    p.add_argument("--timeout", type=seconds, default=0.5,
                   help="seconds to wait for the node's answer (default 0.5)")
    p.add_argument("--interface", default="socketcan", help=argparse.SUPPRESS)


def add_channel_args(p: argparse.ArgumentParser, *, required: bool = False) -> None:
    g = p.add_mutually_exclusive_group(required=required)
    g.add_argument("--channel", type=channel_number, help="one channel (local to the node)")
    g.add_argument("--channels", type=channel_span, help="range FIRST-LAST (inclusive), e.g. 0-15")
    g.add_argument("--all", action="store_true", help="every channel of the node (default)")


def channel_range(args) -> tuple[int, int]:
    """(first, count) of the selected channels; count 0 = all."""
    if getattr(args, "channel", None) is not None:
        return args.channel, 1
    if getattr(args, "channels", None):
        return args.channels
    return 0, 0


def check_node(node: int) -> None:
    if not 0 <= node < MAX_NODES:
        raise CliError(f"node {node} out of range 0..{MAX_NODES - 1}")


@contextmanager
def connect(args, nodes=None):
    """A :class:`~remnant.can.client.NodeClient` on ``args.bus`` listening to ``nodes``."""
    import can

    from remnant.can.bus import open_bus
    from remnant.can.client import NodeClient, operator_filters
    from remnant.can.codec import protocol

    nodes = [args.node] if nodes is None else list(nodes)
    for n in nodes:
        check_node(n)
    proto = protocol()
    filters = operator_filters(proto, nodes)
    if args.interface == "socketcan":
        bus = open_bus(args.bus, can_filters=filters)
    else:
        bus = can.Bus(interface=args.interface, channel=args.bus, can_filters=filters)
    try:
        yield NodeClient(bus, channel_name=args.bus, proto=proto, timeout=args.timeout)
    finally:
        bus.shutdown()


def channel_command(opcode: str):
    """``(add_arguments, run)`` of a command that sends the NodeCommand ``opcode`` to the selected
    channels of a node and prints the ack (``node N: OPCODE accepted (K channels)``)."""

    def add_arguments(p: argparse.ArgumentParser) -> None:
        add_bus_args(p)
        add_channel_args(p)

    def run(args) -> int:
        first, count = channel_range(args)
        with connect(args) as c:
            ack = c.command(args.node, opcode, channel_first=first, channel_count=count)
        print(f"node {args.node}: {opcode} accepted ({ack.detail} channels)")
        return 0

    return add_arguments, run
