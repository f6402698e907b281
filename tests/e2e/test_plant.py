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
