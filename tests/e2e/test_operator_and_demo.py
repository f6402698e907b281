"""The operator commands and the demo against the real node and plant over vcan, and the log of
a node run (every frame, compared with an independent raw reader)."""
from __future__ import annotations

import json
import subprocess
import time

import can
import numpy as np
import pytest

import helpers as h
from test_log import RawReader, stop_capture
from remnant.wire import BASE_MASK, PARAMS, Law, Message, StopReason

pytestmark = pytest.mark.skipif(not h.node_binary().exists(),
                                reason=f"{h.node_binary()} not built (scripts/setup)")


def cli(*args, timeout=60):
    return subprocess.run(h.remnant_cmd() + list(args), capture_output=True, text=True, timeout=timeout)


def test_operator_commands_drive_a_node(vcan, tmp_path):
    with h.start_plant(vcan, tmp_path / "plant.log", nodes=(3,), channels=64), \
            h.start_node(vcan, tmp_path / "node.log", node=3, channels=64):
        r = cli("set", "--bus", vcan, "--node", "3", "--param", "timeout_us", "1.5s",
                "--channel", "5", "--param", "tol", "2e-3")
        assert r.returncode == 0, r.stderr
        r = cli("get", "--bus", vcan, "--node", "3", "--param", "timeout_us", "--param", "tol",
                "--param", "a_max", "--channel", "5", "--json")
        assert r.returncode == 0, r.stderr
        got = {row["name"]: row for row in map(json.loads, r.stdout.splitlines())}
        assert got["timeout_us"]["raw"] == 1_500_000 and got["tol"]["raw"] == PARAMS["tol"].to_raw(2e-3)
        assert got["a_max"]["value"] == 400.0  # the built-in table's
        r = cli("get", "--bus", vcan, "--node", "3", "--all")
        assert r.returncode == 0 and len(r.stdout.splitlines()) == len(PARAMS), r.stderr
        r = cli("set", "--bus", vcan, "--node", "3", "--param", "tol", "2e-3")  # every channel
        assert r.returncode == 0, r.stderr
        r = cli("set", "--bus", vcan, "--node", "3", "--param", "a_max", "300")
        assert r.returncode == 2 and "read-only" in r.stderr
        r = cli("set", "--bus", vcan, "--node", "3", "--all", "--law", "newton")
        assert r.returncode == 0, r.stderr
        r = cli("shape", "--bus", vcan, "--node", "3", "--zernike", "1,1", "--amplitude", "0.1",
                "--offset", "0.05")
        assert r.returncode == 0, r.stderr
        assert "64 targets (8x8)" in r.stdout
        r = cli("set", "--bus", vcan, "--node", "3", "--channel", "5", "--target", "0.12")
        assert r.returncode == 0, r.stderr
        r = cli("start", "--bus", vcan, "--node", "3")
        assert r.returncode == 0 and "START accepted (64 channels)" in r.stdout, r.stderr
        deadline = time.monotonic() + 60
        while True:
            r = cli("status", "--bus", vcan, "--node", "3", "--json")
            assert r.returncode == 0, r.stderr
            rows = [json.loads(line) for line in r.stdout.splitlines()]
            if all(row["stop_reason"] == StopReason.CONVERGED for row in rows) \
                    or time.monotonic() > deadline:
                break
            time.sleep(0.5)
        assert len(rows) == 64 and all(row["stop_reason"] == StopReason.CONVERGED for row in rows), rows
        assert all(row["law"] == Law.NEWTON for row in rows)
        assert abs(rows[5]["error"]) <= PARAMS["tol"].to_physical(PARAMS["tol"].to_raw(2e-3))
        assert all(abs(row["amplitude"]) <= 400.0 for row in rows)
        # volts = the wire's fraction x the node's A_max
        assert all(row["amplitude"] == pytest.approx(row["amplitude_frac"] * 400.0) for row in rows)
        assert any(row["amplitude"] != 0.0 for row in rows)
        r = cli("status", "--bus", vcan, "--node", "3", "--channels", "0-3")
        assert r.returncode == 0 and "CONVERGED" in r.stdout and "4 HOLD" in r.stdout
        assert cli("stop", "--bus", vcan, "--node", "3").returncode == 0
        assert cli("abort", "--bus", vcan, "--node", "3").returncode == 0


def test_no_answer_from_a_missing_node(vcan):
    r = cli("start", "--bus", vcan, "--node", "9")
    assert r.returncode == 1  # runtime: the node is silent
    assert f"no answer from node 9 on {vcan} within 0.5 s" in r.stderr


def test_log_of_a_node_run_holds_every_frame(vcan, tmp_path):
    reader = RawReader(vcan)
    reader.start()
    lg = h.start_logger(vcan, tmp_path / "run.blf", tmp_path / "log.out")
    try:
        with h.start_plant(vcan, tmp_path / "plant.log", nodes=(0,), channels=32), \
                h.start_node(vcan, tmp_path / "node.log", node=0, channels=32):
            sup = h.Supervisor(vcan, [0], {0: np.full(32, 0.15)})
            try:
                sup.run(60)
            finally:
                sup.close()
        time.sleep(0.5)
    finally:
        rc = stop_capture(lg, reader)
    assert rc == 0, lg.new_output()
    logged = [(m.arbitration_id, len(m.data), bytes(m.data), m.bitrate_switch)
              for m in can.BLFReader(str(tmp_path / "run.blf"))]
    assert len(logged) > 50
    assert logged == reader.frames
    ids = {i & BASE_MASK for i, *_ in logged}
    assert set(Message) - {Message.NODE_ERROR} <= ids


def test_demo_run(vcan, tmp_path):
    out = tmp_path / "run"
    r = cli("run", "--bus", vcan, "-o", str(out), "--timeout", "120", "--plant-arg=--seed=5",
            timeout=300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "256/256 converged" in r.stdout
    for name in ("target_vs_achieved.png", "error_vs_iteration.png", "summary.json"):
        assert (out / name).stat().st_size > 1000 or name == "summary.json"
    s = json.loads((out / "summary.json").read_text())
    assert s["converged"] == 256 and s["exit_codes"] == {"remnant-node": 0, "plant": 0}
    assert s["iterations_counted"].startswith("pulses applied and measured up to the first |e| <= tol")
    assert "iterations:" in r.stdout
    # nothing left running
    ps = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout
    assert "remnant-node --bus" not in ps and "remnant plant" not in ps


def _leftovers() -> list[str]:
    ps = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout.splitlines()
    return [p for p in ps if "remnant-node --bus" in p or "remnant plant" in p or "remnant log" in p]


def test_demo_ctrl_c_stops_everything(vcan, tmp_path):
    import signal

    p = h.Proc("run", h.remnant_cmd() + ["run", "--bus", vcan, "-o", str(tmp_path / "run"),
                                         "--amplifiers", "1"], tmp_path / "run.log")
    try:
        p.wait_for_line("[run] START", 120)
        time.sleep(0.5)
        p.p.send_signal(signal.SIGINT)
        assert p.p.wait(30) == 130, p.new_output()
    finally:
        p.stop()
    assert _leftovers() == []


def test_demo_missing_node_binary(vcan, tmp_path):
    r = cli("run", "--bus", vcan, "-o", str(tmp_path / "run"), "--node-binary", str(tmp_path / "nope"))
    assert r.returncode == 1 and "node binary not found" in r.stderr
    assert _leftovers() == []
