"""A 1024-channel node end to end (issue 11 item 2): `remnant-node --channels 1024`, built with
-DREMNANT_MAX_CHANNELS=1024 (scripts/test builds it in build-fw1024; REMNANT_NODE_1024 names
another binary), and the plant over the real vcan: every channel converges, QUERY reports all
1024. Also the status policy (node parameter status_each_iteration, issue 11 item 3): with 0 the
node sends a ChannelStatus only for stops and QUERY, with 1 (the default) one per completed
iteration too."""
from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

import helpers as h
from remnant import shapes
from remnant.wire import PARAMS, ChannelState, StopReason

CHANNELS = 1024
STOP_STATES = {ChannelState.IDLE, ChannelState.HOLD, ChannelState.FAULT}


def node_1024() -> Path:
    p = os.environ.get("REMNANT_NODE_1024")
    return Path(p) if p else h.ROOT / "build-fw1024" / "firmware" / "port" / "linux" / "remnant-node"


@pytest.fixture
def node_binary() -> Path:
    b = node_1024()
    if not b.exists():
        pytest.fail(f"{b} missing: build it with -DREMNANT_MAX_CHANNELS=1024 (scripts/test makes "
                    "build-fw1024) or set REMNANT_NODE_1024", pytrace=False)
    return b


def run_node(vcan, tmp_path, table, procs, binary, targets, status_each_iteration=None,
             timeout_s=240.0):
    """Plant + one 1024-channel node; targets, START, every frame watched until the node's
    heartbeat says nothing is active. Returns (QUERY rows, ChannelStatus slots seen in the run,
    last heartbeat)."""
    from remnant.can.bus import open_bus
    from remnant.can.client import NodeClient, operator_filters
    from remnant.can.codec import protocol

    procs.append(h.start_plant(vcan, tmp_path / "plant.log", nodes=(0,), channels=CHANNELS))
    procs.append(h.start_node(vcan, tmp_path / "node.log", node=0, channels=CHANNELS, table=table,
                              binary=binary))
    p = protocol()
    bus = open_bus(vcan, can_filters=operator_filters(p, [0]), rcvbuf=8 << 20)
    try:
        c = NodeClient(bus, channel_name=vcan, proto=p, timeout=2.0)
        if status_each_iteration is not None:
            c.set_param(0, "status_each_iteration", status_each_iteration)
        c.set_targets(0, list(enumerate(float(v) for v in targets)))
        c.command(0, "START")
        slots, beat, active_seen = [], None, False
        end = time.monotonic() + timeout_s
        for d in c.frames(end):
            if d.name == "ChannelStatus":
                slots += p.slots_of("ChannelStatus", d.signals)
            elif d.name == "Heartbeat":
                beat = d.signals
                active_seen |= beat["Active"] > 0
                if active_seen and beat["Active"] == 0:
                    break
        assert active_seen and beat is not None and beat["Active"] == 0, \
            f"node still active after {timeout_s} s: {beat}"
        rows = c.query(0, 0, 0, timeout=2.0)
    finally:
        bus.shutdown()
    return rows, slots, beat


def targets_1024():
    return shapes.zernike_map(2, 2, 32, 32, amplitude=0.1, offset=0.1)


def test_1024_channel_node_converges(vcan, tmp_path, table, procs, node_binary):
    t = targets_1024()
    assert t.size == CHANNELS
    rows, slots, beat = run_node(vcan, tmp_path, table, procs, node_binary, t)
    assert beat["Channels"] == CHANNELS and beat["Faulted"] == 0 and beat["Holding"] == CHANNELS
    assert [r["channel"] for r in rows] == list(range(CHANNELS))
    tol = PARAMS["tol"].default
    bad = [r for r in rows if r["stop_reason"] != StopReason.CONVERGED or abs(r["error"]) > tol]
    assert not bad, f"{len(bad)} channels did not converge, e.g. {bad[:3]}"
    achieved = np.array([t[r["channel"]] + r["error"] for r in rows])
    assert np.allclose(achieved, t, atol=1.01 * tol)
    # default policy: a status per completed iteration, so active states are reported too
    assert any(s["State"] not in STOP_STATES for s in slots)


def test_status_only_for_stops_when_asked(vcan, tmp_path, table, procs, node_binary):
    t = targets_1024()
    rows, slots, beat = run_node(vcan, tmp_path, table, procs, node_binary, t, status_each_iteration=0)
    assert beat["Holding"] == CHANNELS
    assert all(r["stop_reason"] == StopReason.CONVERGED for r in rows) and len(rows) == CHANNELS
    # every status of the run is a stop (HOLD with its reason), one per channel: no iteration reports
    moving = [s for s in slots if s["State"] not in STOP_STATES]
    assert not moving, f"{len(moving)} statuses of active channels, e.g. {moving[:3]}"
    per_channel = np.bincount([s["Channel"] for s in slots], minlength=CHANNELS)
    assert per_channel.min() >= 1 and per_channel.max() == 1, \
        f"stop statuses per channel: min {per_channel.min()}, max {per_channel.max()}"
    assert {s["StopReason"] for s in slots} == {StopReason.CONVERGED}
