"""The plant node over the real vcan, driven by a Python node emulator (no firmware needed):
remnants as the sim predicts, pacing to the physical bus, several nodes, clean stop, errors."""
from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

import helpers as h
from remnant.can.bitlen import frame_seconds
from remnant.wire import REMNANT_SCALE


@pytest.fixture
def plant_factory(vcan, tmp_path):
    procs = []

    def start(**kw):
        p = h.start_plant(vcan, tmp_path / f"plant{len(procs)}.log", **kw)
        procs.append(p)
        return p

    yield start
    for p in procs:
        p.stop()


def test_remnants_match_the_sim(vcan, plant_factory, tmp_path):
    from remnant.plant_node import PlantConfig, build_plant

    plant_factory(nodes=(0,), channels=64, extra=["--noise", "0", "--seed", "3"])
    ref = build_plant(PlantConfig(nodes=[0], channels_per_node=64, noise_sigma=0.0, seed=3))
    em = h.NodeEmulator(vcan, nodes=(0,), channels=64)
    try:
        A = np.linspace(0.0, 400.0, 64)
        y, _ = em.iteration({0: A})
    finally:
        em.close()
    # the amplitude the wire carries: a fraction of A_max, raw x 2^-19
    applied = np.round(A * em.raw_per_volt) / em.raw_per_volt
    want = np.array([ref.remnant(c, float(applied[c])) for c in range(64)])
    assert np.allclose(y[0], want, atol=REMNANT_SCALE)


def test_four_nodes_paced_iteration_not_faster_than_the_bus(vcan, plant_factory, tmp_path):
    summary = tmp_path / "plant.json"
    p = plant_factory(nodes=(0, 1, 2, 3), channels=256,
                      extra=["--summary-json", str(summary)])
    em = h.NodeEmulator(vcan, nodes=(0, 1, 2, 3), channels=256)
    try:
        A = {n: np.full(256, 100.0 * (n + 1)) for n in range(4)}
        y, dt = em.iteration(A)
        y, dt = em.iteration(A)
    finally:
        em.close()
    frames = 4 * (-(-256 * 4 // 15)) + 4 * (-(-256 // 15))
    bus_time = frames * frame_seconds(64, fd=True, brs=True, bitrate=1e6, data_bitrate=5e6)
    assert dt >= 0.95 * bus_time, f"iteration {dt * 1e3:.1f} ms faster than the bus ({bus_time * 1e3:.1f} ms)"
    for n in range(4):
        assert not np.isnan(y[n]).any()
        assert abs(np.median(y[n]) - (100.0 * (n + 1) / 400 - 0.5)) < 0.05
    assert p.stop() == 0
    s = json.loads(summary.read_text())
    assert s["measurements"] == 2 * 1024 and s["frames_bad"] == 0 and s["enobufs_retries"] == 0
    assert 0 < s["bus_load_percent"] <= 100.0
    assert "plant summary" in p.new_output()


def test_sigint_stops_with_summary(vcan, plant_factory):
    import signal

    p = plant_factory(nodes=(2,), channels=16, extra=["--unpaced"])
    p.p.send_signal(signal.SIGINT)
    assert p.p.wait(10) == 0
    assert "plant summary" in p.new_output()


def test_missing_bus_is_a_clear_error():
    r = subprocess.run(h.remnant_cmd() + ["plant", "--bus", "nosuchcan0"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 1  # runtime: no such bus
    assert "CAN interface nosuchcan0 does not exist" in r.stderr


# ------------------------------------------------------------------ truth, limits, watchdog, bus down
def send_drive(em, node, seq, segs, slew):
    """One DriveSegments frame of raw (channel, measure, raw voltage) slots."""
    from remnant.can.bus import pack_fd

    data = em.drive.pack({"Count": len(segs), "Seq": seq, "Slew": slew}, segs)
    em.tx.send_raw(pack_fd(em.p.frame_id("DriveSegments", node), data))


def wait_for(pred, timeout=10.0):
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.05)
    return False


@pytest.mark.parametrize("coupling", ["0", "0.1"])
def test_truth_file_and_unsafe_segments(vcan, plant_factory, tmp_path, coupling):
    import signal
    import time

    from remnant.plant_truth import read_truth_csv
    from remnant.wire import AFRAC_SCALE

    truth, summary = tmp_path / "truth.csv", tmp_path / "plant.json"
    p = plant_factory(nodes=(1,), channels=64, extra=[
        "--noise", "0", "--coupling", coupling, "--truth-out", str(truth), "--summary-json", str(summary),
        "--max-slew", "2000", "--watchdog-ms", "0"])
    em = h.NodeEmulator(vcan, nodes=(1,), channels=64)
    try:
        y, _ = em.iteration({1: np.linspace(0.0, 400.0, 64)})
        p.p.send_signal(signal.SIGUSR1)  # the truth now, while running
        assert wait_for(truth.exists)
        now = read_truth_csv(str(truth))
        assert sorted(now) == [(1, c) for c in range(64)]
        if coupling == "0":  # nothing moved since the measurements
            assert np.allclose([now[(1, c)] for c in range(64)], y[1], atol=REMNANT_SCALE)
        over = round(1 / AFRAC_SCALE) + 5
        send_drive(em, 1, 200, [(3, 0, over), (70, 0, 0), (3, 0, 0)], 1000)  # 2 unsafe: voltage, channel
        send_drive(em, 1, 201, [(4, 0, 1000), (4, 0, 0)], 5000)  # 2 unsafe: slew above 2000 V/ms
        send_drive(em, 1, 202, [(5, 0, 1000), (5, 0, 0)], 0)  # 2 unsafe: slew 0
        time.sleep(0.3)  # handled before the stop
    finally:
        em.close()
    assert p.stop() == 0
    s = json.loads(summary.read_text())
    assert s["unsafe_segments"] == 6 and s["voltages_clipped"] == 1 and s["segments_bad"] == 1
    assert s["slews_clipped"] == 4 and s["truth_writes"] == 2
    end = read_truth_csv(str(truth))
    assert len(end) == 64 and all(-1.0 <= v <= 1.0 for v in end.values())
    assert end[(1, 3)] != now[(1, 3)]  # the clipped pulse to +A_max moved channel 3


def test_watchdog_ramps_a_silent_node_to_zero(vcan, plant_factory, tmp_path):
    summary = tmp_path / "plant.json"
    p = plant_factory(nodes=(0,), channels=16, extra=[
        "--coupling", "0.05", "--watchdog-ms", "200", "--summary-json", str(summary)])
    em = h.NodeEmulator(vcan, nodes=(0,), channels=16)
    try:
        send_drive(em, 0, 1, [(c, 0, 100000) for c in range(6)], 1000)  # 6 channels left at +76 V
        assert wait_for(lambda: "watchdog: node 0 silent" in p.new_output(), 5.0), p.new_output()
        y, _ = em.iteration({0: np.full(16, 200.0)})  # heard again: re-armed, still serving
        assert not np.isnan(y[0]).any()
        assert wait_for(lambda: p.new_output().count("watchdog: node 0 silent") == 2, 5.0)
    finally:
        em.close()
    assert p.stop() == 0
    out = p.new_output()
    assert "6 channels ramped to 0 V at 100 V/ms" in out and "0 channels ramped" in out
    s = json.loads(summary.read_text())
    assert s["watchdog_trips"] == 2 and s["watchdog_channels"] == 6 and s["unsafe_segments"] == 0


@pytest.mark.parametrize("coupling", ["0", "0.1"])
def test_bus_down_and_up(vcan, plant_factory, tmp_path, coupling):
    import socket
    import time

    summary = tmp_path / "plant.json"
    p = plant_factory(nodes=(0,), channels=32, extra=["--summary-json", str(summary), "--coupling", coupling])
    em = h.NodeEmulator(vcan, nodes=(0,), channels=32)
    try:
        em.iteration({0: np.full(32, 100.0)})
        subprocess.run(["ip", "link", "set", vcan, "down"], check=True)
        time.sleep(1.0)
        subprocess.run(["ip", "link", "set", vcan, "up"], check=True)
        assert wait_for(lambda: "is back up" in p.new_output(), 5.0), p.new_output()
        em.bus.socket.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)  # the emulator's own ENETDOWN
        y, _ = em.iteration({0: np.full(32, 300.0)})  # serves again
        assert not np.isnan(y[0]).any()
    finally:
        em.close()
    assert p.alive() and p.stop() == 0
    out = p.new_output()
    assert out.count(f"plant: bus {vcan} is down") == 1 and "Traceback" not in out
    assert json.loads(summary.read_text())["bus_down_events"] == 1
