"""Shared arguments and connection of the operator commands (set, start, stop, abort, clear,
status, shape): ``--bus``, ``--node``, ``--timeout`` and channel selection; :func:`channel_command`
is the whole of a one-NodeCommand command (stop); :func:`channel_view` is what the node says of
its channels (QUERY plus the read-only channel parameters ``target``, ``v_now`` and
``fault_cause`` by GET_PARAM, where the node has them); the argparse types are in
:mod:`remnant.commands._types`."""
from __future__ import annotations

import argparse
import os
from contextlib import contextmanager

from remnant.argtypes import interface_name, seconds
from remnant.cli import CliError
from remnant.commands._types import channel_number, channel_span, node_number
from remnant import wire
from remnant.wire import MAX_NODES, ChannelState, Error, Law, Opcode, StopReason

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
    from remnant.can.codec import add_ids_argument

    add_ids_argument(p)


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
    proto = protocol(args.ids)
    filters = operator_filters(proto, nodes)
    if args.interface == "socketcan":
        bus = open_bus(args.bus, can_filters=filters)
    else:
        bus = can.Bus(interface=args.interface, channel=args.bus, can_filters=filters)
    try:
        yield NodeClient(bus, channel_name=args.bus, proto=proto, timeout=args.timeout)
    finally:
        bus.shutdown()


def node_command(act):
    """``(add_arguments, run)`` of a command on the selected channels of one node: ``run`` opens
    the bus and returns ``act(client, args, first, count)`` (count 0 = all; None = 0)."""

    def add_arguments(p: argparse.ArgumentParser) -> None:
        add_bus_args(p)
        add_channel_args(p)

    def run(args) -> int:
        first, count = channel_range(args)
        with connect(args) as c:
            return act(c, args, first, count) or 0

    return add_arguments, run


def channel_command(opcode: str):
    """``(add_arguments, run)`` of a command that sends the NodeCommand ``opcode`` to the selected
    channels of a node and prints the ack (``node N: OPCODE accepted (K channels)``)."""

    def act(c, args, first: int, count: int) -> int:
        ack = c.command(args.node, opcode, channel_first=first, channel_count=count)
        print(f"node {args.node}: {opcode} accepted ({ack.detail} channels)")
        return 0

    return node_command(act)


# ------------------------------------------------------------------ what the node says
#: the read-only channel parameters the view reads by GET_PARAM (when the wire has them)
VIEW_PARAMS = ("target", "v_now", "fault_cause")
GET_WINDOW = 24  # GET_PARAM requests in flight at once: the node acks each, its ack queue holds 32


def enum_name(enum, value) -> str:
    """``value``'s name in ``enum`` (``"?<value>"`` for a value the wire does not know)."""
    try:
        return enum(int(value)).name
    except ValueError:
        return f"?{value}"


def read_channel_param(c, node: int, name: str, channels) -> dict[int, int] | None:
    """Raw GET_PARAM values of channel parameter ``name`` for ``channels``, ``GET_WINDOW`` requests
    in flight; None when the wire has no such parameter or the node refuses it (BAD_PARAM /
    BAD_OPCODE: a node built before it)."""
    import time

    from remnant.can.client import NoAnswer, Rejected

    p = wire.PARAMS.get(name)
    if p is None:
        return None
    todo = list(channels)
    out: dict[int, int] = {}
    pending: dict[int, int] = {}  # seq -> channel
    while todo or pending:
        while todo and len(pending) < GET_WINDOW:
            ch = todo.pop(0)
            seq = c._next_seq()
            c.send("NodeCommand", node, {"Opcode": int(Opcode.GET_PARAM), "Seq": seq,
                                         "ChannelFirst": ch, "ChannelCount": 1, "Law": 0,
                                         "ParamId": p.id, "Value": 0}, scaling=False)
            pending[seq] = ch
        got = False
        for d in c.frames(time.monotonic() + c.timeout, {"CommandAck"}):
            s = d.signals
            if d.node != node or s["Opcode"] != Opcode.GET_PARAM or s["Seq"] not in pending:
                continue
            ch = pending.pop(s["Seq"])
            if s["Result"] in (Error.BAD_PARAM, Error.BAD_OPCODE):
                return None
            if s["Result"] < 0:
                raise Rejected(f"node {node} rejected GET_PARAM {name} of channel {ch}: "
                               f"{enum_name(Error, s['Result'])}", s["Result"], s["Detail"])
            out[ch] = s["Detail"]
            got = True
            break
        if not got:
            raise NoAnswer(f"no answer from node {node} on {c.name} within {c.timeout:g} s "
                           f"(GET_PARAM {name})")
    return out


def channel_view(c, node: int, first: int = 0, count: int = 0, *, extras=VIEW_PARAMS) -> tuple[list[dict], list[str]]:
    """Every addressed channel as the node reports it, and notes on what it could not say.

    A row: node, channel, state / stop_reason / law (names), iteration, a_last_v (the last pulse
    amplitude, V), error (e = y - target, FS), and, where the node has the parameter: target (FS),
    achieved (target + e, FS; None before the first measurement), v_now (the voltage applied
    now, V), fault_cause (an Error name; ``OK`` when the channel is not faulted). A parameter
    the node lacks is None in every row, with one note."""
    rows = []
    for r in c.query(node, first, count, timeout=max(c.timeout, 0.5)):
        rows.append({"node": node, "channel": r["channel"],
                     "state": enum_name(ChannelState, r["state"]),
                     "stop_reason": enum_name(StopReason, r["stop_reason"]),
                     "law": enum_name(Law, r["law"]), "iteration": r["iteration"],
                     "a_last_v": r["amplitude"], "a_last_frac": r["amplitude_frac"], "error": r["error"],
                     "target": None, "achieved": None, "v_now": None, "fault_cause": None})
    notes = []
    for name in extras:
        # fault_cause is 0 (OK) outside FAULT: only the faulted channels are asked
        chans = [r["channel"] for r in rows if name != "fault_cause" or r["state"] == "FAULT"]
        raw = read_channel_param(c, node, name, chans) if chans else {}
        if raw is None:
            notes.append(f"node {node} has no channel parameter {name!r} (firmware before it): "
                         f"{name} not shown")
            continue
        p = wire.PARAMS[name]
        for r in rows:
            v = raw.get(r["channel"], 0)
            if name == "fault_cause":
                r[name] = enum_name(Error, v)
            else:
                r[name] = p.to_physical(v)
    for r in rows:
        # e is exactly 0 before the first measurement: nothing achieved to show yet (a HOLD
        # channel with e = 0 did measure its target)
        if r["target"] is not None and (r["error"] != 0.0 or r["state"] == "HOLD"):
            r["achieved"] = r["target"] + r["error"]
    return rows, notes


def causes_text(c, node: int, faulted: list[int]) -> str:
    """``MEASUREMENT_TIMEOUT 250, SENSOR_LOST 6`` for the ``faulted`` channels (empty when the
    node has no ``fault_cause`` parameter)."""
    from collections import Counter

    raw = read_channel_param(c, node, "fault_cause", faulted) if faulted else None
    if not raw:
        return ""
    return ", ".join(f"{k} {v}" for k, v in Counter(enum_name(Error, x) for x in raw.values()).most_common())


def start_channels(c, node: int, first: int = 0, count: int = 0, say=print) -> int:
    """START the selected channels, saying first what it will do: faulted channels are not
    started (counted, with their causes), IDLE/HOLD ones are, iterating ones go on; a warning for
    channels whose target is 0 FS (no target written since the node started: START would drive
    them to 0). Returns how many started; CliFailure (exit 1) when that is none."""
    from remnant.can.client import Rejected
    from remnant.cli import CliFailure

    rows, _ = channel_view(c, node, first, count, extras=())
    startable = [r["channel"] for r in rows if r["state"] in ("IDLE", "HOLD")]
    faulted = [r["channel"] for r in rows if r["state"] == "FAULT"]
    going = len(rows) - len(startable) - len(faulted)
    targets = read_channel_param(c, node, "target", startable) if startable else {}
    if targets is None:
        say(f"node {node}: warning: cannot check the targets (the node has no 'target' "
            "parameter); a channel never given one is driven to 0 FS")
    else:
        zero = sorted(ch for ch, raw in targets.items() if raw == 0)
        if zero:
            say(f"node {node}: warning: {len(zero)} channel(s) have target 0 FS (never set? "
                f"e.g. {', '.join(map(str, zero[:8]))}): START drives them to remnant 0")
    why = ""
    if faulted:
        causes = causes_text(c, node, faulted)
        why = (f"{len(faulted)} faulted not started{f' ({causes})' if causes else ''}: "
               "`remnant clear` first")
    try:
        ack = c.command(node, "START", channel_first=first, channel_count=count)
    except Rejected as exc:
        if exc.result == getattr(Error, "CHANNELS_FAULTED", None):  # a node that refuses it whole
            raise CliFailure(f"node {node}: START refused, nothing started: {why or exc}; "
                             "or start only the others (--channel / --channels)") from None
        raise CliFailure(f"{exc}{f'; {why}' if why else ''}") from None
    parts = [f"{len(startable)} started"] + ([why] if why else []) + \
        ([f"{going} already iterating"] if going else [])
    if not startable:
        raise CliFailure(f"node {node}: START started nothing: {'; '.join(parts[1:]) or 'no channel'}")
    say(f"node {node}: START accepted ({ack.detail} channels): {'; '.join(parts)}")
    return len(startable)


def hold_target_note(c, node: int) -> str:
    """What a target just written does to the node's HOLD channels (node parameter
    ``hold_needs_start``; a node without it moves them at once)."""
    from remnant.can.client import Rejected

    try:
        wait = c.get_param_raw(node, "hold_needs_start") if "hold_needs_start" in wire.PARAMS else None
    except Rejected:
        wait = None
    if wait:
        return f"node {node}: HOLD channels keep their shape until START (hold_needs_start 1)"
    return (f"node {node}: note: HOLD channels move to a new target at once, without START "
            f"({'hold_needs_start 0' if wait == 0 else 'this node has no hold_needs_start'})")
