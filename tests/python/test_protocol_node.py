"""remnant-node's command line on a host without CAN: --help, bad options, bad tables, and the
missing-bus error. (Behaviour on a real vcan: firmware/port/linux/smoke_vcan.py, tests/e2e.)"""
from __future__ import annotations

import os
import struct
import subprocess
import zlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
NODE = Path(os.environ.get("REMNANT_NODE", ROOT / "build" / "firmware" / "port" / "linux" /
                           "remnant-node"))
NO_BUS = "nosuchcan7"  # an interface that does not exist anywhere

pytestmark = pytest.mark.skipif(not NODE.exists(), reason=f"{NODE} not built (scripts/setup)")


def run(*args, timeout=10):
    return subprocess.run([str(NODE), *args], capture_output=True, text=True, timeout=timeout)


def blob(levels=64, a_max_v=400, crc_ok=True, magic=b"RMEV"):
    """A table blob (firmware/core/include/remnant/table.h): uniform Preisach density."""
    n = levels
    payload = b"".join(struct.pack("<i", round((i - j) ** 2 * 2 ** 30 / (n - 1) ** 2))
                       for i in range(n) for j in range(i + 1))
    head = struct.pack("<4sHHHBBBBBBiiiI24sI", magic, 1, 64, n, 30, 11, 20, 16, 0, 0,
                       a_max_v * 2048, 1 << 16, 0, len(payload), bytes(24), 0)
    crc = zlib.crc32(head + payload) & 0xFFFFFFFF
    if not crc_ok:
        crc ^= 1
    return head + struct.pack("<I", crc) + payload


def test_help():
    r = run("--help")
    assert r.returncode == 0
    for opt in ("--bus", "--node", "--channels", "--tick-us", "--amplifiers", "--table"):
        assert opt in r.stdout


@pytest.mark.parametrize("args", [["--node", "16"], ["--node", "-1"], ["--channels", "0"],
                                  ["--channels", "100000"], ["--tick-us", "10"], ["--bogus"],
                                  ["--bus"], ["extra"], ["--channels", "4", "--amplifiers", "5"],
                                  ["--node", "3x"]])
def test_bad_options_exit_2(args):
    r = run(*args)
    assert r.returncode == 2
    assert r.stderr.startswith("remnant-node: ")


def test_missing_bus():
    r = run("--bus", NO_BUS)
    assert r.returncode == 1
    assert r.stderr.strip() == f"remnant-node: cannot open CAN bus '{NO_BUS}': No such device"


def test_good_table_gets_as_far_as_the_bus(tmp_path):
    p = tmp_path / "t.bin"
    p.write_bytes(blob())
    r = run("--table", str(p), "--bus", NO_BUS)
    assert r.returncode == 1
    assert "cannot open CAN bus" in r.stderr


@pytest.mark.parametrize("kind,expect", [("crc", "CRC-32 mismatch"), ("magic", "not a table blob"),
                                         ("levels", "levels"), ("short", "length"),
                                         ("missing", "No such file")])
def test_bad_table(tmp_path, kind, expect):
    p = tmp_path / "t.bin"
    if kind == "crc":
        p.write_bytes(blob(crc_ok=False))
    elif kind == "magic":
        p.write_bytes(blob(magic=b"XXXX"))
    elif kind == "levels":
        p.write_bytes(blob(levels=32))
    elif kind == "short":
        p.write_bytes(blob()[:-4])
    r = run("--table", str(p), "--bus", NO_BUS)
    assert r.returncode == 1
    assert r.stderr.startswith("remnant-node: ") and expect in r.stderr
    assert "CAN bus" not in r.stderr  # the table is checked before the bus is opened
