"""The fault relay's per-frame decisions (remnant.relay), without a bus."""
from __future__ import annotations

import random
import struct
from collections import Counter

import pytest

from remnant.can.bus import pack_fd
from remnant.relay import Link, Relay, main

DRIVE, OTHER = 0x100, 0x700


class Sink:
    def __init__(self):
        self.frames = []

    def send_raw(self, rec):
        self.frames.append(rec)


def relay(**shares) -> tuple[Relay, Link]:
    r = Relay.__new__(Relay)  # no buses: only the decisions
    r.shares = {k: shares.get(k, 0.0) for k in ("drop", "duplicate", "reorder", "corrupt")}
    r.rng = random.Random(3)
    r.names = {DRIVE: "DriveSegments"}
    link = Link("to_plant", None, Sink(), {DRIVE}, True)
    return r, link


def frame(i: int, can_id: int = DRIVE) -> bytes:
    return pack_fd(can_id, struct.pack("<I", i) + bytes(60))


def numbers(link) -> list[int]:
    return [struct.unpack_from("<I", rec, 8)[0] for rec in link.dst.frames]


def test_sound_link_passes_everything_in_order():
    r, link = relay()
    for i in range(100):
        r._pass(link, frame(i))
    assert numbers(link) == list(range(100))


def test_drop_share_is_kept_and_other_messages_pass():
    r, link = relay(drop=0.25)
    for i in range(4000):
        r._pass(link, frame(i))
        r._pass(link, frame(i, OTHER))
    assert 850 < link.count["drop"] < 1150
    assert len(link.dst.frames) == 4000 + 4000 - link.count["drop"]


def test_duplicate_sends_twice():
    r, link = relay(duplicate=1.0)
    r._pass(link, frame(7))
    assert numbers(link) == [7, 7]


def test_reorder_swaps_with_the_next_frame():
    r, link = relay(reorder=1.0)
    for i in range(4):
        r._pass(link, frame(i))
    assert numbers(link) == [1, 0, 3, 2]


def test_corrupt_flips_one_payload_bit():
    r, link = relay(corrupt=1.0)
    rec = frame(0)
    r._pass(link, rec)
    (out,) = link.dst.frames
    diff = [bin(a ^ b).count("1") for a, b in zip(out, rec)]
    assert sum(diff) == 1 and sum(diff[:8]) == 0  # the payload, never the identifier


def test_counts_by_fault():
    r, link = relay(drop=0.2, duplicate=0.2, reorder=0.2, corrupt=0.2)
    for i in range(1000):
        r._pass(link, frame(i))
    c = Counter({k: link.count[k] for k in ("drop", "duplicate", "reorder", "corrupt")})
    assert all(c[k] > 100 for k in c) and link.count["DriveSegments"] == 1000


def test_shares_over_one_are_refused(capsys):
    assert main(["--drop", "0.6", "--corrupt", "0.6"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("remnant: error: the fault shares add up to 1.2")


@pytest.mark.parametrize("argv", [["--drop", "2"], ["--faults-to", "x"], ["--drop", "nan"]])
def test_bad_options(argv, capsys):
    assert main(argv) == 2
    assert capsys.readouterr().err.startswith("remnant: error:")
