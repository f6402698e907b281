#!/usr/bin/env python3
"""Writes the seed corpora of the fuzz targets into tests/fuzz/corpus/<target>/ (committed;
rerun after a change of the harness input formats or of the wire contract):

  glue/   inputs of fuzz_glue.c (a 7-byte node configuration, then records: op, dt, payload)
  table/  inputs of fuzz_table.c (mode byte, then a blob or a structured description)
  host/   frames for host_frames.py (2-byte little-endian identifier, then the data)

Numbers come from remnant.wire (the schema's), blobs from remnant.table_blob: the seeds are
valid frames and blobs, the fuzzers mutate them. Run with the project's venv:
    .venv/bin/python tests/fuzz/make_corpus.py
"""
from __future__ import annotations

import struct
import sys
from pathlib import Path

import numpy as np

from remnant import table_blob, wire
from remnant.can.codec import protocol

HERE = Path(__file__).resolve().parent
NODE = 3

# fuzz_glue record ops (fuzz_glue.c)
OP_COMMAND, OP_TARGETS, OP_MEAS, OP_PLANT, OP_RAW, OP_SHUTDOWN, OP_PAUSE, OP_AUTO, OP_SECURED_COMMAND, OP_SECURED_TARGETS = range(10)


def config(node=NODE, channels=8, n_amp=2, slew=400, a_max_v=400, wrap=False, key=False) -> bytes:
    return bytes([node | (0x80 if wrap else 0) | (0x40 if key else 0), channels - 1, n_amp - 1]) + struct.pack(
        "<HH", slew, a_max_v - 1)


def rec(op: int, payload: bytes = b"", dt: int = 8) -> bytes:
    return bytes([op, dt]) + payload


def fast(name):
    return protocol().fast(name)


def command(opcode, seq, first=0, count=0, law=0, param=0, value=0) -> bytes:
    return rec(OP_COMMAND, fast("NodeCommand").pack(
        {"Opcode": int(opcode), "Seq": seq, "ChannelFirst": first, "ChannelCount": count,
         "Law": int(law), "ParamId": int(param), "Value": value}))


def targets(seq, pairs) -> bytes:
    data = fast("SetTargets").pack({"Seq": seq, "Count": len(pairs)}, [(c, t) for c, t in pairs])
    return rec(OP_TARGETS, data)


def pause(us: int) -> bytes:
    return rec(OP_PAUSE, struct.pack("<H", min(0xFFFF, us // 1024)))


def glue_seeds() -> dict[str, bytes]:
    O, P = wire.Opcode, wire.ParamId
    fs = 1 << 20
    run = (config() + rec(OP_AUTO) + targets(1, [(c, int(0.1 * fs * (c - 3))) for c in range(8)])
           + command(O.START, 2) + pause(50_000) + pause(200_000) + command(O.QUERY, 3)
           + pause(500_000) + rec(OP_SHUTDOWN) + pause(100_000))
    start_after_shutdown = (config(channels=2, n_amp=1) + command(O.SET_TARGET_ALL, 1, value=fs // 5)
                            + command(O.START, 2) + pause(3_000) + rec(OP_SHUTDOWN) + pause(20_000)
                            + command(O.START, 3) + pause(20_000))
    params = (config(channels=4, n_amp=4, slew=100, a_max_v=1200, wrap=True)
              + command(O.SET_PARAM, 1, param=P.SLEW, value=65535)
              + command(O.SET_PARAM, 2, param=P.SETTLE_US, value=100)
              + command(O.SET_PARAM, 3, first=1, count=2, param=P.MAX_ITER, value=3)
              + command(O.GET_PARAM, 4, param=P.A_MAX) + command(O.SELECT_LAW, 5, law=wire.Law.NEWTON)
              + command(O.START, 6) + rec(OP_AUTO) + pause(30_000) + command(O.STOP, 7)
              + pause(30_000) + command(O.ABORT, 8) + command(O.CLEAR_FAULT, 9) + pause(5_000))
    meas = fast("Measurements").pack({"Count": 2, "Seq": 0},
                                     [(0, 1000), (1, wire.REMNANT_SENSOR_LOST)])
    plant = (config(channels=2, n_amp=2) + command(O.START, 1) + pause(5_000) + pause(5_000)
             + rec(OP_PLANT, b"\x00\x10\x00" * 2) + pause(5_000) + rec(OP_MEAS, meas)
             + rec(OP_PLANT, b"\x00\x00\x20" * 2) + pause(2_000_000))
    malformed = (config(node=0, channels=1, n_amp=1, slew=1, a_max_v=1)
                 + rec(OP_RAW, struct.pack("<HB", 0x020, 3) + b"\x01\x07\x00")
                 + rec(OP_RAW, struct.pack("<HB", 0x040, 0)) + rec(OP_RAW, struct.pack("<HB", 0x110, 8) + bytes(8))
                 + rec(OP_RAW, struct.pack("<HB", 0x021, 12) + bytes(12))
                 + command(0, 1) + command(64, 2) + command(O.START, 3, first=1, count=1)
                 + targets(4, [(5, 0)]) + rec(OP_SHUTDOWN))
    # a node with the harness key: plain START refused, signed targets and START (the harness
    # signs records with sign byte 1), an unsigned forgery, then the run
    sec_targets = fast("SecuredTargets").pack({"Seq": 2, "Count": 4}, [(c, int(0.1 * fs * c)) for c in range(4)])
    sec_start = fast("SecuredCommand").pack({"Opcode": int(O.START), "Seq": 3})
    secured = (config(channels=4, n_amp=2, key=True) + rec(OP_AUTO) + command(O.START, 1)
               + rec(OP_SECURED_TARGETS, b"\x01" + sec_targets) + rec(OP_SECURED_COMMAND, b"\x01" + sec_start)
               + rec(OP_SECURED_COMMAND, b"\x00" + sec_start) + pause(200_000) + command(O.QUERY, 4)
               + rec(OP_SHUTDOWN) + pause(100_000))
    return {"run_auto_plant": run, "start_after_shutdown": start_after_shutdown, "params": params,
            "plant_manual": plant, "malformed": malformed, "secured": secured}


def table_seeds() -> dict[str, bytes]:
    n = table_blob.LEVELS
    uniform = table_blob.build_blob(np.ones((n, n)), 400.0)
    ramp = np.tril(np.arange(1, n * n + 1, dtype=float).reshape(n, n))
    skewed = table_blob.build_blob(ramp, 1500.0, gain=0.8, offset=0.05)
    structured = (bytes([2]) + struct.pack("<iii", 400 << 11, 1 << 16, 0) + bytes([2])
                  + struct.pack("<HI", 10, 0) + struct.pack("<HI", 2000, 12345) + bytes(64))
    return {"uniform_raw": bytes([0]) + uniform, "skewed_crcfix": bytes([1]) + skewed,
            "misaligned": bytes([0x80]) + uniform, "structured": structured,
            "short_header": bytes([1]) + uniform[:64]}


def host_seeds() -> dict[str, bytes]:
    p = protocol()
    out = {}
    for m in p.db.messages:
        lay = p.fast(m.name)
        hdr = {f.name: 1 for f in lay.header if f.name in ("Count", "Seq")}
        slots = [tuple(1 for _ in lay.slot_fields)] * (1 if lay.n_slots else 0)
        data = lay.pack(hdr, slots)
        out[m.name] = struct.pack("<H", m.frame_id + NODE) + data
    return out


def main() -> int:
    for target, seeds in (("glue", glue_seeds()), ("table", table_seeds()), ("host", host_seeds())):
        d = HERE / "corpus" / target
        d.mkdir(parents=True, exist_ok=True)
        for name, data in seeds.items():
            (d / name).write_bytes(data)
        print(f"{target}: {len(seeds)} seeds in {d.relative_to(HERE.parent.parent)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
