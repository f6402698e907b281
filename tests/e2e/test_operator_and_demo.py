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
from remnant.wire import BASE_MASK, PARAMS, Message, StopReason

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
            if all(row["stop_reason"] == "CONVERGED" for row in rows) \
                    or time.monotonic() > deadline:
                break
            time.sleep(0.5)
        assert len(rows) == 64 and all(row["stop_reason"] == "CONVERGED" for row in rows), rows
        assert all(row["law"] == "NEWTON" for row in rows)
        tol = PARAMS["tol"].to_physical(PARAMS["tol"].to_raw(2e-3))
        assert abs(rows[5]["error"]) <= tol
        assert all(abs(row["a_last_v"]) <= 400.0 for row in rows)
        # volts = the wire's fraction x the node's A_max
        assert all(row["a_last_v"] == pytest.approx(row["a_last_frac"] * 400.0) for row in rows)
        assert any(row["a_last_v"] != 0.0 for row in rows)
        if rows[5]["target"] is not None:  # a node with the read-only target / v_now parameters
            assert rows[5]["target"] == pytest.approx(0.12, abs=1e-6)
            assert rows[5]["achieved"] == pytest.approx(0.12 + rows[5]["error"], abs=1e-6)
            assert all(row["v_now"] == 0.0 for row in rows)  # HOLD: the pulse cycle ended at 0 V
        r = cli("status", "--bus", vcan, "--node", "3", "--channels", "0-3")
        assert r.returncode == 0 and "CONVERGED" in r.stdout and "4 HOLD" in r.stdout
        assert "A_last [V]" in r.stdout and "V_now [V]" in r.stdout
        r = cli("shape", "--bus", vcan, "--node", "3", "save", str(tmp_path / "s.json"))
        assert r.returncode == 0, r.stderr
        saved = json.loads((tmp_path / "s.json").read_text())["channels"]
        assert len(saved) == 64 and saved[5]["state"] == "HOLD"
        assert cli("stop", "--bus", vcan, "--node", "3").returncode == 0
        r = cli("abort", "--bus", vcan, "--node", "3")
        assert r.returncode == 0 and "64 HOLD: already at 0 V, unchanged" in r.stdout, r.stdout
        r = cli("status", "--bus", vcan, "--node", "3", "--json")
        assert all(json.loads(line)["state"] == "HOLD" for line in r.stdout.splitlines())


def test_faults_have_a_cause_and_clear(vcan, tmp_path):
    """A node without a plant: START faults every channel (no measurement); status names the
    cause, START says the channels are faulted (exit 1), clear brings them back to IDLE."""
    with h.start_node(vcan, tmp_path / "node.log", node=2, channels=16):
        r = cli("set", "--bus", vcan, "--node", "2", "--param", "timeout_us", "50ms")
        assert r.returncode == 0, r.stderr
        r = cli("start", "--bus", vcan, "--node", "2")  # no target was ever written
        assert r.returncode == 0 and "warning" in r.stdout, r.stdout + r.stderr
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            r = cli("status", "--bus", vcan, "--node", "2", "--json")
            rows = [json.loads(line) for line in r.stdout.splitlines()]
            if rows and all(row["state"] == "FAULT" for row in rows):
                break
            time.sleep(0.3)
        assert all(row["state"] == "FAULT" for row in rows), rows
        if rows[0]["fault_cause"] is not None:
            # no plant answers: the measurement timed out, or measurements stopped arriving
            assert {row["fault_cause"] for row in rows} <= {"MEASUREMENT_TIMEOUT", "MEASUREMENTS_STOPPED"}
        r = cli("start", "--bus", vcan, "--node", "2")
        assert r.returncode == 1 and "16 faulted not started" in r.stderr, r.stderr
        r = cli("clear", "--bus", vcan, "--node", "2")
        assert r.returncode == 0 and "16 faulted -> IDLE" in r.stdout, r.stdout + r.stderr
        r = cli("status", "--bus", vcan, "--node", "2", "--json")
        assert {json.loads(line)["state"] for line in r.stdout.splitlines()} == {"IDLE"}

def test_mirror_wide_shape_over_two_nodes(vcan, tmp_path):
    """A layout of two nodes: one defocus over the whole mirror, each node its part; started,
    converged, saved and read back; loaded again onto the nodes it came from."""
    from remnant import layout, shapes

    lay_file, saved = tmp_path / "mirror.csv", tmp_path / "shape.csv"
    with h.start_plant(vcan, tmp_path / "plant.log", nodes=(1, 2), channels=16), \
            h.start_node(vcan, tmp_path / "n1.log", node=1, channels=16), \
            h.start_node(vcan, tmp_path / "n2.log", node=2, channels=16):
        r = cli("shape", "layout", str(lay_file), "--nodes", "1,2", "--channels-count", "16")
        assert r.returncode == 0, r.stderr
        r = cli("shape", "--bus", vcan, "--layout", str(lay_file), "--zernike", "4",
                "--amplitude", "0.1", "--offset", "0.15", "--start")
        assert r.returncode == 0, r.stdout + r.stderr
        assert "node 1: START accepted" in r.stdout and "node 2: START accepted" in r.stdout
        deadline = time.monotonic() + 60
        while True:
            r = cli("shape", "--bus", vcan, "save", str(saved), "--layout", str(lay_file))
            assert r.returncode == 0, r.stderr
            rows = shapes.load_shape(saved)
            if all(row["state"] == "HOLD" for row in rows) or time.monotonic() > deadline:
                break
            time.sleep(0.5)
    lay = layout.read(lay_file)
    want = shapes.zernike_at(2, 0, *lay.pupil(), amplitude=0.1, offset=0.15)
    by = {(row["node"], row["channel"]): row for row in rows}
    assert len(rows) == 32 and all(row["stop_reason"] == "CONVERGED" for row in rows), rows
    for i, (n, ch) in enumerate(zip(lay.node, lay.channel)):
        row = by[(int(n), int(ch))]
        assert row["target"] == pytest.approx(want[i], abs=1e-6)
        assert abs(row["achieved"] - row["target"]) <= PARAMS["tol"].default + 1e-6
        assert (row["x"], row["y"]) == (lay.x[i], lay.y[i])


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
    # every message of a run, but errors and the authenticated forms (sent only with a key)
    assert {m for m in Message if not m.name.startswith("SECURED_")} - {Message.NODE_ERROR} <= ids


def test_demo_run(vcan, tmp_path):
    import csv

    root = tmp_path / "run"
    r = cli("run", "--bus", vcan, "-o", str(root), "--timeout", "120", "--plant-arg=--seed=5",
            timeout=300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    out = (root / "latest").resolve()
    assert out.parent == root and out.name.endswith("_safe_secant_Z2_0")
    assert "node's view: 256/256 CONVERGED" in r.stdout
    for name in ("target_vs_achieved.png", "error_vs_iteration.png"):
        assert (out / name).stat().st_size > 1000
    s = json.loads((out / "summary.json").read_text())
    assert s["converged_node"] == 256 and s["exit_codes"]["remnant-node"] == 0
    assert s["exit_codes"]["plant"] == 0
    assert s["config"]["law"] == "safe_secant" and s["config"]["plant_args"] == ["--seed=5"]
    assert s["iterations_counted"].startswith("pulses applied and measured up to the first |e| <= tol")
    assert "iterations:" in r.stdout
    rows = list(csv.DictReader((out / "channels.csv").open()))
    assert len(rows) == 256 and {row["stop_reason"] for row in rows} == {"CONVERGED"}
    for row in rows:  # the node's achieved is within its tol of the target
        assert abs(float(row["achieved"]) - float(row["target"])) <= s["tol"] + 1e-9
    if s["converged_true"] is not None:  # the plant wrote its truth after the stop
        assert f"truth: {s['converged_true']}/256 converged" in r.stdout
        for row in rows:
            assert float(row["abs_e_true"]) == pytest.approx(
                abs(float(row["true_remnant"]) - float(row["target"])), abs=1e-12)
        band = s["tol"] + 3 * s["noise_sigma"]
        assert s["converged_true"] == sum(float(row["abs_e_true"]) <= band for row in rows)
    # a second run gets its own folder, latest follows it
    r2 = cli("run", "--bus", vcan, "-o", str(root), "--channels", "16", "--zernike", "4",
             "--law", "newton", "--telemetry", timeout=300)
    assert r2.returncode in (0, 1), r2.stdout[-2000:] + r2.stderr
    out2 = (root / "latest").resolve()
    assert out2.name.endswith("_newton_Z2_0") and out.exists()
    assert "remnant telemetry ready" in (out2 / "telemetry.log").read_text()
    assert json.loads((out2 / "summary.json").read_text())["exit_codes"]["telemetry"] == 0
    assert len([p for p in root.iterdir() if p.is_dir() and not p.is_symlink()]) == 2
    # nothing left running
    ps = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout
    assert "remnant-node --bus" not in ps and "remnant plant" not in ps


def test_run_folders_and_channel_csv(tmp_path):
    """Host-side parts of `remnant run`: one folder per run (latest follows), the per-channel
    CSV with the truth beside the node's view, converged by the truth band."""
    import csv

    from remnant.demo import DemoConfig, channel_rows, run_folder, write_channels_csv

    cfg = DemoConfig(law="newton", zernike="3,-1")
    a = run_folder(tmp_path, cfg, now=0)
    b = run_folder(tmp_path, cfg, now=0)
    assert a.name == "19700101T000000Z_newton_Z3_-1" and b.name == a.name + "-2"
    assert (tmp_path / "latest").resolve() == b
    status = [{"channel": ch, "error": e, "iteration": 3, "stop_reason": StopReason.CONVERGED}
              for ch, e in ((0, 1e-4), (1, -2e-4), (2, 5e-4))]
    targets = np.array([0.1, 0.2, 0.3])
    truth = {(0, 0): 0.1008, (0, 1): 0.2015, (0, 2): 0.3}
    rows = channel_rows(0, status, targets, truth, band=1e-3 + 3e-4)
    assert [r["converged_true"] for r in rows] == [True, False, True]
    assert rows[1]["achieved"] == pytest.approx(0.2 - 2e-4)
    write_channels_csv(a / "channels.csv", rows)
    back = list(csv.DictReader((a / "channels.csv").open()))
    assert [float(r["abs_e_true"]) for r in back] == [r["abs_e_true"] for r in rows]
    assert back[0]["stop_reason"] == "CONVERGED" and back[2]["true_remnant"] == "0.3"
    no_truth = channel_rows(0, status, targets, None, band=1e-3)
    write_channels_csv(b / "channels.csv", no_truth)
    assert list(csv.DictReader((b / "channels.csv").open()))[0]["true_remnant"] == ""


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
