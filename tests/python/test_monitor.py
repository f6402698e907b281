"""``remnant monitor`` from an lcm-logger file: the Mirror it builds, the --once dashboard and
its --json snapshot hold the rows of the run that was logged (a synthetic run written with
lcm.EventLog: no multicast needed). The live path is in tests/e2e/test_telemetry.py."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import lcm
import pytest

from remnant.telemetry.channels import CHANNEL_TELEMETRY, NODE_HEALTH, PLANT_TRUTH, RUN_EVENT
from remnant.telemetry.mirror import Mirror, read_log
from remnant.telemetry.types import lcm_types
from remnant.wire import ChannelState, Error, Law, RunEvent, StopReason

T = lcm_types()
U0 = 1_700_000_000_000_000
FAULTY = (1, 7)  # (node, channel) that faults with SENSOR_LOST
CAP = 6          # iteration cap of the synthetic run


def synthetic_run(nodes=(0, 1), channels=256, seed=3):
    """(lcm channel, message) of a run: per channel e_k = e_0 q^k with per-channel e_0 and q,
    HOLD at |e| <= 1e-3 (CONVERGED) or at the cap (ITERATION_CAP); FAULTY faults at k = 2."""
    import random

    rnd = random.Random(seed)
    out = []
    for n in nodes:
        h = T.node_health_t()
        h.utime, h.node, h.state, h.channels, h.uptime_ms = U0, n, 1, channels, 5000 + n
        h.holding, h.active, h.faulted, h.frames_dropped = 0, channels, 0, n
        h.tick_overruns = h.tx_queue_depth = h.rx_queue_depth = h.can_tx_errors = h.can_rx_errors = -1
        h.bus_load, h.a_max_v = 0.25, 400.0
        out.append((NODE_HEALTH, h))
    params = {(n, c): (rnd.uniform(-0.2, 0.2), rnd.uniform(0.05, 0.6), rnd.uniform(-0.3, 0.3))
              for n in nodes for c in range(channels)}
    done = set()
    for k in range(1, CAP + 1):
        for (n, c), (e0, q, target) in params.items():
            if (n, c) in done:
                continue
            m = T.channel_telemetry_t()
            m.utime, m.node, m.channel, m.law, m.iteration = U0 + k * 200_000, n, c, int(Law.SAFE_SECANT), k
            m.error, m.target = e0 * q ** k, target
            m.remnant = target + m.error
            m.amplitude_v, m.voltage_v = 100.0 + 10 * k, 0.0
            m.state, m.stop_reason, m.cause = int(ChannelState.UPDATE), int(StopReason.NONE), 0
            if (n, c) == FAULTY and k == 2:
                m.state, m.stop_reason, m.cause = int(ChannelState.FAULT), int(StopReason.FAULT), int(Error.SENSOR_LOST)
                m.remnant = m.error = math.nan
            elif abs(m.error) <= 1e-3:
                m.state, m.stop_reason = int(ChannelState.HOLD), int(StopReason.CONVERGED)
            elif k == CAP:
                m.state, m.stop_reason = int(ChannelState.HOLD), int(StopReason.ITERATION_CAP)
            if m.state != ChannelState.UPDATE:
                done.add((n, c))
            out.append((CHANNEL_TELEMETRY, m))
    e = T.run_event_t()
    e.utime, e.node, e.channel, e.event = U0 + 2 * 200_000, FAULTY[0], FAULTY[1], int(RunEvent.FAULT)
    e.code, e.text = int(Error.SENSOR_LOST), "channel fault: SENSOR_LOST; mode Z(2,0) 0.1 FS"
    out.append((RUN_EVENT, e))
    truth = T.plant_truth_t()
    truth.utime, truth.node, truth.n = U0 + CAP * 200_000, 0, 4
    truth.channel, truth.remnant = [0, 1, 2, 3], [0.01, 0.02, 0.03, 0.04]
    out.append((PLANT_TRUTH, truth))
    return out


def write_log(path, messages):
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for ch, m in messages:
        log.write_event(m.utime, ch, m.encode())
    log.close()
    return path


def final_by_channel(messages):
    last = {}
    for ch, m in messages:
        if ch == CHANNEL_TELEMETRY:
            last[(m.node, m.channel)] = m
    return last


@pytest.fixture(scope="module")
def run_log(tmp_path_factory):
    msgs = synthetic_run()
    return write_log(tmp_path_factory.mktemp("mon") / "run.lcmlog", msgs), msgs


def remnant(*argv, check=True):
    r = subprocess.run([sys.executable, "-m", "remnant", *argv], capture_output=True, text=True, timeout=120)
    if check:
        assert r.returncode == 0, r.stderr
    return r


def test_mirror_from_log_keeps_the_latest_of_every_channel(run_log):
    path, msgs = run_log
    m = Mirror(history=True)
    n = read_log(path, m)
    assert n == len(msgs)
    last = final_by_channel(msgs)
    assert set(m.channels) == set(last)
    for key, want in last.items():
        c = m.channels[key]
        assert (c.state, c.stop_reason, c.iteration, c.cause) == \
            (want.state, want.stop_reason, want.iteration, want.cause), key
        assert c.errors == {mm.iteration: mm.error for ch, mm in msgs if ch == CHANNEL_TELEMETRY
                            and (mm.node, mm.channel) == key and not math.isnan(mm.error)}
    assert [c.key for c in m.faults()] == [FAULTY]
    assert m.channels[(0, 2)].truth == pytest.approx(0.03)
    worst = max((k for k in last if not math.isnan(last[k].error)), key=lambda k: abs(last[k].error))
    assert m.worst(1)[0].key == worst


def test_a_new_run_restarts_the_history():
    m = Mirror(history=True)
    for k, e in ((1, 0.1), (2, 0.01), (1, 0.2)):
        x = T.channel_telemetry_t()
        x.utime, x.node, x.channel, x.iteration, x.error = U0 + k, 0, 5, k, e
        x.amplitude_v = x.voltage_v = x.remnant = x.target = 0.0
        m.feed(CHANNEL_TELEMETRY, x.encode())
    assert m.channels[(0, 5)].errors == {1: 0.2}


def test_foreign_bytes_are_counted_not_fatal():
    m = Mirror()
    assert not m.feed(CHANNEL_TELEMETRY, b"\x00" * 5)
    assert not m.feed("SOMEONE_ELSE", b"x")
    assert m.undecodable == 1 and not m.channels


def test_once_snapshot_holds_the_expected_rows(run_log, tmp_path):
    path, msgs = run_log
    out = tmp_path / "snap.json"
    r = remnant("monitor", "--log", str(path), "--json", str(out), "--width", "160", "--worst", "5")
    s = json.loads(out.read_text())
    last = final_by_channel(msgs)
    assert s["channels"] == len(last) and s["nodes"] == [0, 1]
    want_states = {}
    for m in last.values():
        want_states[ChannelState(m.state).name] = want_states.get(ChannelState(m.state).name, 0) + 1
    assert s["states"] == want_states
    assert [(f["node"], f["channel"], f["cause"]) for f in s["faults"]] == [(*FAULTY, "SENSOR_LOST")]
    assert [h["node"] for h in s["health"]] == [0, 1]
    assert all(h["tick_overruns"] == -1 and h["a_max_v"] == 400.0 for h in s["health"])
    ranked = sorted((k for k in last if not math.isnan(last[k].error)), key=lambda k: -abs(last[k].error))
    assert [(w["node"], w["channel"]) for w in s["worst"]] == ranked[:5]
    assert s["worst"][0]["error_fs"] == pytest.approx(last[ranked[0]].error)
    assert [(x["node"], x["channel"]) for x in s["rows"]] == sorted(last)
    assert s["convergence"] and s["convergence"][0]["median_abs_error_fs"] > s["convergence"][-1]["median_abs_error_fs"]
    text = r.stdout
    assert "node 0" in text and "node 1" in text and "SENSOR_LOST" in text
    # the maps: node n's 16 x 16 grid is the (2n+2)-th '│' field of the first 16 map lines;
    # each channel's glyph is what the legend says for its last state
    rows = [ln.split("│") for ln in text.splitlines() if ln.count("│") >= 6][:16]
    glyphs = {StopReason.CONVERGED: "#", StopReason.ITERATION_CAP: "c", StopReason.FAULT: "X"}
    for (n, c), m in last.items():
        assert rows[c // 16][2 + 2 * n][c % 16] == glyphs[m.stop_reason], (n, c)


def test_grid_option_reshapes_the_map(run_log):
    path, _ = run_log
    text = remnant("monitor", "--log", str(path), "--grid", "8x32", "--width", "200").stdout
    # 32 columns per node panel
    lines = text.splitlines()
    top = next(i for i, ln in enumerate(lines) if "node 0" in ln)
    maps = [ln.split("│") for ln in lines[top + 1:top + 9]]
    assert all(len(f[2]) == 32 and len(f[4]) == 32 for f in maps), maps
    assert "conv" in lines[top + 9]  # the panel's bottom: 8 rows of 32


def test_layout_map_puts_each_channel_at_its_position(run_log, tmp_path):
    from remnant import layout
    from remnant.monitor.grid import layout_cells

    path, msgs = run_log
    lay = layout.grid((0, 1), 256)
    layout.write(tmp_path / "mirror.csv", lay)
    text = remnant("monitor", "--log", str(path), "--layout", str(tmp_path / "mirror.csv"), "--width", "200").stdout
    lines = text.splitlines()
    top = next(i for i, ln in enumerate(lines) if "state map over the layout" in ln)
    cells = layout_cells(lay)
    rows = 1 + max(r for r, _ in cells.values())
    grid = [ln.split("│")[1][1:] for ln in lines[top + 1:top + 1 + rows]]
    glyphs = {StopReason.CONVERGED: "#", StopReason.ITERATION_CAP: "c", StopReason.FAULT: "X"}
    for key, m in final_by_channel(msgs).items():
        r, c = cells[key]
        assert grid[r][c] == glyphs[m.stop_reason], key


@pytest.mark.parametrize("argv, code, said", [
    (["--layout", "/etc/hostname"], 2, "not a layout file"),
    (["--grid", "0x16"], 2, "rows and columns"),
    (["--grid", "16"], 2, "ROWSxCOLS"),
    (["--wait", "0"], 2, "--wait"),
    (["--refresh", "nan"], 2, "--refresh"),
    (["--worst", "0"], 2, "--worst"),
    (["--width", "10"], 2, "--width"),
    (["--log", "/nonexistent/run.lcmlog"], 1, "no such file"),
    (["--log", "/etc/hostname"], 1, "no LCM events"),
    (["--lcm-url", "nonsense", "--once"], 2, "not an LCM URL"),
])
def test_bad_inputs_are_one_line(argv, code, said):
    r = remnant("monitor", *argv, check=False)
    assert r.returncode == code, r.stderr
    assert said in r.stderr and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
