"""Scale-out: a 2048-channel mirror on two buses, end to end.

vcan0 carries nodes 0..3 and vcan1 nodes 4..7 (256 channels each; node numbers are unique
across the mirror so the telemetry of both buses merges without a bus field), one
``remnant plant`` and one ``remnant telemetry`` bridge per bus. Both bridges publish into one
LCM group; one ``remnant monitor`` listens there and records it (``--record``: lcm-logger drops
under load, docs/telemetry.md), and the report is made from that one log. The mirror converges to one mirror-wide shape; the merged telemetry agrees
with a QUERY of every channel on both buses, and the plants' truth (REMNANT_TRUTH) with the
measured remnant.

:class:`TwoBusMirror` starts and stops the whole set-up; ``bench/host/bench_two_bus.py`` uses it.
Run through the VM runner, which creates vcan0 and vcan1 (``VM_VCAN``, default vcan0,vcan1):

    tests/e2e/vm/run .venv/bin/python -m pytest -q tests/e2e/test_two_bus.py
"""
from __future__ import annotations

import csv
import json
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import helpers as h
from remnant.wire import REMNANT_SCALE, ChannelState, StopReason

BUSES = {"vcan0": (0, 1, 2, 3), "vcan1": (4, 5, 6, 7)}
CHANNELS = 256
URL = "udpm://239.255.76.67:7670?ttl=0"  # its own port: the other e2e tests use 7667..7669


def mirror_targets(nodes, channels=CHANNELS) -> dict:
    """One mirror-wide shape over the mirror's global channel index (node * C + channel):
    a smooth ramp plus a ripple, within +-0.2 FS (reachable on the plant)."""
    out = {}
    total = len(nodes) * channels
    for i, n in enumerate(nodes):
        g = i * channels + np.arange(channels)
        out[n] = 0.15 * (2 * g / (total - 1) - 1) + 0.05 * np.sin(2 * np.pi * g / 256)
    return out


def bus_missing(bus: str) -> bool:
    return not Path(f"/sys/class/net/{bus}").exists()


class TwoBusMirror:
    """Plants, nodes, bridges and the recording monitor of the two-bus mirror, in ``tmp``."""

    def __init__(self, tmp: Path, *, amplifiers=CHANNELS, extra_plant=(), record=True) -> None:
        self.tmp = Path(tmp)
        self.procs: list[h.Proc] = []
        self.log = self.tmp / "mirror.lcmlog"
        self.snapshot = self.tmp / "monitor.json"
        self.monitor = None
        try:
            for k, (bus, nodes) in enumerate(BUSES.items()):
                # the plant publishes its truth (plant_truth_t) into the same LCM group
                self.procs.append(h.start_plant(bus, self.tmp / f"plant-{bus}.log", nodes=nodes, channels=CHANNELS,
                                                extra=["--seed", str(11 + k), "--lcm-url", URL, *extra_plant],
                                                ready_timeout=180))  # 2 cores shared: slow starts
                for n in nodes:
                    self.procs.append(h.start_node(bus, self.tmp / f"node{n}.log", node=n, channels=CHANNELS,
                                                   amplifiers=amplifiers, ready_timeout=60))
            self.monitor = h.Proc("monitor", h.remnant_cmd() + [
                "monitor", "--lcm-url", URL, "--refresh", "5", "--json", str(self.snapshot),
                *(["--record", str(self.log)] if record else [])], self.tmp / "monitor.log")
            self.procs.append(self.monitor)
            self.monitor.wait_for_line("remnant monitor listening", 60)
            for bus in BUSES:
                b = h.Proc(f"telemetry-{bus}", h.remnant_cmd() + ["telemetry", "--bus", bus, "--lcm-url", URL],
                           self.tmp / f"telemetry-{bus}.log")
                self.procs.append(b)
                b.wait_for_line("remnant telemetry ready", 60)
        except BaseException:
            self.close()
            raise

    def bridges(self) -> list[h.Proc]:
        return [p for p in self.procs if p.name.startswith("telemetry-")]

    def stop_telemetry(self) -> dict:
        """SIGTERM the bridges (each publishes what it had received, exits 0), then SIGINT the
        monitor (it takes what was sent, writes its snapshot and record, exits 0); the snapshot."""
        for b in self.bridges():
            assert b.stop(grace=60) == 0, b.output()[-2000:]
        self.monitor.p.send_signal(signal.SIGINT)
        assert self.monitor.p.wait(60) == 0, self.monitor.output()[-3000:]
        return json.loads(self.snapshot.read_text())

    def close(self) -> None:
        for p in reversed(self.procs):
            p.stop()


class PatientSupervisor(h.Supervisor):
    """helpers.Supervisor with 20 s for an ack or a QUERY's statuses instead of 1 s: 8 nodes,
    2 plants, 2 bridges and a monitor share the VM's CPU (and the host's 2 cores are shared)."""

    def __init__(self, *a, answer_s: float = 20.0, **kw) -> None:
        super().__init__(*a, **kw)
        self.c.timeout = answer_s
        query = self.c.query
        self.c.query = lambda node, first=0, count=0, timeout=None: query(node, first, count, timeout=answer_s)


def converge_both(targets: dict, timeout: float) -> dict:
    """One Supervisor per bus, in parallel; {node: QUERY rows} once every channel converged."""
    rows, errors = {}, []

    def one(bus, nodes):
        sup = PatientSupervisor(bus, nodes, {n: targets[n] for n in nodes})
        try:
            rows.update(sup.run(timeout))
        except BaseException as exc:  # reported by the caller
            errors.append(f"{bus}: {exc}")
        finally:
            sup.close()

    threads = [threading.Thread(target=one, args=item) for item in BUSES.items()]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    return rows


@pytest.fixture(scope="module", autouse=True)
def need_both_buses():
    missing = [b for b in BUSES if bus_missing(b)]
    if missing:
        pytest.fail(f"{', '.join(missing)} missing: run through tests/e2e/vm/run (VM_VCAN=vcan0,vcan1)",
                    pytrace=False)


from test_telemetry import multicast_route  # noqa: E402,F401  (the fixture: LCM needs the route)

pytestmark = pytest.mark.skipif(not h.node_binary().exists(),
                                reason=f"{h.node_binary()} not built (scripts/setup)")


def test_two_bus_mirror_converges_and_merges_into_one_monitor_and_report(tmp_path):
    nodes = [n for ns in BUSES.values() for n in ns]
    targets = mirror_targets(nodes)
    m = TwoBusMirror(tmp_path)
    try:
        time.sleep(0.5)  # heartbeats: the bridges know A_max
        t0 = time.monotonic()
        rows = converge_both(targets, timeout=240)
        elapsed = time.monotonic() - t0
        time.sleep(2.5)  # the plants' truth (published each second)
        for b in m.bridges():
            assert b.alive(), b.output()[-2000:]
        snap = m.stop_telemetry()
    finally:
        m.close()
    its = [r["iteration"] for rs in rows.values() for r in rs]
    print(f"two-bus mirror: {len(its)} channels converged in {elapsed:.1f} s, "
          f"iterations median {np.median(its):.0f}, max {max(its)}")

    # every channel converged, seen by a QUERY on its own bus
    assert sorted(rows) == nodes
    assert all(len(rs) == CHANNELS and all(r["stop_reason"] == StopReason.CONVERGED for r in rs)
               for rs in rows.values())

    # one monitor saw both buses: every channel, every node's health
    assert snap["channels"] == len(nodes) * CHANNELS and snap["nodes"] == nodes, snap["states"]
    assert snap["states"] == {"HOLD": len(nodes) * CHANNELS} and snap["faults"] == []
    assert [x["node"] for x in snap["health"]] == nodes
    by_query = {(n, r["channel"]): r for n, rs in rows.items() for r in rs}
    seen = {(w["node"], w["channel"]): w for w in snap["rows"]}
    assert set(seen) == set(by_query)
    for key, r in by_query.items():
        w = seen[key]
        assert (w["state"], w["stop_reason"], w["iteration"]) == \
            (ChannelState(r["state"]).name, StopReason(r["stop_reason"]).name, r["iteration"]), (key, w, r)
        assert w["error_fs"] == pytest.approx(r["error"], abs=REMNANT_SCALE), (key, w, r)
        assert w["target_fs"] == pytest.approx(targets[key[0]][key[1]], abs=REMNANT_SCALE), (key, w)
    # both plants' truth arrived for every channel; the measured remnant is it plus sensor noise
    # (the plant's default sigma 1e-4 FS: the median |difference| of a normal is 0.67 sigma)
    diff = [abs(w["truth_fs"] - w["remnant_fs"]) for w in snap["rows"] if w["truth_fs"] is not None]
    assert len(diff) == len(by_query), f"truth of {len(diff)} of {len(by_query)} channels"
    assert np.median(diff) < 2e-4 and max(diff) < 1e-3, (np.median(diff), max(diff))

    # one report from the one log of both buses
    out = tmp_path / "report"
    r = subprocess.run(h.remnant_cmd() + ["report", str(m.log), "-o", str(out), "--mode", "ramp+ripple"],
                         capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["channels"] == len(nodes) * CHANNELS and s["converged"] == len(nodes) * CHANNELS, s
    assert s["nodes"] == nodes and s["true_abs_error_fs"]["n"] == len(nodes) * CHANNELS, s
    got = {(int(x["node"]), int(x["channel"])): x for x in csv.DictReader(open(out / "channels.csv"))}
    assert set(got) == set(by_query)
    assert all(int(got[k]["iteration"]) == by_query[k]["iteration"] for k in by_query)
    for png in ("errors.png", "iterations.png", "remnant_map.png"):
        assert (out / png).stat().st_size > 10_000, png
