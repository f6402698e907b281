#!/usr/bin/env python3
"""Generate protocol/remnant.dbc and the C pack/unpack code from ONE description.

This script is the single place where the CAN layout of the remnant protocol is written down.
It builds a cantools database (messages at their node-0 identifiers, CAN FD + BRS, little
endian), writes it as DBC and runs `cantools generate_c_source --no-floating-point-numbers`
on it. Both outputs are committed (MCU users need no Python); tests/python/test_protocol.py
checks that the committed files equal what this script produces.

    python protocol/gen_dbc.py           # rewrite protocol/remnant.dbc and protocol/c/*
    python protocol/gen_dbc.py --check   # exit 1 if a committed file is out of date
"""
from __future__ import annotations

import argparse
import difflib
import re
import subprocess
import sys
import tempfile
from collections import OrderedDict
from pathlib import Path

import cantools
from cantools.database.can import Database, Message, Node, Signal
from cantools.database.can.formats.dbc.dbc_attribute import DbcAttribute
from cantools.database.can.formats.dbc.dbc_attribute_definition import DbcAttributeDefinition
from cantools.database.can.formats.dbc.dbc_specifics import DbcSpecifics
from cantools.database.conversion import BaseConversion

HERE = Path(__file__).resolve().parent
DBC_PATH = HERE / "remnant.dbc"
C_DIR = HERE / "c"
C_NAME = "remnant_can"

PROTOCOL_VERSION = 1
NODE_MASK = 0x00F  # the low 4 bits of every identifier carry the node number (0..15)
SLOTS_TARGETS = 15
SLOTS_SEGMENTS = 15
SLOTS_MEASUREMENTS = 15
SLOTS_STATUS = 7

VOLT = 1.0 / 2048.0  # Q20.11 volts on the wire
NORM = 2.0 ** -20  # Q11.20 normalized full scale

# ----------------------------------------------------------------------------- enumerations
OPCODES = OrderedDict([
    (1, "START"), (2, "STOP"), (3, "ABORT"), (4, "QUERY"), (5, "SELECT_LAW"),
    (6, "SET_PARAM"), (7, "SET_TARGET_ALL"), (8, "CLEAR_FAULT"),
    (64, "SET_TARGETS"),  # CommandAck only: the ack of a SetTargets frame (0x40)
])
LAWS = OrderedDict([(0, "BASELINE"), (1, "NEWTON"), (2, "SECANT"), (3, "SAFE_SECANT")])
CHANNEL_STATES = OrderedDict([
    (0, "IDLE"), (1, "RESET"), (2, "PULSE"), (3, "AWAIT_MEASUREMENT"), (4, "UPDATE"),
    (5, "HOLD"), (6, "FAULT"),
])
STOP_REASONS = OrderedDict([
    (0, "NONE"), (1, "CONVERGED"), (2, "ITERATION_CAP"), (3, "UNREACHABLE"), (4, "FAULT"),
    (5, "STOPPED"),
])
NODE_STATES = OrderedDict([
    (0, "IDLE"),  # no channel iterating, nothing being driven
    (1, "RUNNING"),  # at least one channel iterating
    (2, "ABORTING"),  # ramping every channel to 0 V
    (3, "FAULT"),  # at least one channel faulted, none running
])
# Wire error codes (CommandAck.Result, NodeError.Code): 0 or negative. 1..18 are the core's
# codes (firmware/core/include/remnant/error.h, RM_ERR_*, returned negated) passed through
# unchanged; 32.. are added by the CAN glue (firmware/can).
ERRORS = OrderedDict([
    (0, "OK"),
    (-1, "INVALID_ARGUMENT"),
    (-2, "DIV_ZERO"),
    (-3, "TINY_DENOMINATOR"),
    (-4, "OVERFLOW"),
    (-5, "BLOB_MAGIC"),
    (-6, "BLOB_VERSION"),
    (-7, "BLOB_LEVELS"),
    (-8, "BLOB_LENGTH"),
    (-9, "BLOB_CRC"),
    (-10, "BLOB_MONOTONE"),
    (-11, "BLOB_A_MAX"),
    (-12, "BLOB_FORMAT"),
    (-13, "BLOB_ALIGNMENT"),
    (-14, "BAD_CHANNEL"),
    (-15, "BAD_OPCODE"),
    (-16, "BAD_LAW"),
    (-17, "BAD_PARAM"),
    (-18, "STATE"),
    (-32, "BAD_LENGTH"),
    (-33, "BAD_COUNT"),
    (-34, "TX_OVERFLOW"),
    (-35, "UNEXPECTED_MEASUREMENT"),
    (-36, "SENSOR_LOST"),
    (-37, "MEASUREMENT_TIMEOUT"),
])

NODE_RULE = ("Listed at its node-0 identifier: ID = base + node, the low 4 bits carry the node "
             "(0..15); receivers mask them off.")


# ----------------------------------------------------------------------------- helpers
def sig(name, start, length, *, signed=False, scale=1, unit=None, minimum=None, maximum=None,
        choices=None, comment=None, receivers=None):
    """A little-endian signal; minimum/maximum default to the full raw range (scaled)."""
    if minimum is None:
        minimum = (-(1 << (length - 1)) if signed else 0) * scale
    if maximum is None:
        maximum = (((1 << (length - 1)) - 1) if signed else ((1 << length) - 1)) * scale
    return Signal(
        name=name, start=start, length=length, byte_order="little_endian", is_signed=signed,
        conversion=BaseConversion.factory(scale=scale, offset=0, choices=choices),
        minimum=minimum, maximum=maximum, unit=unit, comment=comment, receivers=receivers or [],
    )


def channel(name, start, receivers):
    return sig(name, start, 10, maximum=1023, receivers=receivers,
               comment="Channel number local to the node (0..1023).")


def volts(name, start, receivers, comment):
    return sig(name, start, 21, signed=True, scale=VOLT, unit="V", receivers=receivers,
               comment=comment + " Q20.11 volts on the wire: raw x 1/2048 V, i21.")


def norm(name, start, receivers, comment):
    return sig(name, start, 22, signed=True, scale=NORM, unit="FS", receivers=receivers,
               comment=comment + " Q11.20 normalized full scale: raw x 2^-20, i22, [-2, 2).")


BRS_DEF = DbcAttributeDefinition(name="CANFD_BRS", default_value="1", kind="BO_",
                                 type_name="ENUM", choices=["0", "1"])
BUS_TYPE_DEF = DbcAttributeDefinition(name="BusType", default_value="", type_name="STRING")
DB_NAME_DEF = DbcAttributeDefinition(name="DBName", default_value="", type_name="STRING")
PROTO_VER_DEF = DbcAttributeDefinition(name="ProtocolVersion", default_value=0, type_name="INT",
                                       minimum=0, maximum=255)


def msg(frame_id, name, length, signals, senders, comment, cycle_time=None):
    attrs = OrderedDict(CANFD_BRS=DbcAttribute(value="1", definition=BRS_DEF))
    return Message(
        frame_id=frame_id, name=name, length=length, signals=signals, senders=senders,
        comment=f"{comment} {NODE_RULE}", is_fd=True, cycle_time=cycle_time,
        dbc_specifics=DbcSpecifics(attributes=attrs), strict=True,
    )


# ----------------------------------------------------------------------------- messages
def node_command():
    r = ["NODE"]
    return msg(0x020, "NodeCommand", 12, [
        sig("Opcode", 0, 8, choices=OPCODES, receivers=r,
            comment="What to do. 64 (SET_TARGETS) is reserved here (only used in CommandAck); "
                    "0 and unknown values are rejected with BAD_OPCODE."),
        sig("Seq", 8, 8, receivers=r,
            comment="Sequence number chosen by the host; echoed in the CommandAck."),
        sig("ChannelFirst", 16, 16, maximum=1023, receivers=r,
            comment="First channel addressed (local to the node)."),
        sig("ChannelCount", 32, 16, maximum=1024, receivers=r,
            comment="Number of channels from ChannelFirst; 0 = every channel of the node."),
        sig("Law", 48, 8, maximum=3, choices=LAWS, receivers=r,
            comment="Update law for SELECT_LAW (ignored by other opcodes)."),
        sig("ParamId", 56, 8, receivers=r,
            comment="Parameter for SET_PARAM (see protocol/README.md)."),
        sig("Value", 64, 32, signed=True, receivers=r,
            comment="SET_PARAM: the parameter value in its documented format; "
                    "SET_TARGET_ALL: the target, Q11.20 normalized (raw x 2^-20)."),
    ], ["HOST"], "Operator command to a node; answered by exactly one CommandAck.")


def command_ack():
    r = ["HOST"]
    return msg(0x030, "CommandAck", 8, [
        sig("Seq", 0, 8, receivers=r, comment="Seq of the NodeCommand/SetTargets answered."),
        sig("Opcode", 8, 8, choices=OPCODES, receivers=r,
            comment="Opcode answered; 64 (SET_TARGETS) for a SetTargets frame."),
        sig("Result", 16, 16, signed=True, choices=ERRORS, receivers=r,
            comment="0 = accepted, otherwise a negative error code."),
        sig("Detail", 32, 32, receivers=r,
            comment="Accepted: number of channels affected. Rejected: the offending channel, "
                    "count or value (raw) where one exists, else 0."),
    ], ["NODE"], "Answer to one NodeCommand or SetTargets frame.")


def set_targets():
    r = ["NODE"]
    sigs = [
        sig("Seq", 0, 8, receivers=r, comment="Sequence number; echoed in the CommandAck."),
        sig("Count", 8, 8, minimum=1, maximum=SLOTS_TARGETS, receivers=r,
            comment="Number of used slots (1..15), slots 0..Count-1."),
    ]
    for k in range(SLOTS_TARGETS):
        base = 16 + 32 * k
        sigs.append(channel(f"Tgt{k}_Channel", base, r))
        sigs.append(norm(f"Tgt{k}_Target", base + 10, r, "Target remnant."))
    return msg(0x040, "SetTargets", 64, sigs, ["HOST"],
               "Per-channel targets; answered by one CommandAck (opcode 64).")


def drive_segments():
    r = ["PLANT"]
    sigs = [
        sig("Count", 0, 8, minimum=1, maximum=SLOTS_SEGMENTS, receivers=r,
            comment="Number of used segments (1..15), slots 0..Count-1."),
        sig("Seq", 8, 8, receivers=r,
            comment="Running frame counter of the node (wraps); Measurements answering this "
                    "frame carry the same Seq."),
        sig("Slew", 16, 16, minimum=1, unit="V/ms", receivers=r,
            comment="Ramp rate shared by every segment of the frame, integer V/ms."),
    ]
    for k in range(SLOTS_SEGMENTS):
        base = 32 + 32 * k
        sigs.append(channel(f"Seg{k}_Channel", base, r))
        sigs.append(sig(f"Seg{k}_Measure", base + 10, 1, receivers=r,
                        comment="1 = measure the remnant once this segment has been applied."))
        sigs.append(volts(f"Seg{k}_Voltage", base + 11, r,
                          "Voltage to ramp the channel to, at Slew."))
    return msg(0x100, "DriveSegments", 64, sigs, ["NODE"],
               "Drive ramps for the amplifiers/plant, in order per channel.")


def measurements():
    r = ["NODE"]
    sigs = [
        sig("Count", 0, 8, minimum=1, maximum=SLOTS_MEASUREMENTS, receivers=r,
            comment="Number of used slots (1..15), slots 0..Count-1."),
        sig("Seq", 8, 8, receivers=r,
            comment="Seq of the DriveSegments frame whose measure=1 segments are answered."),
    ]
    for k in range(SLOTS_MEASUREMENTS):
        base = 16 + 32 * k
        sigs.append(channel(f"Meas{k}_Channel", base, r))
        sigs.append(norm(f"Meas{k}_Remnant", base + 10, r,
                         "Measured remnant; raw -2^21 (-2.0 FS) = sensor lost."))
    return msg(0x110, "Measurements", 64, sigs, ["PLANT"],
               "Remnant measurements requested by measure=1 drive segments.")


def channel_status():
    r = ["HOST"]
    sigs = [sig("Count", 0, 8, minimum=1, maximum=SLOTS_STATUS, receivers=r,
                comment="Number of used slots (1..7), slots 0..Count-1.")]
    for k in range(SLOTS_STATUS):
        base = 8 + 72 * k  # 9-byte slots: 69 bits used, 3 reserved (0)
        p = f"Ch{k}_"
        sigs += [
            channel(p + "Channel", base, r),
            sig(p + "State", base + 10, 3, maximum=6, choices=CHANNEL_STATES, receivers=r,
                comment="Channel state machine state."),
            sig(p + "StopReason", base + 13, 3, maximum=5, choices=STOP_REASONS, receivers=r,
                comment="Why the channel stopped iterating (NONE while running)."),
            sig(p + "Law", base + 16, 2, choices=LAWS, receivers=r, comment="Update law."),
            sig(p + "Iteration", base + 18, 8, receivers=r,
                comment="Iterations done since START (saturates at 255)."),
            volts(p + "Amplitude", base + 26, r, "Current pulse amplitude A_k."),
            norm(p + "Error", base + 47, r, "Last error e_k = y_k - target."),
        ]
    return msg(0x200, "ChannelStatus", 64, sigs, ["NODE"],
               "Channel states; sent when a channel changes and for QUERY.")


def node_error():
    r = ["HOST"]
    return msg(0x300, "NodeError", 8, [
        sig("Code", 0, 16, signed=True, choices=ERRORS, receivers=r,
            comment="Negative error code."),
        sig("Channel", 16, 16, receivers=r,
            comment="Channel concerned, 0xFFFF = the node / none."),
        sig("Detail", 32, 32, receivers=r,
            comment="Extra information: the identifier of the frame at fault for frame "
                    "errors, the number of frames dropped for TX_OVERFLOW, else 0."),
    ], ["NODE"], "Asynchronous error report (malformed frame received, fault, overflow).")


def heartbeat():
    r = ["HOST", "PLANT"]
    return msg(0x700, "Heartbeat", 16, [
        sig("State", 0, 8, maximum=3, choices=NODE_STATES, receivers=r, comment="Node state."),
        sig("ProtocolVersion", 8, 8, receivers=r,
            comment=f"Version of this protocol ({PROTOCOL_VERSION})."),
        sig("Channels", 16, 16, maximum=1024, receivers=r,
            comment="Number of channels of the node."),
        sig("UptimeMs", 32, 32, unit="ms", receivers=r,
            comment="Milliseconds since the node started (wraps)."),
        sig("Holding", 64, 16, receivers=r, comment="Channels in HOLD."),
        sig("Active", 80, 16, receivers=r,
            comment="Channels iterating (RESET, PULSE, AWAIT_MEASUREMENT, UPDATE)."),
        sig("Faulted", 96, 16, receivers=r, comment="Channels in FAULT."),
        sig("FramesDropped", 112, 16, receivers=r,
            comment="Frames the node could not send or had to discard (saturates)."),
    ], ["NODE"], "Node liveness and summary, every 100 ms.", cycle_time=100)


def build_database() -> Database:
    db_attrs = OrderedDict(
        BusType=DbcAttribute(value="CAN FD", definition=BUS_TYPE_DEF),
        DBName=DbcAttribute(value="remnant", definition=DB_NAME_DEF),
        ProtocolVersion=DbcAttribute(value=PROTOCOL_VERSION, definition=PROTO_VER_DEF),
    )
    defs = OrderedDict(BusType=BUS_TYPE_DEF, DBName=DB_NAME_DEF, ProtocolVersion=PROTO_VER_DEF,
                       CANFD_BRS=BRS_DEF)
    nodes = [
        Node("HOST", comment="Operator tools (remnant CLI)."),
        Node("NODE", comment="A remnant controller node (firmware), node number 0..15."),
        Node("PLANT", comment="Amplifiers + remnant sensor (or the plant simulator)."),
    ]
    messages = [node_command(), command_ack(), set_targets(), drive_segments(),
                measurements(), channel_status(), node_error(), heartbeat()]
    return Database(messages=messages, nodes=nodes, version=str(PROTOCOL_VERSION),
                    dbc_specifics=DbcSpecifics(attributes=db_attrs, attribute_definitions=defs),
                    strict=True)


# ----------------------------------------------------------------------------- outputs
def render_dbc() -> str:
    text = build_database().as_dbc_string().replace("\r\n", "\n")
    return text.rstrip("\n") + "\n"


def render_c(dbc_text: str) -> dict[str, str]:
    """Run cantools' C generator on dbc_text; returns {file name: content}, made deterministic
    (the generator stamps a date into the header comment)."""
    with tempfile.TemporaryDirectory() as tmp:
        dbc = Path(tmp) / "remnant.dbc"
        dbc.write_text(dbc_text)
        subprocess.run([sys.executable, "-m", "cantools", "generate_c_source",
                        "--no-floating-point-numbers", "--database-name", C_NAME,
                        "-o", tmp, str(dbc)], check=True, stdout=subprocess.DEVNULL)
        out = {}
        for name in (f"{C_NAME}.h", f"{C_NAME}.c"):
            text = (Path(tmp) / name).read_text()
            text = re.sub(r"(file was generated by cantools version \S+).*",
                          r"\1 from protocol/remnant.dbc by protocol/gen_dbc.py.", text)
            out[name] = text
        return out


def outputs() -> dict[Path, str]:
    dbc_text = render_dbc()
    result = {DBC_PATH: dbc_text}
    for name, text in render_c(dbc_text).items():
        result[C_DIR / name] = text
    return result


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true",
                    help="do not write; exit 1 if a committed file differs")
    args = ap.parse_args(argv)
    stale = 0
    for path, text in outputs().items():
        old = path.read_text() if path.exists() else ""
        if old == text:
            continue
        if args.check:
            stale += 1
            rel = path.relative_to(HERE.parent)
            sys.stdout.writelines(difflib.unified_diff(
                old.splitlines(True), text.splitlines(True), f"{rel} (committed)",
                f"{rel} (generated)", n=1))
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
            print(f"wrote {path.relative_to(HERE.parent)}")
    if stale:
        print(f"{stale} file(s) out of date: run python protocol/gen_dbc.py", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
