"""End to end with the firmware node (remnant-node) and the plant over the real vcan:
convergence of one and of 256 channels with every law, two nodes on one bus, and runs that
survive a restart of the node or of the plant."""
from __future__ import annotations

import time

import numpy as np
import pytest

import helpers as h
from remnant import shapes
from remnant.wire import PARAMS, StopReason

pytestmark = pytest.mark.skipif(not h.node_binary().exists(),
                                reason=f"{h.node_binary()} not built (scripts/setup)")


def converged_all(rows, p):
    tol = PARAMS["tol"].default  # the node's default tolerance
    return all(r["stop_reason"] == StopReason.CONVERGED for r in rows) and \
        all(abs(r["error"]) <= tol for r in rows)


def test_one_channel_converges(vcan, tmp_path, table, procs):
    procs.append(h.start_plant(vcan, tmp_path / "plant.log", nodes=(0,), channels=1))
    procs.append(h.start_node(vcan, tmp_path / "node.log", node=0, channels=1, amplifiers=1, table=table))
    sup = h.Supervisor(vcan, [0], {0: np.array([0.12])})
    try:
        rows = sup.run(30)[0]
    finally:
        sup.close()
    assert len(rows) == 1 and converged_all(rows, sup.p), rows
    assert 1 <= rows[0]["iteration"] <= 20


@pytest.mark.parametrize("law", ["baseline", "newton", "secant", "safe_secant"])
def test_256_channels_converge_with_every_law(vcan, tmp_path, table, procs, law):
    procs.append(h.start_plant(vcan, tmp_path / "plant.log", nodes=(0,), channels=256))
    procs.append(h.start_node(vcan, tmp_path / "node.log", node=0, channels=256, table=table))
    t = shapes.zernike_map(2, 2, 16, 16, amplitude=0.1, offset=0.1)
    sup = h.Supervisor(vcan, [0], {0: t}, law=law)
    try:
        rows = sup.run(120)[0]
    finally:
        sup.close()
    lawv = {"baseline": 0, "newton": 1, "secant": 2, "safe_secant": 3}[law]
    assert len(rows) == 256 and converged_all(rows, sup.p)
    assert all(r["law"] == lawv for r in rows)
    assert sup.recoveries == 0 and sup.restarts == {0: 0}


def test_two_nodes_share_one_bus(vcan, tmp_path, table, procs):
    procs.append(h.start_plant(vcan, tmp_path / "plant.log", nodes=(0, 1), channels=64))
    for n in (0, 1):
        procs.append(h.start_node(vcan, tmp_path / f"node{n}.log", node=n, channels=64, table=table))
    targets = {0: shapes.zernike_map(1, 1, 8, 8, amplitude=0.1, offset=0.1),
               1: shapes.zernike_map(2, 0, 8, 8, amplitude=0.1, offset=-0.1)}
    sup = h.Supervisor(vcan, [0, 1], targets)
    try:
        rows = sup.run(90)
    finally:
        sup.close()
    for n in (0, 1):
        assert len(rows[n]) == 64 and converged_all(rows[n], sup.p)
        achieved = np.array([targets[n][r["channel"]] + r["error"] for r in rows[n]])
        assert np.allclose(achieved, targets[n], atol=1.01e-3)


@pytest.mark.parametrize("who", ["node", "plant"])
def test_run_survives_a_restart(vcan, tmp_path, table, procs, who):
    plant = h.start_plant(vcan, tmp_path / "plant.log", nodes=(0,), channels=256)
    node = h.start_node(vcan, tmp_path / "node.log", node=0, channels=256, table=table,
                        amplifiers=4)
    procs += [plant, node]
    t = shapes.zernike_map(3, 1, 16, 16, amplitude=0.1, offset=0.1)
    sup = h.Supervisor(vcan, [0], {0: t}, law="secant")
    restarted = []

    def on_tick(elapsed):
        if restarted or elapsed < 0.5:
            return
        if who == "node":
            node.kill()  # SIGKILL: no ramp-down, no goodbye
            procs.append(h.start_node(vcan, tmp_path / "node2.log", node=0, channels=256,
                                      table=table, amplifiers=4))
        else:
            plant.kill()
            time.sleep(0.3)
            procs.append(h.start_plant(vcan, tmp_path / "plant2.log", nodes=(0,), channels=256))
        restarted.append(elapsed)

    try:
        rows = sup.run(180, on_tick=on_tick)[0]
    finally:
        sup.close()
    assert restarted
    assert len(rows) == 256 and converged_all(rows, sup.p)
    if who == "node":
        assert sup.restarts[0] == 1
    else:
        assert sup.recoveries >= 1


def test_canopen_identifier_layout(vcan, tmp_path, procs):
    """--ids canopen: heartbeat at 0x780 + node, commands answered at 0x030 + node, statuses at
    0x6A0 + node, nothing on CANopen's predefined identifiers."""
    import can

    from remnant.can.bus import open_bus

    node = h.Proc("node3", [str(h.node_binary()), "--bus", vcan, "--node", "3", "--channels", "4",
                             "--ids", "canopen"], tmp_path / "node.log")
    procs.append(node)
    node.wait_for_line("identifiers canopen layout")
    bus = open_bus(vcan)
    try:
        query = bytes([4, 77, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0])  # QUERY, Seq 77, every channel
        bus.send(can.Message(arbitration_id=0x023, data=query, is_extended_id=False, is_fd=True,
                             bitrate_switch=True))
        seen = set()
        deadline = time.monotonic() + 1.5
        while time.monotonic() < deadline:
            m = bus.recv(timeout=0.1)
            if m is not None:
                seen.add(m.arbitration_id)
    finally:
        bus.shutdown()
    assert {0x783, 0x033, 0x6A3} <= seen, sorted(map(hex, seen))
    assert not any(0x080 <= i < 0x680 or 0x700 <= i < 0x780 for i in seen), sorted(map(hex, seen))
    assert node.alive()
