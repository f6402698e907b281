"""``remnant report``: from an lcm-logger file (the synthetic run of test_monitor) and from a CAN
log bridged through the telemetry bridge, the PNGs, the per-channel CSV/JSON and the summary."""
from __future__ import annotations

import csv
import json
import math
import subprocess
import sys

import can
import numpy as np
import pytest

from test_monitor import CAP, final_by_channel, synthetic_run, write_log
from remnant.can.codec import protocol
from remnant.report.plots import error_matrix
from remnant.telemetry.channels import CHANNEL_TELEMETRY
from remnant.telemetry.mirror import Mirror, read_log
from remnant.wire import AFRAC_SCALE, REMNANT_SCALE, VOLT_SCALE, StopReason

PNG = b"\x89PNG\r\n\x1a\n"


def remnant(*argv, check=True, cwd=None):
    r = subprocess.run([sys.executable, "-m", "remnant", *argv], capture_output=True, text=True,
                       timeout=300, cwd=cwd)
    if check:
        assert r.returncode == 0, r.stderr
    return r


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    d = tmp_path_factory.mktemp("rep")
    msgs = synthetic_run()
    log = write_log(d / "run7.lcmlog", msgs)
    r = remnant("report", str(log), "-o", str(d / "out"))
    return d / "out", msgs, r


def test_files_are_written_and_readable(report):
    out, msgs, r = report
    for name in ("errors.png", "iterations.png", "remnant_map.png"):
        assert (out / name).read_bytes()[:8] == PNG, name
    last = final_by_channel(msgs)
    rows = list(csv.DictReader(open(out / "channels.csv")))
    assert len(rows) == len(last)
    for row in rows:
        m = last[(int(row["node"]), int(row["channel"]))]
        assert row["stop_reason"] == StopReason(m.stop_reason).name and int(row["iteration"]) == m.iteration
        if math.isnan(m.error):
            assert row["error_fs"] == ""
        else:
            assert float(row["error_fs"]) == pytest.approx(m.error)
    js = json.loads((out / "channels.json").read_text())
    one = next(x for x in js if (x["node"], x["channel"]) == (0, 3))
    assert one["errors_fs"] == pytest.approx([mm.error for c, mm in msgs if c == CHANNEL_TELEMETRY
                                              and (mm.node, mm.channel) == (0, 3)])
    assert "remnant report: 512 channels" in r.stdout


def test_summary_counts_and_title(report):
    out, msgs, r = report
    s = json.loads((out / "summary.json").read_text())
    last = final_by_channel(msgs)
    conv = sum(1 for m in last.values() if m.stop_reason == StopReason.CONVERGED)
    assert s["channels"] == len(last) and s["converged"] == conv
    assert s["faults_by_cause"] == {"SENSOR_LOST": 1}
    assert s["run"] == "run7" and s["law"] == "SAFE_SECANT"
    assert s["mode"] == "Z(2,0) 0.1 FS"  # from the run event's text
    assert s["iterations"]["max"] == CAP
    finals = [abs(m.error) for m in last.values() if not math.isnan(m.error)]
    assert s["final_abs_error_fs"]["median"] == pytest.approx(float(np.median(finals)))
    assert s["true_abs_error_fs"]["n"] == 4
    assert "converged" in r.stdout and f"{conv} of {len(last)}" in r.stdout


def test_error_aggregate_carries_a_stopped_channel_forward():
    msgs = synthetic_run(nodes=(0,), channels=8)
    m = Mirror(history=True)
    for ch, x in msgs:
        m.feed(ch, x.encode())
    E, keys = error_matrix(m)
    assert E.shape == (CAP, 8) and keys == [(0, c) for c in range(8)]
    for j, k in enumerate(keys):
        errs = m.channels[k].errors
        stop = max(errs)
        assert E[stop - 1, j] == pytest.approx(abs(errs[stop]))
        assert np.all(E[stop - 1:, j] == E[stop - 1, j])  # held after its stop


def test_report_from_a_can_log(tmp_path):
    """A CAN log (heartbeat, drive and measurement frames of 3 channels) gives the same telemetry."""
    p = protocol()
    node, y = 2, (0.1, -0.05, 0.2)
    msgs = [p.encode("Heartbeat", node, {"State": 1, "ProtocolVersion": 2, "Channels": 3, "UptimeMs": 10,
                                         "Holding": 0, "Active": 3, "Faulted": 0, "FramesDropped": 0,
                                         "AMax": round(400 / VOLT_SCALE)}, scaling=False)]
    segs = [{"Channel": c, "Measure": 0, "Voltage": round(v / AFRAC_SCALE)} for c in range(3) for v in (-1.0, 0.0, 0.25)]
    segs += [{"Channel": c, "Measure": 1, "Voltage": 0} for c in range(3)]
    msgs.append(p.encode("DriveSegments", node, p.slot_signals("DriveSegments", segs, {"Seq": 1, "Slew": 100}),
                         scaling=False))
    msgs.append(p.encode("Measurements", node, p.slot_signals(
        "Measurements", [{"Channel": c, "Remnant": round(v / REMNANT_SCALE)} for c, v in enumerate(y)],
        {"Seq": 1}), scaling=False))
    path = tmp_path / "bus.asc"
    w = can.ASCWriter(str(path))
    for i, msg in enumerate(msgs):
        msg.timestamp = 100.0 + i * 0.01
        w.on_message_received(msg)
    w.stop()
    remnant("report", "--can-log", str(path), "-o", str(tmp_path / "out"))
    rows = list(csv.DictReader(open(tmp_path / "out" / "channels.csv")))
    assert [(int(r["node"]), int(r["channel"])) for r in rows] == [(node, c) for c in range(3)]
    for r, want in zip(rows, y):
        assert float(r["remnant_fs"]) == pytest.approx(want, abs=REMNANT_SCALE)
        assert float(r["amplitude_v"]) == pytest.approx(0.25 * 400, abs=400 * AFRAC_SCALE)


def test_layout_map_of_the_whole_mirror(report, tmp_path):
    from remnant import layout

    out, msgs, _ = report
    layout.write(tmp_path / "mirror.csv", layout.grid((0, 1), 256))
    log = out.parent / "run7.lcmlog"
    remnant("report", str(log), "-o", str(tmp_path / "out"), "--layout", str(tmp_path / "mirror.csv"))
    png = (tmp_path / "out" / "remnant_map.png").read_bytes()
    assert png[:8] == PNG and png != (out / "remnant_map.png").read_bytes()


@pytest.mark.parametrize("argv, code, said", [
    (["--layout", "/etc/hostname", "/etc/hostname"], 2, "not a layout file"),
    ([], 2, "give an lcm-logger file"),
    (["/nonexistent.lcmlog"], 1, "no such file"),
    (["/etc/hostname"], 1, "no LCM events"),
    (["--can-log", "x.pcap"], 2, "a CAN log ends in"),
    (["--can-log", "/nonexistent.asc"], 1, "no such file"),
    (["--worst", "21", "/etc/hostname"], 2, "--worst"),
    (["--grid", "3y3", "/etc/hostname"], 2, "ROWSxCOLS"),
    (["-o", "/etc/hostname", "/etc/hostname"], 1, "not a directory"),
])
def test_bad_inputs_are_one_line(argv, code, said, tmp_path):
    r = remnant("report", *argv, check=False, cwd=tmp_path)
    assert r.returncode == code, r.stderr
    assert said in r.stderr and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert not list(tmp_path.iterdir())  # nothing created


def test_a_log_without_channel_telemetry_is_refused(tmp_path):
    msgs = [x for x in synthetic_run(nodes=(0,), channels=2) if x[0] != CHANNEL_TELEMETRY]
    log = write_log(tmp_path / "health.lcmlog", msgs)
    r = remnant("report", str(log), "-o", str(tmp_path / "out"), check=False)
    assert r.returncode == 1 and "no channel telemetry" in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()
    assert read_log(log, Mirror()) == len(msgs)
