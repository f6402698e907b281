"""Two-bus iteration time: the 2048-channel mirror of tests/e2e/test_two_bus.py (vcan0: nodes
0..3, vcan1: nodes 4..7, 256 channels each, one plant and one telemetry bridge per bus, one
monitor and one lcm-logger on the merged LCM group), N iterations of every channel:

    tests/e2e/vm/run .venv/bin/python bench/host/bench_two_bus.py [--iterations 10] [--unpaced]

Each node: 256 amplifiers, slew 65535 V/ms, tolerance 1 LSB and an iteration cap of N, so every
channel runs exactly N iterations. Time per iteration = (START until both buses' nodes report
Active = 0 in a Heartbeat, kernel timestamps) / N; heartbeats come every 100 ms, so up to
100 ms / N late. Also prints the telemetry merged at the monitor: messages the bridges
published and the monitor received (zero loss expected), and the plants' bus load.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests" / "e2e"))
from test_two_bus import BUSES, TwoBusMirror  # noqa: E402

from remnant.can.bus import open_bus  # noqa: E402
from remnant.can.client import NodeClient, operator_filters  # noqa: E402
from remnant.can.codec import protocol  # noqa: E402
from remnant.wire import PARAMS, REMNANT_SCALE, Law  # noqa: E402


def run_bus(bus_name: str, nodes, iterations: int, t_start: threading.Barrier, out: dict) -> None:
    """Program the bus's nodes, START them together with the other bus, wait until idle."""
    p = protocol()
    bus = open_bus(bus_name, can_filters=operator_filters(p, nodes, ("CommandAck", "Heartbeat")), rcvbuf=8 << 20)
    c = NodeClient(bus, channel_name=bus_name, proto=p, timeout=2.0)
    try:
        for n in nodes:
            c.set_param(n, "slew", 65535)
            c.set_param(n, "tol", PARAMS["tol"].min)  # 1 LSB: every channel runs N iterations
            c.set_param(n, "timeout_us", 2_000_000)
            c.set_param(n, "max_iter", iterations)
            c.command(n, "SELECT_LAW", law=Law.BASELINE)
            c.command(n, "SET_TARGET_ALL", value=round(0.1 / REMNANT_SCALE))
        t_start.wait()
        t0 = time.time()
        for n in nodes:
            c.command(n, "START")
        seen_active, idle, t_idle = set(), set(), t0
        deadline = time.monotonic() + 120 + 2 * iterations
        while len(idle) < len(nodes):
            if time.monotonic() > deadline:
                raise TimeoutError(f"{bus_name}: nodes still active")
            msg = bus.recv(timeout=0.05)
            if msg is None or msg.is_error_frame:
                continue
            d = p.decode(msg, scaling=False)
            if d is None or d.name != "Heartbeat" or d.node not in nodes:
                continue
            if d.signals["Active"]:
                seen_active.add(d.node)
            elif d.node in seen_active or msg.timestamp - t0 > 0.5:
                idle.add(d.node)
                t_idle = max(t_idle, msg.timestamp)
        out[bus_name] = (t0, t_idle)
    except BaseException as exc:
        out[bus_name] = exc
    finally:
        bus.shutdown()


def udp_rcvbuf_errors() -> int:
    """The kernel's count of UDP datagrams dropped for a full receive buffer (/proc/net/snmp)."""
    rows = [ln.split() for ln in Path("/proc/net/snmp").read_text().splitlines() if ln.startswith("Udp:")]
    return int(rows[1][rows[0].index("RcvbufErrors")])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=10, help="iterations per channel (10)")
    ap.add_argument("--unpaced", action="store_true", help="plants answer at vcan speed (default: paced "
                                                           "to CAN FD 1/5 Mbit/s per bus)")
    args = ap.parse_args()
    for bus in BUSES:
        if not Path(f"/sys/class/net/{bus}").exists():
            print(f"{bus} missing: run through tests/e2e/vm/run (VM_VCAN=vcan0,vcan1)", file=sys.stderr)
            return 1
    kernel0 = udp_rcvbuf_errors()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        plant_extra = ["--unpaced"] if args.unpaced else []
        m = TwoBusMirror(tmp, extra_plant=plant_extra, record=False)
        try:
            time.sleep(0.5)
            out: dict = {}
            barrier = threading.Barrier(len(BUSES))
            threads = [threading.Thread(target=run_bus, args=(b, ns, args.iterations, barrier, out))
                       for b, ns in BUSES.items()]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            errors = [v for v in out.values() if isinstance(v, BaseException)]
            if errors:
                raise errors[0]
            snap = m.stop_telemetry()  # the bridges first: then all they published has been sent
            published = sum(int(x) for b in m.bridges()
                            for x in re.findall(r"(\d+) LCM messages", b.output())[-1:])
        finally:
            m.close()
    kernel_lost = udp_rcvbuf_errors() - kernel0
    t0 = min(v[0] for v in out.values())
    t1 = max(v[1] for v in out.values())
    per = {b: 1e3 * (v[1] - v[0]) / args.iterations for b, v in out.items()}
    received = sum(v for k, v in snap["messages"].items() if k != "REMNANT_TRUTH")  # the plants publish that
    print(f"two buses x 4 nodes x 256 channels = {snap['channels']} channels, "
          f"{'unpaced (vcan)' if args.unpaced else 'paced 1/5 Mbit/s per bus'}: {args.iterations} iterations in "
          f"{t1 - t0:.2f} s = {1e3 * (t1 - t0) / args.iterations:.1f} ms per two-bus iteration until both buses' "
          f"idle heartbeat (per bus: " + ", ".join(f"{b} {v:.1f} ms" for b, v in per.items()) + "); "
          f"telemetry: {published} LCM messages published by the 2 bridges, {received} received by the monitor "
          f"({published - received} lost; UDP receive-buffer drops counted by the kernel: {kernel_lost}, "
          f"rmem_default {Path('/proc/sys/net/core/rmem_default').read_text().strip()} B), "
          f"{snap['undecodable']} undecodable; states {snap['states']}, stopped {snap['stopped']}"
          + (f", fault causes {dict(Counter(f['cause'] or 'not reported' for f in snap['faults']))}"
             if snap["faults"] else ""))
    print(json.dumps({"per_iteration_ms": 1e3 * (t1 - t0) / args.iterations, "per_bus_ms": per,
                      "published": published, "received": received, "kernel_rcvbuf_drops": kernel_lost}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
