"""Process management and traffic helpers of the end-to-end tests (and bench/host).

* :func:`start_plant`, :func:`start_node`, :func:`start_logger`: start ``remnant plant``,
  ``remnant-node`` and ``remnant log`` as subprocesses (own process group, output to a file), wait
  until they are ready (a ready line, or the node's first Heartbeat) and return a :class:`Proc`.
* :class:`Proc`: ``stop()`` (SIGTERM, then SIGKILL after a grace period) and ``kill()``; always
  used through ``with`` or a fixture so nothing is left running.
* :class:`NodeEmulator`: sends DriveSegments like a firmware node (reset, 0, pulse, 0 + measure
  per channel; voltages as fractions of A_max, as the wire carries them) and collects the
  Measurements: exercises the plant before/without the node binary.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from remnant.demo import signal_group, stop_group
from remnant.wire import AFRAC_SCALE, NODE_MASK, StopReason

ROOT = Path(__file__).resolve().parents[2]
PYTHON = os.environ.get("REMNANT_PYTHON", sys.executable)


def remnant_cmd() -> list[str]:
    return [PYTHON, "-m", "remnant"]


def node_binary() -> Path:
    p = os.environ.get("REMNANT_NODE")
    if p:
        return Path(p)
    return ROOT / "build" / "firmware" / "port" / "linux" / "remnant-node"


class Proc:
    """A started subprocess in its own process group, output in ``log``."""

    def __init__(self, name: str, argv: list[str], log: Path, env=None) -> None:
        self.name = name
        self.argv = argv
        self.log = Path(log)
        self.log.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.log, "ab")
        self._start = self._fh.tell()  # wait_for_line looks at this run's output only
        self.p = subprocess.Popen(argv, stdout=self._fh, stderr=subprocess.STDOUT,
                                  stdin=subprocess.DEVNULL, start_new_session=True,
                                  env=env if env is not None else os.environ.copy())

    @property
    def pid(self) -> int:
        return self.p.pid

    def alive(self) -> bool:
        return self.p.poll() is None

    def output(self) -> str:
        if not self._fh.closed:
            self._fh.flush()
        try:
            return self.log.read_text(errors="replace")
        except OSError:
            return ""

    def new_output(self) -> str:
        """Output of this process (not of earlier runs appended to the same log)."""
        if not self._fh.closed:
            self._fh.flush()
        try:
            with open(self.log, "rb") as f:
                f.seek(self._start)
                return f.read().decode(errors="replace")
        except OSError:
            return ""

    def wait_for_line(self, text: str, timeout: float = 20.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.new_output():
                return
            if not self.alive():
                raise RuntimeError(f"{self.name} exited with {self.p.returncode} before '{text}':\n"
                                   f"{self.new_output()[-3000:]}")
            time.sleep(0.05)
        self.stop()
        raise TimeoutError(f"{self.name} not ready ('{text}') within {timeout} s:\n{self.output()[-3000:]}")

    def stop(self, grace: float = 5.0) -> int | None:
        """SIGTERM the process (group), SIGKILL after ``grace`` s; returns the exit code."""
        stop_group(self.p, grace)
        self._fh.close() if not self._fh.closed else None
        return self.p.returncode

    def kill(self) -> None:
        if self.p.poll() is None:
            signal_group(self.p, signal.SIGKILL)
            self.p.wait(5)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


def start_plant(bus: str, log: Path, *, nodes=(0,), channels=256, extra=(), ready_timeout=30.0) -> Proc:
    argv = remnant_cmd() + ["plant", "--bus", bus, "--nodes", ",".join(map(str, nodes)),
                            "--channels-per-node", str(channels), *extra]
    p = Proc("plant", argv, log)
    p.wait_for_line("remnant plant ready", ready_timeout)
    return p


def start_logger(bus: str, out: Path, log: Path, *, extra=()) -> Proc:
    p = Proc("log", remnant_cmd() + ["log", "--bus", bus, "-o", str(out), *extra], log)
    p.wait_for_line("remnant log ready", 20.0)
    return p


def start_node(bus: str, log: Path, *, node=0, channels=256, table: Path | None = None,
               tick_us=1000, amplifiers=None, binary: Path | None = None, extra=(),
               ready_timeout=10.0) -> Proc:
    """Start ``remnant-node`` and wait for its first Heartbeat (``table`` None: the node's
    built-in uniform table)."""
    binary = Path(binary or node_binary())
    if not binary.exists():
        raise FileNotFoundError(f"node binary {binary} missing (build it: cmake --build build)")
    argv = [str(binary), "--bus", bus, "--node", str(node), "--channels", str(channels),
            "--tick-us", str(tick_us), "-v", *extra]
    if table is not None:
        argv += ["--table", str(table)]
    if amplifiers is not None:
        argv += ["--amplifiers", str(amplifiers)]
    p = Proc(f"node{node}", argv, log)
    wait_heartbeat(bus, node, ready_timeout, proc=p)
    return p


def wait_heartbeat(bus: str, node: int, timeout: float, proc: Proc | None = None) -> dict:
    from remnant.can.bus import kernel_filters, open_bus
    from remnant.can.codec import protocol

    p = protocol()
    b = open_bus(bus, can_filters=kernel_filters([p.base("Heartbeat")], nodes=[node]))
    try:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if proc is not None and not proc.alive():
                raise RuntimeError(f"{proc.name} exited with {proc.p.returncode}:\n{proc.output()[-3000:]}")
            m = b.recv(timeout=0.1)
            if m is not None:
                return p.decode(m).signals
        if proc is not None:
            proc.stop()
        raise TimeoutError(f"no heartbeat from node {node} on {bus} within {timeout} s"
                           + (f":\n{proc.output()[-3000:]}" if proc else ""))
    finally:
        b.shutdown()


class NodeEmulator:
    """Drives the plant like firmware nodes: per iteration and channel the four segments
    (reset to -A_max, 0, pulse to A, 0 with Measure=1), 15 segments a frame, ordered so the
    measure segments of 15 channels share a frame; waits for every measurement."""

    def __init__(self, bus_name: str, nodes=(0,), channels=256, a_max=400.0, paced_tx: bool = False) -> None:
        from remnant.can.bus import RawSender, kernel_filters, open_bus
        from remnant.can.codec import protocol

        self.p = protocol()
        self.nodes = list(nodes)
        self.C = channels
        self.a_max = a_max
        filters = kernel_filters([self.p.base("Measurements")], nodes=self.nodes)
        self.bus = open_bus(bus_name, can_filters=filters, rcvbuf=8 << 20)
        self.tx = RawSender(self.bus)
        self.drive = self.p.fast("DriveSegments")
        self.meas = self.p.fast("Measurements")
        self.seq = {n: 0 for n in self.nodes}
        self.raw_per_volt = 1 / (AFRAC_SCALE * a_max)  # the plant must run with the same A_max
        self.rscale = self.meas.slot_scale("Remnant")

    def close(self) -> None:
        self.bus.shutdown()

    def iteration(self, amplitudes: dict, timeout: float = 10.0) -> tuple[dict, float]:
        """One iteration of every node's channels: ``amplitudes[node]`` = array of A (V).
        Returns ({node: remnant array}, seconds)."""
        import numpy as np
        from remnant.can.bus import pack_fd, recv_records

        t0 = time.monotonic()
        want = 0
        for n in self.nodes:
            A = amplitudes[n]
            chans = np.arange(self.C)
            segs = []
            for c in chans:
                segs.append((int(c), 0, int(round(-self.a_max * self.raw_per_volt))))
            for c in chans:
                segs.append((int(c), 0, 0))
            for c in chans:
                segs.append((int(c), 0, int(round(A[c] * self.raw_per_volt))))
            for c in chans:
                segs.append((int(c), 1, 0))
            want += len(chans)
            for i in range(0, len(segs), 15):
                chunk = segs[i:i + 15]
                data = self.drive.pack({"Count": len(chunk), "Seq": self.seq[n], "Slew": 1000}, chunk)
                self.seq[n] = (self.seq[n] + 1) & 0xFF
                self.tx.send_raw(pack_fd(self.p.frame_id("DriveSegments", n), data))
        got = {n: np.full(self.C, np.nan) for n in self.nodes}
        have = 0
        deadline = time.monotonic() + timeout
        while have < want:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"{have} of {want} measurements within {timeout} s")
            for rec in recv_records(self.bus.socket, left):
                can_id = int.from_bytes(rec[:4], "little")
                hdr, slots = self.meas.unpack(rec[8:72])
                for ch, raw in slots:
                    got[can_id & NODE_MASK][ch] = raw * self.rscale
                    have += 1
        return got, time.monotonic() - t0


def build_table(out: Path) -> Path | None:
    """``remnant table build`` into ``out`` (None when the command does not exist yet)."""
    from remnant.cli import command_modules

    if "table" not in command_modules():
        return None
    r = subprocess.run(remnant_cmd() + ["table", "build", "--weights", "uniform", "--a-max", "400",
                                        "-o", str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return out


class Supervisor:
    """Host side of a run that survives restarts: sets law + targets, STARTs, watches the
    heartbeats and re-sends law + targets + START when a node restarted (uptime went back) and
    CLEAR_FAULT + START when channels faulted (e.g. the plant was away), until every channel of
    every node has converged."""

    def __init__(self, bus_name: str, nodes, targets: dict, law: str = "safe_secant",
                 measurement_timeout_us: int | None = None) -> None:
        from remnant.can.bus import open_bus
        from remnant.can.client import NodeClient, operator_filters
        from remnant.can.codec import protocol
        from remnant.commands._operator import LAWS

        self.p = protocol()
        self.nodes = list(nodes)
        self.targets = targets
        self.law = LAWS[law]
        self.bus = open_bus(bus_name, can_filters=operator_filters(self.p, self.nodes), rcvbuf=8 << 20)
        self.c = NodeClient(self.bus, channel_name=bus_name, proto=self.p, timeout=1.0)
        self.uptime = {}
        self.restarts = {n: 0 for n in self.nodes}
        self.recoveries = 0
        self.timeout_us = measurement_timeout_us  # None: the node's default (the schema's)

    def close(self):
        self.bus.shutdown()

    def program(self, node):
        if self.timeout_us is not None:
            self.c.set_param(node, "timeout_us", self.timeout_us)
        self.c.command(node, "SELECT_LAW", law=self.law)
        self.c.set_targets(node, list(enumerate(float(v) for v in self.targets[node])))
        self.c.command(node, "START")

    def start(self):
        for n in self.nodes:
            self.program(n)

    def poll(self, seconds: float, on_tick=None) -> dict:
        """Watch heartbeats for ``seconds``; returns the last heartbeat per node."""
        last = {}
        end = time.monotonic() + seconds
        for d in self.c.frames(end):
            if d.name != "Heartbeat" or d.node not in self.nodes:
                continue
            up = d.signals["UptimeMs"]
            if d.node in self.uptime and up < self.uptime[d.node]:
                self.restarts[d.node] += 1
                self.uptime[d.node] = up
                self.program(d.node)  # a new node process: it lost targets and law
                continue
            self.uptime[d.node] = up
            last[d.node] = d.signals
        return last

    def run(self, timeout: float, on_tick=None) -> dict:
        """Until every channel converged; returns {node: [status rows]}."""
        t0 = time.monotonic()
        self.start()
        time.sleep(0.3)
        while time.monotonic() - t0 < timeout:
            if on_tick:
                on_tick(time.monotonic() - t0)
            hb = self.poll(0.35)
            if set(hb) != set(self.nodes) or any(h["Active"] for h in hb.values()):
                continue
            rows = {n: self.c.query(n, 0, 0, timeout=1.0) for n in self.nodes}
            bad = {n: [r for r in rs if r["stop_reason"] != StopReason.CONVERGED]
                   for n, rs in rows.items()}
            if not any(bad.values()):
                return rows
            for n, rs in bad.items():
                if rs:
                    self.recoveries += 1
                    self.c.command(n, "CLEAR_FAULT")
                    self.c.command(n, "START")
            time.sleep(0.3)
        raise TimeoutError(f"not converged within {timeout} s (restarts {self.restarts}, "
                           f"recoveries {self.recoveries})")
