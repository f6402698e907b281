"""Bad command lines with a real CAN FD bus there (tests/python/test_cli_bad_inputs.py has the
ones that need none): refused up front even though the bus would open (exit 2, nothing
created), or failing at run time with one line (exit 1): no node answers, not a CAN interface.
"""
from __future__ import annotations

import subprocess

import pytest

import helpers as h

USAGE, RUNTIME = 2, 1


def cases(vcan: str):
    return [
        (["log", "--bus", vcan, "-o", "x.trc"], USAGE, "cannot log CAN FD to x.trc"),
        (["log", "--bus", vcan, "-o", "x.csv"], USAGE, "cannot log CAN FD to x.csv"),
        (["log", "--bus", vcan, "-o", "x.asc.gz", "--rotate-mb", "1"], USAGE, "rotates no .gz"),
        (["log", "--bus", vcan, "-o", "afile/x.blf"], RUNTIME, "afile is not a directory"),
        (["log", "--bus", "lo", "-o", "x.blf"], RUNTIME, "lo is not a CAN interface"),
        (["plant", "--bus", vcan, "--levels", "1"], USAGE, "--levels: 1 is not"),
        (["plant", "--bus", vcan, "--gain-spread", "5"], USAGE, "--gain-spread: 5 is not"),
        (["start", "--bus", vcan, "--node", "9", "--timeout", "nan"], USAGE, "--timeout: nan"),
        (["start", "--bus", vcan, "--node", "9"], RUNTIME, f"no answer from node 9 on {vcan}"),
        (["shape", "--bus", vcan, "--node", "9", "--zernike", "2,0"], RUNTIME, "no heartbeat from node 9"),
        (["shape", "--bus", vcan, "--rows", "-4", "--flat", "0.1"], USAGE, "--rows: -4 is not"),
        (["run", "--bus", vcan, "--channels", "0"], USAGE, "--channels: 0 is not"),
        (["run", "--bus", vcan, "--amplifiers", "0"], USAGE, "--amplifiers: 0 is not"),
        (["clear", "--bus", vcan, "--node", "9"], RUNTIME, f"no answer from node 9 on {vcan}"),
        (["status", "--bus", vcan, "--node", "9", "--watch", "--refreshes", "1"], RUNTIME,
         f"no answer from node 9 on {vcan}"),
        (["shape", "save", "s.csv", "--bus", vcan, "--node", "9"], RUNTIME, f"no answer from node 9 on {vcan}"),
        (["shape", "load", "afile", "--bus", vcan], USAGE, "afile: a shape file is .csv or .json"),
        (["shape", "--layout", "afile", "--bus", vcan, "--flat", "0.1"], USAGE, "afile: not a layout file"),
        (["run", "--bus", vcan, "--telemetry", "x"], USAGE, "--telemetry: 'x' is not an LCM URL"),
    ]


def test_bad_inputs_with_a_bus(vcan, tmp_path):
    (tmp_path / "afile").write_text("")
    bad = []
    for argv, code, fragment in cases(vcan):
        r = subprocess.run(h.remnant_cmd() + argv, cwd=tmp_path, capture_output=True, text=True,
                           timeout=60, stdin=subprocess.DEVNULL)
        lines = r.stderr.splitlines()
        ok = (r.returncode == code and len(lines) == 1 and lines[0].startswith("remnant: error: ")
              and fragment in lines[0])
        if not ok:
            bad.append((argv, r.returncode, r.stderr[-500:]))
    assert bad == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]  # nothing created


@pytest.mark.parametrize("name", ["x.asc.gz", "x.log.gz", "x.txt"])
def test_accepted_formats_log_with_a_bus(vcan, tmp_path, name):
    r = subprocess.run(h.remnant_cmd() + ["log", "--bus", vcan, "-o", name, "--duration", "0.2"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "frames written" in r.stdout, r.stderr
    assert (tmp_path / name).exists()


def test_remnant_node_is_the_node(vcan, tmp_path):
    """`remnant node ARGS` runs remnant-node: its --version, its usage error (2), a runtime
    failure (1: no such bus), and a real node answering on the bus."""
    r = subprocess.run(h.remnant_cmd() + ["node", "--version"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0 and "remnant-node" in r.stdout + r.stderr, r.stderr
    r = subprocess.run(h.remnant_cmd() + ["node", "--node", "99"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2, r.stderr
    r = subprocess.run(h.remnant_cmd() + ["node", "--bus", "nosuchcan9"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 1, r.stderr
    node = h.Proc("node", h.remnant_cmd() + ["node", "--bus", vcan, "--node", "4", "--channels", "8"],
                  tmp_path / "node.log")
    try:
        h.wait_heartbeat(vcan, 4, 10, node)
        r = subprocess.run(h.remnant_cmd() + ["status", "--bus", vcan, "--node", "4", "--json"],
                           capture_output=True, text=True, timeout=30)
        assert r.returncode == 0 and len(r.stdout.splitlines()) == 8, r.stderr
    finally:
        assert node.stop() == 0
