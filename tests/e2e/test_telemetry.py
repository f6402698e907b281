"""Telemetry end to end: node + plant run 16 channels, ``remnant telemetry`` publishes LCM,
``lcm-logger`` records it; the log read back agrees with a QUERY's ChannelStatus for every
channel, ``lcm-logplayer`` replays it (into a subscriber and into ``remnant monitor --once``),
and ``remnant report`` turns it into the run's files."""
from __future__ import annotations

import csv
import json
import subprocess
import time

import numpy as np
import pytest

import helpers as h
from remnant.telemetry.channels import ALL, CHANNEL_TELEMETRY, NODE_HEALTH, ROUTE_FIX, RUN_EVENT
from remnant.telemetry.types import lcm_tool, lcm_types
from remnant.wire import AFRAC_SCALE, REMNANT_SCALE, RunEvent, StopReason

pytestmark = pytest.mark.skipif(not h.node_binary().exists(),
                                reason=f"{h.node_binary()} not built (scripts/setup)")

URL = "udpm://239.255.76.67:7667?ttl=0"
REPLAY_URL = "udpm://239.255.76.67:7668?ttl=0"  # the replay on its own port: nothing else there
MONITOR_URL = "udpm://239.255.76.67:7669?ttl=0"  # the replay into the monitor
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
    """The monitor's --record (lossless) holds every channel as QUERY says; lcm-logger's log is
    that record with possibly some messages dropped (its queue of 30) and replays exactly."""
    log = tmp_path / "telemetry.lcmlog"
    record = tmp_path / "record.lcmlog"
    snap = tmp_path / "live.json"
    targets = np.linspace(-0.15, 0.2, CHANNELS)
    with h.start_plant(vcan, tmp_path / "plant.log", nodes=(NODE,), channels=CHANNELS), \
            h.start_node(vcan, tmp_path / "node.log", node=NODE, channels=CHANNELS), \
            h.Proc("lcm-logger", [lcm_tool("lcm-logger"), "-f", f"--lcm-url={URL}", str(log)],
                   tmp_path / "logger.log") as logger, \
            h.Proc("monitor", h.remnant_cmd() + ["monitor", "--lcm-url", URL, "--record", str(record),
                                                 "--json", str(snap), "--refresh", "2"],
                   tmp_path / "monitor.log") as monitor, \
            h.Proc("telemetry", h.remnant_cmd() + ["telemetry", "--bus", vcan, "--lcm-url", URL],
                   tmp_path / "telemetry.log") as bridge:
        monitor.wait_for_line("remnant monitor listening", 60)
        bridge.wait_for_line("remnant telemetry ready", 60)
        time.sleep(0.5)  # a heartbeat or more: the bridge knows A_max
        sup = h.Supervisor(vcan, [NODE], {NODE: targets})
        try:
            rows = sup.run(90)[NODE]
        finally:
            sup.close()
        time.sleep(0.5)  # the QUERY's statuses through the bridge and the logger
        assert bridge.alive() and logger.alive() and monitor.alive(), \
            bridge.output() + logger.output() + monitor.output()
        assert bridge.stop() == 0, bridge.output()  # SIGTERM: a clean exit
        time.sleep(0.3)
        logger.stop()
        assert monitor.stop() == 0, monitor.output()[-3000:]  # SIGTERM: snapshot and record written
    assert "LCM messages" in bridge.output(), bridge.output()
    published = int(bridge.output().split(" frames, ")[1].split(" LCM messages")[0])
    check_snapshot(json.loads(snap.read_text()), rows)

    import lcm

    recorded = [(e.channel, e.data) for e in lcm.EventLog(str(record), "r")]
    # lcm-logger also logs LCM_SELF_TEST (each LCM instance sends one when it starts)
    logged = [(e.channel, e.data) for e in lcm.EventLog(str(log), "r") if e.channel in ALL]
    assert len(recorded) == published, f"{len(recorded)} of {published} recorded"
    it = iter(recorded)
    out_of_order = [i for i, x in enumerate(logged) if x not in it]
    assert not out_of_order, f"lcm-logger's messages {out_of_order[:10]} not in the record's order"
    print(f"lcm-logger: {len(logged)} of {published} messages ({published - len(logged)} dropped)")

    got, n_events = read_log(record)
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

    # lcm-logplayer replays every message of lcm-logger's log
    logged = [(e.channel, e.data) for e in lcm.EventLog(str(log), "r")]
    n_events = len(logged)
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
    missing = [i for i, x in enumerate(logged) if x not in set(seen)]
    assert seen == logged, (f"{len(seen)} of {n_events} replayed", missing[:20])
    RUN.update(log=record, rows=rows, targets=targets)


RUN: dict = {}  # the recorded run of the test above, for the monitor and report tests


@pytest.fixture
def recorded():
    if not RUN:
        pytest.skip("needs test_bridge_log_agrees_with_query_and_replays (same module, run first)")
    return RUN


def check_snapshot(s: dict, rows: list[dict]) -> None:
    """A monitor snapshot of the run: every channel HOLD CONVERGED, the node's health there."""
    assert s["channels"] == CHANNELS and s["nodes"] == [NODE], s
    assert s["states"] == {"HOLD": CHANNELS} and s["stopped"] == {"CONVERGED": CHANNELS}, s
    assert [h["node"] for h in s["health"]] == [NODE] and s["health"][0]["a_max_v"] == A_MAX
    assert s["faults"] == []
    by_query = {r["channel"]: r for r in rows}
    assert sorted(w["channel"] for w in s["rows"]) == sorted(by_query)
    for w in s["rows"]:
        assert w["node"] == NODE and w["iteration"] == by_query[w["channel"]]["iteration"], w
        assert w["error_fs"] == pytest.approx(by_query[w["channel"]]["error"], abs=REMNANT_SCALE), w


def test_logplayer_into_monitor_once(recorded, tmp_path):
    snap = tmp_path / "snap.json"
    with h.Proc("monitor", h.remnant_cmd() + ["monitor", "--once", "--wait", "15", "--lcm-url", MONITOR_URL,
                                             "--json", str(snap)],
                tmp_path / "monitor.log") as mon:
        mon.wait_for_line("remnant monitor listening", 60)
        player = subprocess.run([lcm_tool("lcm-logplayer"), "-s", "4", f"--lcm-url={MONITOR_URL}",
                                 str(recorded["log"])], capture_output=True, text=True, timeout=120)
        assert player.returncode == 0, player.stderr
        assert mon.p.wait(60) == 0, mon.output()
    check_snapshot(json.loads(snap.read_text()), recorded["rows"])
    out = mon.output()
    assert f"node {NODE}" in out and "worst" in out and "node health" in out, out


def test_monitor_reads_the_log(recorded, tmp_path):
    snap = tmp_path / "snap.json"
    r = subprocess.run(h.remnant_cmd() + ["monitor", "--log", str(recorded["log"]), "--json", str(snap)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    check_snapshot(json.loads(snap.read_text()), recorded["rows"])


def test_report_from_the_recorded_log(recorded, tmp_path):
    out = tmp_path / "report"
    r = subprocess.run(h.remnant_cmd() + ["report", str(recorded["log"]), "-o", str(out), "--mode", "linspace"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["channels"] == CHANNELS and s["converged"] == CHANNELS and s["law"] == "SAFE_SECANT", s
    rows = {int(x["channel"]): x for x in csv.DictReader(open(out / "channels.csv"))}
    for q in recorded["rows"]:
        x = rows[q["channel"]]
        assert (x["state"], x["stop_reason"], int(x["iteration"])) == ("HOLD", "CONVERGED", q["iteration"]), x
        assert float(x["target_fs"]) == pytest.approx(recorded["targets"][q["channel"]], abs=REMNANT_SCALE)
    for png in ("errors.png", "iterations.png", "remnant_map.png"):
        assert (out / png).read_bytes()[:4] == b"\x89PNG", png


def test_ctrl_c_is_a_clean_exit(vcan, tmp_path):
    import signal

    with h.Proc("telemetry", h.remnant_cmd() + ["telemetry", "--bus", vcan, "--lcm-url", URL],
                tmp_path / "telemetry.log") as bridge:
        bridge.wait_for_line("remnant telemetry ready", 60)
        bridge.p.send_signal(signal.SIGINT)
        assert bridge.p.wait(20) == 0, bridge.output()
    out = bridge.output()
    assert "Traceback" not in out and "remnant telemetry: 0 frames, 0 LCM messages" in out, out
