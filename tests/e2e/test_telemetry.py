"""Telemetry end to end: node + plant run 16 channels, ``remnant telemetry`` publishes LCM,
``lcm-logger`` records it; the log read back agrees with a QUERY's ChannelStatus for every
channel, and ``lcm-logplayer`` replays it."""
from __future__ import annotations

import subprocess
import time

import numpy as np
import pytest

import helpers as h
from remnant.telemetry.channels import CHANNEL_TELEMETRY, NODE_HEALTH, ROUTE_FIX, RUN_EVENT
from remnant.telemetry.types import lcm_tool, lcm_types
from remnant.wire import AFRAC_SCALE, REMNANT_SCALE, RunEvent, StopReason

pytestmark = pytest.mark.skipif(not h.node_binary().exists(),
                                reason=f"{h.node_binary()} not built (scripts/setup)")

URL = "udpm://239.255.76.67:7667?ttl=0"
REPLAY_URL = "udpm://239.255.76.67:7668?ttl=0"  # the replay on its own port: nothing else there
NODE, CHANNELS, A_MAX = 1, 16, 400.0


@pytest.fixture(scope="module", autouse=True)
def multicast_route():
    """LCM's multicast on this host needs a route on lo (the VM's init adds it; a host may not)."""
    have = subprocess.run(["ip", "route", "show", "224.0.0.0/4"], capture_output=True, text=True)
    if "224.0.0.0/4" not in have.stdout:
        subprocess.run(["ip", "link", "set", "lo", "up", "multicast", "on"], capture_output=True)
        r = subprocess.run(ROUTE_FIX.split(), capture_output=True, text=True)
        if r.returncode != 0:
            pytest.fail(f"no multicast route and `{ROUTE_FIX}` failed: {r.stderr.strip()}", pytrace=False)


def read_log(path):
    import lcm

    t = lcm_types()
    cls = {CHANNEL_TELEMETRY: t.channel_telemetry_t, NODE_HEALTH: t.node_health_t, RUN_EVENT: t.run_event_t}
    out = {c: [] for c in cls}
    log = lcm.EventLog(str(path), "r")
    n = 0
    for ev in log:
        n += 1
        out[ev.channel].append(cls[ev.channel].decode(ev.data))
    log.close()
    return out, n


def test_bridge_log_agrees_with_query_and_replays(vcan, tmp_path):
    log = tmp_path / "telemetry.lcmlog"
    targets = np.linspace(-0.15, 0.2, CHANNELS)
    with h.start_plant(vcan, tmp_path / "plant.log", nodes=(NODE,), channels=CHANNELS), \
            h.start_node(vcan, tmp_path / "node.log", node=NODE, channels=CHANNELS), \
            h.Proc("lcm-logger", [lcm_tool("lcm-logger"), "-f", f"--lcm-url={URL}", str(log)],
                   tmp_path / "logger.log") as logger, \
            h.Proc("telemetry", h.remnant_cmd() + ["telemetry", "--bus", vcan, "--lcm-url", URL],
                   tmp_path / "telemetry.log") as bridge:
        bridge.wait_for_line("remnant telemetry ready", 60)
        time.sleep(0.5)  # a heartbeat or more: the bridge knows A_max
        sup = h.Supervisor(vcan, [NODE], {NODE: targets})
        try:
            rows = sup.run(90)[NODE]
        finally:
            sup.close()
        time.sleep(0.5)  # the QUERY's statuses through the bridge and the logger
        assert bridge.alive() and logger.alive(), bridge.output() + logger.output()
        assert bridge.stop() == 0, bridge.output()  # SIGTERM: a clean exit
        time.sleep(0.3)
        logger.stop()
    assert "LCM messages" in bridge.output(), bridge.output()

    got, n_events = read_log(log)
    assert len(rows) == CHANNELS and all(r["stop_reason"] == StopReason.CONVERGED for r in rows)
    tel = {}
    iterations = {}
    for m in got[CHANNEL_TELEMETRY]:
        assert m.node == NODE
        tel[m.channel] = m  # the last one per channel
        iterations.setdefault(m.channel, set()).add(m.iteration)
    assert sorted(tel) == list(range(CHANNELS))
    for r in rows:
        m = tel[r["channel"]]
        where = f"channel {r['channel']}: { {k: getattr(m, k) for k in m.__slots__} } vs {r}"
        assert (m.state, m.stop_reason, m.law, m.iteration) == \
            (r["state"], r["stop_reason"], r["law"], r["iteration"]), where
        assert m.amplitude_v == pytest.approx(r["amplitude"], abs=AFRAC_SCALE * A_MAX), where
        assert m.error == pytest.approx(r["error"], abs=REMNANT_SCALE), where
        # y_k from the Measurements and the target from SetTargets give the node's e_k
        assert m.target == pytest.approx(targets[r["channel"]], abs=REMNANT_SCALE), where
        assert m.remnant - m.target == pytest.approx(r["error"], abs=3 * REMNANT_SCALE), where
        # one message per iteration, derived from the drive and measurement frames
        assert set(range(1, r["iteration"] + 1)) <= iterations[r["channel"]], where
    health = got[NODE_HEALTH]
    assert health and all(x.node == NODE and x.a_max_v == A_MAX and x.channels == CHANNELS for x in health)
    assert any(0 < x.bus_load < 1 for x in health)
    events = got[RUN_EVENT]
    assert any(e.event == RunEvent.START for e in events), [e.text for e in events]
    stops = {e.channel for e in events if e.event == RunEvent.STOP and "CONVERGED" in e.text}
    assert stops == set(range(CHANNELS)), [e.text for e in events]

    # lcm-logplayer replays every logged message
    import lcm

    lc = lcm.LCM(REPLAY_URL)
    seen = []
    # LCM drops beyond a subscription's queue capacity (default 30): a replay at 20x bursts
    lc.subscribe(".*", lambda c, d: seen.append((c, d))).set_queue_capacity(100_000)
    player = subprocess.Popen([lcm_tool("lcm-logplayer"), "-s", "20", f"--lcm-url={REPLAY_URL}", str(log)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while len(seen) < n_events and time.monotonic() < deadline:
            lc.handle_timeout(200)
        player.wait(30)
    finally:
        if player.poll() is None:
            player.kill()
            player.wait(5)
    logged = [(e.channel, e.data) for e in lcm.EventLog(str(log), "r")]
    missing = [i for i, x in enumerate(logged) if x not in set(seen)]
    assert len(logged) == n_events and seen == logged, (f"{len(seen)} of {n_events} replayed", missing[:20])


def test_ctrl_c_is_a_clean_exit(vcan, tmp_path):
    import signal

    with h.Proc("telemetry", h.remnant_cmd() + ["telemetry", "--bus", vcan, "--lcm-url", URL],
                tmp_path / "telemetry.log") as bridge:
        bridge.wait_for_line("remnant telemetry ready", 60)
        bridge.p.send_signal(signal.SIGINT)
        assert bridge.p.wait(20) == 0, bridge.output()
    out = bridge.output()
    assert "Traceback" not in out and "remnant telemetry: 0 frames, 0 LCM messages" in out, out
