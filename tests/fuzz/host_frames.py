#!/usr/bin/env python3
"""Fuzz the host's frame decoders (remnant.can.codec): Protocol.decode and FastLayout
unpack / unpack_batch / pack, with a plain seeded mutation loop (bounded by time and count;
the same seed gives the same inputs).

Inputs: the seed frames of tests/fuzz/corpus/host/ (2-byte LE identifier + data) and valid
frames of every message with random raw fields, mutated (bit flips, byte sets, truncation,
extension, another identifier: other nodes, unknown messages).

Checked on every input (anything else, an exception included, is a finding):
  * Protocol.decode(id, data) (also scaling=False, decode_choices=True) returns None exactly
    when the identifier's base is unknown or the length is not the message's (documented),
    else a Decoded with the message's name and node = id & 0xF;
  * for a frame of the right length, FastLayout.unpack gives the raw values cantools gives
    (header, and the first min(Count, slots) slots), unpack_batch the same as unpack, and
    pack(unpack(data, all slots)) gives back every bit a signal covers;
  * FastLayout.unpack of a frame of another length raises nothing but ValueError.

    tests/fuzz/host_frames.py [--seconds S] [--max-execs N] [--seed K] [--findings DIR]
Prints "host_frames: E executions, F findings (S s)"; exit 1 on a finding, 2 on bad usage.
"""
from __future__ import annotations

import argparse
import random
import struct
import sys
import time
import traceback
from pathlib import Path

import numpy as np

from remnant.can.codec import Protocol

HERE = Path(__file__).resolve().parent


def load_seeds(proto: Protocol, rng: random.Random) -> list[tuple[int, bytes]]:
    seeds = []
    d = HERE / "corpus" / "host"
    for f in sorted(d.glob("*")) if d.is_dir() else []:
        b = f.read_bytes()
        if len(b) >= 2:
            seeds.append((struct.unpack_from("<H", b)[0], b[2:]))
    for m in proto.db.messages:  # valid frames with random raw fields
        lay = proto.fast(m.name)
        for _ in range(8):
            hdr = {f.name: rng.getrandbits(f.length) for f in lay.header}
            n = rng.randint(0, lay.n_slots)
            slots = [tuple(rng.getrandbits(s.length) for s in lay.slot_specs[0]) for _ in range(n)]
            seeds.append((m.frame_id + rng.randrange(16), lay.pack(hdr, slots)))
    return seeds


def mutate(rng: random.Random, can_id: int, data: bytes, bases: list[int]) -> tuple[int, bytes]:
    b = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        k = rng.randrange(8)
        if k <= 2 and b:
            i = rng.randrange(len(b) * 8)
            b[i // 8] ^= 1 << (i % 8)
        elif k == 3 and b:
            b[rng.randrange(len(b))] = rng.choice((0, 0xFF, 0x80, 0x7F, rng.randrange(256)))
        elif k == 4:
            del b[rng.randrange(len(b) + 1):]
        elif k == 5:
            b += bytes(rng.randrange(256) for _ in range(rng.randint(1, 8)))
        elif k == 6:
            can_id = rng.choice(bases) | rng.randrange(16) if rng.random() < 0.8 else rng.randrange(0x800)
        else:
            b = bytearray(rng.randrange(256) for _ in range(rng.choice((0, 1, 8, 12, 20, 64, rng.randrange(65)))))
    return can_id, bytes(b[:64])


def covered_mask(lay) -> int:
    m = 0
    for f in list(lay.header) + [s for specs in lay.slot_specs for s in specs]:
        m |= f.mask << f.start
    return m


def check(proto: Protocol, masks: dict, can_id: int, data: bytes) -> None:
    name = proto.name_of(can_id)
    m = proto.message(name) if name is not None else None
    expect_none = m is None or len(data) != m.length
    node = proto.split_id(can_id)[1]
    for kw in ({}, {"scaling": False}, {"decode_choices": True}):
        d = proto.decode(can_id, data, **kw)
        if expect_none:
            assert d is None, f"decode{kw} gave {d!r}, documented None"
        else:
            assert d is not None and d.name == m.name and d.node == node, f"decode{kw}: {d!r}"
    if m is None:
        return
    lay = proto.fast(m.name)
    if len(data) != m.length:
        try:
            lay.unpack(data)
        except ValueError:
            pass
        return
    raw = proto.decode(can_id, data, scaling=False).signals
    hdr, slots = lay.unpack(data)
    for f in lay.header:
        assert hdr[f.name] == raw[f.name], f"{m.name}.{f.name}: fast {hdr[f.name]} cantools {raw[f.name]}"
    n = min(int(raw.get("Count", lay.n_slots)), lay.n_slots)
    assert len(slots) == max(0, n), f"{m.name}: {len(slots)} slots for Count {raw.get('Count')}"
    for i, vals in enumerate(slots):
        for fname, v in zip(lay.slot_fields, vals):
            want = raw[f"{lay.slot_prefix}{i}_{fname}"]
            assert v == want, f"{m.name} slot {i}.{fname}: fast {v} cantools {want}"
    batch = lay.unpack_batch(np.frombuffer(data, dtype=np.uint8).reshape(1, -1))
    for f in lay.header:
        assert int(batch[f.name][0]) == hdr[f.name], f"{m.name}.{f.name}: batch {batch[f.name][0]}"
    _, all_slots = lay.unpack(data, count=lay.n_slots)
    for i, vals in enumerate(all_slots):
        for j, fname in enumerate(lay.slot_fields):
            assert int(batch[fname][0, i]) == vals[j], f"{m.name} slot {i}.{fname}: batch differs"
    back = int.from_bytes(lay.pack(hdr, all_slots), "little")
    x = int.from_bytes(data, "little")
    assert back == x & masks[m.name], f"{m.name}: pack(unpack(data)) differs in the signals' bits"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="fuzz the host frame decoders (seeded mutation loop)")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--max-execs", type=int, default=0, help="stop after N inputs (0: time only)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--findings", type=Path, default=None, help="write each finding's frame here")
    a = ap.parse_args(argv)
    if a.seconds <= 0 or a.max_execs < 0:
        ap.error("--seconds must be > 0 and --max-execs >= 0")
    rng = random.Random(a.seed)
    proto = Protocol()
    masks = {m.name: covered_mask(proto.fast(m.name)) for m in proto.db.messages}
    bases = sorted({m.frame_id for m in proto.db.messages})
    seeds = load_seeds(proto, rng)
    t0 = time.monotonic()
    execs = findings = 0
    seen: set[str] = set()
    while time.monotonic() - t0 < a.seconds and (a.max_execs == 0 or execs < a.max_execs):
        can_id, data = rng.choice(seeds)
        if execs % 4:  # a quarter of the inputs are the seeds themselves
            can_id, data = mutate(rng, can_id, data, bases)
        execs += 1
        try:
            check(proto, masks, can_id, data)
        except Exception as e:  # noqa: BLE001 - every exception is a finding
            findings += 1
            sig = f"{type(e).__name__}: {e}".splitlines()[0][:200]
            if sig not in seen:
                seen.add(sig)
                print(f"FINDING id=0x{can_id:03x} data={data.hex()}: {sig}", file=sys.stderr)
                traceback.print_exc(limit=3)
                if a.findings:
                    a.findings.mkdir(parents=True, exist_ok=True)
                    (a.findings / f"host-{len(seen)}").write_bytes(struct.pack("<H", can_id) + data)
    dt = time.monotonic() - t0
    print(f"host_frames: {execs} executions, {findings} findings ({len(seen)} distinct) in {dt:.0f} s, "
          f"{execs / dt:.0f} exec/s (seed {a.seed})")
    return 1 if findings else 0


if __name__ == "__main__":
    sys.exit(main())
