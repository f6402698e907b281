"""The fault suite over vcan (issue 10 item 12): the plant killed and restarted, the plant frozen
(SIGSTOP) for 3 s, a second node with the same number, a stray sender against a node with a key,
the node killed and restarted with --state, a flood of 20 000 commands, a cangen flood during a
run, the bus down and up, 3 000 forged measurements. Each checks: the node does not crash, the
fault is visible (NodeError with its code, the channel's fault_cause by GET_PARAM, the refusal
of START, the heartbeat), nothing is driven by what should be refused, and it recovers
(CLEAR_FAULT + START converges) once the fault is gone. A summary line is printed at the end.
Then the host side: `remnant status` and `remnant run` naming a second sender of one node's
heartbeat, `remnant run --log --telemetry` with the bus down for 1 s, and the faulty link: the
node on vcan0, the plant on vcan1 and `python -m remnant.relay` between them dropping,
duplicating, reordering or corrupting a share of the drive and measurement frames (each: the
plant's unsafe_segments 0, recovery once the link is sound, the log on vcan0 holding every frame
the relay took from or put on it). The summary line: faults tried, survived, unsafe segments,
link faults the node could not see, and the fuzz figures of the last bench/fuzz/run-long."""
from __future__ import annotations

import os
import random
import re
import signal
import struct
import time
from collections import Counter

import can
import numpy as np
import pytest

import helpers as h
from remnant.can.bus import open_bus
from remnant.can.client import NodeClient, Rejected
from remnant.can.codec import protocol
from remnant.wire import Error, PARAMS, ChannelState, StopReason

pytestmark = pytest.mark.skipif(not h.node_binary().exists(),
                                reason=f"{h.node_binary()} not built (scripts/setup)")

CH = 16
RESULTS: list[tuple[str, bool]] = []
UNSAFE: list[int] = []  # the plant's unsafe_segments of every run that reported them
INVISIBLE: list[str] = []  # link faults the node survived without seeing them


@pytest.fixture(scope="module", autouse=True)
def summary():
    yield
    survived = sum(ok for _, ok in RESULTS)
    print(f"\nfault suite: {len(RESULTS)} faults tried, {survived} survived "
          f"({', '.join(n for n, ok in RESULTS if ok)}); unsafe segments {sum(UNSAFE)} "
          f"(plant summaries of {len(UNSAFE)} runs)"
          + (f"; not visible to the node: {', '.join(INVISIBLE)}" if INVISIBLE else "")
          + f"; fuzz: {fuzz_figures()}")


FUZZ_SUMMARY = h.ROOT / "build-fuzz-long" / "summary.txt"


def fuzz_figures() -> str:
    """Executions and findings per target of the last bench/fuzz/run-long (its summary file)."""
    try:
        lines = FUZZ_SUMMARY.read_text().split("\n")
    except OSError:
        return f"not run ({FUZZ_SUMMARY} absent: bench/fuzz/run-long writes it)"
    rows = [ln.split() for ln in lines if " executions " in ln]
    return ", ".join(f"{r[0]} {int(r[1]):,} executions {r[5]} findings" for r in rows) or "no figures"


@pytest.fixture
def client(vcan):
    bus = open_bus(vcan, rcvbuf=8 << 20)
    c = NodeClient(bus, channel_name=vcan, proto=protocol(), timeout=2.0)
    yield c
    bus.shutdown()


def targets(c: NodeClient, node: int = 0) -> None:
    rng = np.random.default_rng(1)
    c.set_targets(node, [(i, float(t)) for i, t in enumerate(rng.uniform(-0.2, 0.2, CH))])


def node_errors(c: NodeClient, seconds: float, node: int = 0) -> list[dict]:
    out = []
    for d in c.frames(time.monotonic() + seconds, {"NodeError"}):
        if d.node == node:
            out.append(d.signals)
    return out


def converge(c: NodeClient, timeout: float = 60.0, node: int = 0) -> list[dict]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        rows = c.query(node)
        if not any(ChannelState.RESET <= r["state"] <= ChannelState.UPDATE for r in rows):
            return rows
        time.sleep(0.5)
    return c.query(node)


def all_converged(rows, tol: float = PARAMS["tol"].default) -> bool:
    return len(rows) == CH and all(r["stop_reason"] == StopReason.CONVERGED and abs(r["error"]) <= tol
                                   for r in rows)


def recover(c: NodeClient) -> list[dict]:
    c.command(0, "CLEAR_FAULT")
    ack = c.command(0, "START")
    assert ack.detail == CH  # every channel started again
    return converge(c)


def plant_loss(vcan, tmp_path, table, procs, client, how: str) -> None:
    plant = h.start_plant(vcan, tmp_path / "plant.log", nodes=(0,), channels=CH)
    procs.append(plant)
    node = h.start_node(vcan, tmp_path / "node.log", node=0, channels=CH, table=table, amplifiers=4)
    procs.append(node)
    targets(client)
    client.set_param(0, "slew", 5)  # slow ramps: the run is still going when the plant goes
    client.command(0, "START")
    time.sleep(0.3)
    if how == "kill":
        plant.kill()
    else:
        os.killpg(plant.pid, signal.SIGSTOP)
    errs = node_errors(client, 3.0)
    codes = {e["Code"] for e in errs}
    assert Error.MEASUREMENTS_STOPPED in codes, errs
    rows = client.query(0)
    assert all(r["state"] in (ChannelState.FAULT, ChannelState.HOLD, ChannelState.IDLE) for r in rows), rows
    faulted = [r["channel"] for r in rows if r["state"] == ChannelState.FAULT]
    assert faulted
    causes = {client.get_param_raw(0, "fault_cause", ch) for ch in faulted}
    assert causes <= {Error.MEASUREMENTS_STOPPED, Error.MEASUREMENT_TIMEOUT}, causes
    assert all(client.get_param_raw(0, "v_now", ch) == 0 for ch in range(CH))  # parked at 0 V
    with pytest.raises(Rejected) as e:
        client.command(0, "START")
    assert e.value.result == Error.CHANNELS_FAULTED and e.value.detail == len(faulted)
    client.set_param(0, "slew", 100)
    if how == "kill":
        procs.append(h.start_plant(vcan, tmp_path / "plant2.log", nodes=(0,), channels=CH))
    else:
        os.killpg(plant.pid, signal.SIGCONT)
    assert all_converged(recover(client))
    assert node.alive()


def test_plant_killed_and_restarted(vcan, tmp_path, table, procs, client):
    try:
        plant_loss(vcan, tmp_path, table, procs, client, "kill")
    except BaseException:
        RESULTS.append(("plant kill", False))
        raise
    RESULTS.append(("plant kill", True))


def test_plant_frozen_3s(vcan, tmp_path, table, procs, client):
    try:
        plant_loss(vcan, tmp_path, table, procs, client, "stop")
    except BaseException:
        RESULTS.append(("plant SIGSTOP", False))
        raise
    RESULTS.append(("plant SIGSTOP", True))


def test_duplicate_node_number(vcan, tmp_path, table, procs, client):
    ok = False
    try:
        procs.append(h.start_plant(vcan, tmp_path / "plant.log", nodes=(0,), channels=CH))
        node = h.start_node(vcan, tmp_path / "node.log", node=0, channels=CH, table=table)
        procs.append(node)
        targets(client)
        hb = can.Message(arbitration_id=0x700, data=bytes(20), is_extended_id=False, is_fd=True,
                         bitrate_switch=True)
        for _ in range(5):  # another "node 0" beating for half a second
            client.bus.send(hb)
            time.sleep(0.1)
        errs = node_errors(client, 0.5)
        assert any(e["Code"] == Error.DUPLICATE_NODE for e in errs), errs
        with pytest.raises(Rejected) as e:
            client.command(0, "START")
        assert e.value.result == Error.DUPLICATE_NODE
        assert all(r["state"] == ChannelState.IDLE for r in client.query(0))
        time.sleep(3.5)  # the duplicate is gone: the node drives again
        client.command(0, "START")
        assert all_converged(converge(client))
        assert node.alive()
        ok = True
    finally:
        RESULTS.append(("duplicate node", ok))


def test_stray_sender_cannot_move_a_keyed_node(vcan, tmp_path, table, procs, client):
    """A node with --key-file: only signed commands move it; a sender without the key, a changed
    bit and a replayed frame are refused; reads and ABORT work for anyone."""
    ok = False
    try:
        key_file = tmp_path / "node.key"
        key_file.write_text(os.urandom(16).hex() + "\n")
        procs.append(h.start_plant(vcan, tmp_path / "plant.log", nodes=(0,), channels=CH))
        node = h.start_node(vcan, tmp_path / "node.log", node=0, channels=CH, table=table,
                            extra=["--key-file", str(key_file)])
        procs.append(node)
        stray = NodeClient(client.bus, channel_name=vcan, proto=client.p, timeout=2.0, key=None)
        for attempt in (lambda: stray.command(0, "START"),
                        lambda: stray.set_param(0, "slew", 9000),
                        lambda: stray.set_targets(0, [(0, 0.1)])):
            with pytest.raises(Rejected) as e:
                attempt()
            assert e.value.result == Error.NOT_AUTHENTICATED
        assert len(stray.query(0)) == CH  # reads need no key
        wrong = NodeClient(client.bus, channel_name=vcan, proto=client.p, timeout=2.0, key=bytes(16))
        with pytest.raises(Rejected) as e:
            wrong.command(0, "START")
        assert e.value.result == Error.BAD_MAC
        signed = NodeClient(client.bus, channel_name=vcan, proto=client.p, timeout=2.0,
                            key=bytes.fromhex(key_file.read_text().strip()))
        targets(signed)
        # a recorded SecuredCommand sent again: refused as a replay
        sent = []
        real_send = signed._send_secured
        signed._send_secured = lambda *a: (sent.append(a), real_send(*a))[1]
        signed.command(0, "SET_TARGET_ALL", channel_first=0, channel_count=1, value=100000)
        signed._send_secured = real_send
        node_id, name, header, slots = sent[0]
        lay = signed.p.fast(name)
        can_id = signed.p.frame_id(name, node_id)
        header = {**header, "Mac": 0}
        from remnant.can.client import mac
        header["Mac"] = mac(signed.key, can_id, lay.pack(header, slots))
        client.bus.send(can.Message(arbitration_id=can_id, data=lay.pack(header, slots), is_extended_id=False,
                                    is_fd=True, bitrate_switch=True))
        acks = [d.signals for d in client.frames(time.monotonic() + 1.0, {"CommandAck"}) if d.node == 0]
        assert any(a["Seq"] == header["Seq"] and a["Result"] == Error.REPLAYED for a in acks), acks
        targets(signed)
        ack = signed.command(0, "START")
        assert ack.detail == CH
        assert all_converged(converge(signed))
        assert node.alive()
        ok = True
    finally:
        RESULTS.append(("stray sender vs key", ok))


def test_node_killed_and_restarted_with_state(vcan, tmp_path, table, procs, client):
    """SIGKILL of a converged node; restarted with the same --state it restores targets and
    parameters, verifies every channel with a measurement only (no drive voltage but 0 V) and
    holds them all, the remnant having outlived the node."""
    ok = False
    try:
        state = tmp_path / "node.state"
        procs.append(h.start_plant(vcan, tmp_path / "plant.log", nodes=(0,), channels=CH))
        node = h.start_node(vcan, tmp_path / "node.log", node=0, channels=CH, table=table,
                            extra=["--state", str(state)])
        procs.append(node)
        client.set_param(0, "tol", 1.5e-3)
        targets(client)
        client.command(0, "START")
        before = converge(client)
        assert all_converged(before, 1.5e-3)
        time.sleep(0.5)  # the state file is written within 0.2 s of a change
        node.kill()
        text = state.read_text()
        assert text.startswith(f"remnant-state 1 channels {CH}\n") and text.count("engaged 1") == CH
        drive_bus = open_bus(vcan, can_filters=[{"can_id": 0x100, "can_mask": 0x7FF}])
        try:
            node2 = h.start_node(vcan, tmp_path / "node2.log", node=0, channels=CH, table=table,
                                 extra=["--state", str(state)])
            procs.append(node2)
            time.sleep(1.5)
            volts = []
            while (m := drive_bus.recv(timeout=0.05)) is not None:
                lay = client.p.fast("DriveSegments")
                hdr, slots = lay.unpack(bytes(m.data))
                volts += [sl[2] for sl in slots[:hdr["Count"]]]
        finally:
            drive_bus.shutdown()
        assert volts and all(v == 0 for v in volts), volts[:20]  # readings only, no pulse
        after = client.query(0)
        assert all(r["state"] == ChannelState.HOLD and r["stop_reason"] == StopReason.CONVERGED
                   for r in after), after
        assert abs(client.get_param(0, "tol", 3) - 1.5e-3) < 1e-6
        want = {i: t for i, t in enumerate(np.random.default_rng(1).uniform(-0.2, 0.2, CH))}
        assert all(abs(client.get_param(0, "target", i) - want[i]) < 1e-5 for i in (0, CH - 1))
        assert node2.alive()
        ok = True
    finally:
        RESULTS.append(("node kill + --state restart", ok))


def test_command_flood_answered_or_counted(vcan, tmp_path, procs, client):
    """20 000 GET_PARAM frames sent unpaced: the node receives each one or counts it as dropped
    (the kernel's SO_RXQ_OVFL count goes into its dropped count and Heartbeat.FramesDropped), and
    answers every one it received (its own counters, printed at exit with -v: a listener in
    Python loses acks in its own socket queue, so acks seen on the bus are not the measure)."""
    import re

    ok = False
    try:
        node = h.start_node(vcan, tmp_path / "node.log", node=0, channels=CH)
        procs.append(node)
        from remnant.can.bus import send_message
        from remnant.wire import ParamId

        n = 20000
        data = bytes([9, 0, 0, 0, 1, 0, 0, int(ParamId.A_MAX), 0, 0, 0, 0])  # GET_PARAM a_max, node
        msg = can.Message(arbitration_id=0x020, data=data, is_extended_id=False, is_fd=True,
                          bitrate_switch=True)
        for _ in range(n):
            send_message(client.bus, msg)
        hb = client.heartbeat(0, timeout=3.0)
        time.sleep(1.0)  # the node drains its queue
        assert node.alive()
        node.stop()
        line = re.search(r"rx (\d+) tx (\d+) .* dropped (\d+)", node.output())
        assert line, node.output()[-2000:]
        rx, tx, dropped = map(int, line.groups())
        assert rx + dropped >= n, (rx, dropped)
        assert tx >= rx  # one CommandAck per command received, plus heartbeats
        assert hb["FramesDropped"] <= dropped
        print(f"flood: {n} sent, node received {rx}, sent {tx}, counted {dropped} dropped")
        ok = True
    finally:
        RESULTS.append(("command flood", ok))


def test_cangen_flood_during_a_run(vcan, tmp_path, table, procs, client):
    """Random frames (cangen, any identifier, FD) during a run: no crash, the run converges."""
    import shutil
    import subprocess

    ok = False
    try:
        if shutil.which("cangen") is None:
            pytest.skip("cangen (can-utils) not installed")
        procs.append(h.start_plant(vcan, tmp_path / "plant.log", nodes=(0,), channels=CH))
        node = h.start_node(vcan, tmp_path / "node.log", node=0, channels=CH, table=table)
        procs.append(node)
        targets(client)
        gen = subprocess.Popen(["cangen", vcan, "-f", "-b", "-g", "0.2", "-n", "5000"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            client.command(0, "START")
            rows = converge(client)
        finally:
            gen.kill()
            gen.wait()
        assert node.alive()
        assert all(r["state"] in (ChannelState.HOLD, ChannelState.FAULT) for r in rows)
        good = [r for r in rows if r["stop_reason"] == StopReason.CONVERGED and abs(r["error"]) <= PARAMS["tol"].default]
        assert len(good) >= CH - 1, rows  # a random frame may fault one (a forged SENSOR_LOST)
        ok = True
    finally:
        RESULTS.append(("cangen flood", ok))


def test_bus_down_and_up(vcan, tmp_path, table, procs, client):
    """The interface goes down for 1 s during a run: the node stays up, its heartbeat comes back,
    channels left waiting are faulted with their cause or finish, and clear + start converges."""
    import shutil
    import subprocess

    ok = False
    try:
        if shutil.which("ip") is None or os.geteuid() != 0:
            pytest.skip("needs ip(8) and root (the VM of tests/e2e/vm/run)")
        plant = h.start_plant(vcan, tmp_path / "plant.log", nodes=(0,), channels=CH)
        procs.append(plant)
        node = h.start_node(vcan, tmp_path / "node.log", node=0, channels=CH, table=table, amplifiers=4)
        procs.append(node)
        client.set_param(0, "slew", 5)
        targets(client)
        client.command(0, "START")
        time.sleep(0.3)
        subprocess.run(["ip", "link", "set", vcan, "down"], check=True)
        time.sleep(1.0)
        subprocess.run(["ip", "link", "set", vcan, "up"], check=True)
        time.sleep(2.0)  # measurements lost while down: the node faults what waited for them
        assert node.alive(), node.output()[-2000:]
        for attempt in range(3):  # our own socket reports the ENETDOWN it saw once
            try:
                client.heartbeat(0, timeout=2.0)
                break
            except can.CanOperationError:
                if attempt == 2:
                    raise
        if not plant.alive():  # the plant's own survival is its own test
            procs.append(h.start_plant(vcan, tmp_path / "plant2.log", nodes=(0,), channels=CH))
        client.set_param(0, "slew", 100)
        converge(client)  # the run that saw the gap ends (held, capped or faulted) first
        client.command(0, "CLEAR_FAULT")
        assert client.command(0, "START").detail == CH  # every channel afresh
        rows = converge(client)
        assert all_converged(rows), [r for r in rows if r["stop_reason"] != StopReason.CONVERGED
                                     or abs(r["error"]) > PARAMS["tol"].default] + [plant.alive()]
        ok = True
    finally:
        RESULTS.append(("bus down/up", ok))


def test_forged_measurements_never_act(vcan, tmp_path, table, procs, client):
    ok = False
    try:
        procs.append(h.start_plant(vcan, tmp_path / "plant.log", nodes=(0,), channels=CH))
        node = h.start_node(vcan, tmp_path / "node.log", node=0, channels=CH, table=table)
        procs.append(node)
        targets(client)
        client.command(0, "START")
        before = converge(client)
        assert all_converged(before)
        rng = random.Random(7)
        for k in range(3000):  # channel 0, far off its target, any Seq
            remnant = -400000  # raw Q11.20, -0.38 FS
            slot = (0 & 0x3FF) | ((remnant & 0x3FFFFF) << 10)
            data = struct.pack("<BB", 1, rng.randrange(256)) + struct.pack("<I", slot) + bytes(58)
            client.bus.send(can.Message(arbitration_id=0x110, data=data, is_extended_id=False,
                                        is_fd=True, bitrate_switch=True))
            if k % 200 == 0:
                time.sleep(0.01)
        time.sleep(0.5)
        after = client.query(0)
        assert [(r["state"], r["iteration"]) for r in after] == \
            [(r["state"], r["iteration"]) for r in before]
        assert node.alive()
        ok = True
    finally:
        RESULTS.append(("3000 forged measurements", ok))


class FakeHeartbeats:
    """Another sender of node 0's Heartbeat (a copy of the real node's with its own uptime,
    from 10 ms), every 100 ms on its own socket, in a thread."""

    def __init__(self, vcan: str, client: NodeClient, node: int = 0) -> None:
        import threading

        self.signals = dict(client.heartbeat(node, timeout=2.0))
        self.node = node
        self.proto = client.p
        self.bus = open_bus(vcan)
        self.halt = threading.Event()
        self.sent = 0
        self.thread = threading.Thread(target=self._beat, daemon=True)
        self.thread.start()

    def _beat(self) -> None:
        while not self.halt.wait(0.1):
            sig = {**self.signals, "UptimeMs": 10 + 100 * self.sent}
            self.bus.send(self.proto.encode("Heartbeat", self.node, sig, scaling=False))
            self.sent += 1

    def close(self) -> None:
        self.halt.set()
        self.thread.join(2)
        self.bus.shutdown()


def test_host_names_a_duplicate_node(vcan, tmp_path, table, procs, client):
    """Two senders of node 0's heartbeat: `remnant status` says so in one line (exit 1), and so
    does `remnant run` (its own node 0 plus the stray one); without the stray one both work."""
    import subprocess

    ok = False
    try:
        node = h.start_node(vcan, tmp_path / "node.log", node=0, channels=CH, table=table)
        procs.append(node)
        status = h.remnant_cmd() + ["status", "--bus", vcan, "--node", "0", "--json"]
        r = subprocess.run(status, capture_output=True, text=True, timeout=60)
        assert r.returncode == 0 and r.stdout.count("\n") == CH, r.stderr
        fake = FakeHeartbeats(vcan, client)
        try:
            time.sleep(0.5)
            r = subprocess.run(status, capture_output=True, text=True, timeout=60)
            assert r.returncode == 1, (r.returncode, r.stdout, r.stderr)
            lines = r.stderr.strip().splitlines()
            assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
            assert lines[0].startswith("remnant: error: two senders of node 0's heartbeat"), lines
            node.stop()  # `remnant run` starts its own node 0: the stray one still beats
            rr = subprocess.run(h.remnant_cmd() + ["run", "--bus", vcan, "-o", str(tmp_path / "run"),
                                                   "--channels", str(CH)],
                                capture_output=True, text=True, timeout=120)
            assert rr.returncode == 1 and "Traceback" not in rr.stderr, rr.stderr[-3000:]
            err = [ln for ln in rr.stderr.splitlines() if ln.startswith("remnant: error:")]
            assert len(err) == 1 and "two senders of node 0's heartbeat" in err[0], rr.stderr[-3000:]
            assert fake.sent > 5
        finally:
            fake.close()
        ok = True
    finally:
        RESULTS.append(("duplicate node (host)", ok))


def error_frames(path) -> list[int]:
    """Positions of the error frames in a python-can log file (the logger's gap markers)."""
    return [i for i, m in enumerate(can.LogReader(str(path))) if m.is_error_frame]


def test_bus_down_and_up_during_remnant_run(vcan, tmp_path):
    """`remnant run --log --telemetry` with the interface down for 1 s during the run: the run,
    its logger and its telemetry bridge each say so in one line and carry on; no traceback; the
    run ends with its summary; the log has the gap (two error frames) with frames after it; the
    plant saw no unsafe segment."""
    import json
    import subprocess

    ok = False
    try:
        if os.geteuid() != 0:
            pytest.skip("needs root for ip link (the VM of tests/e2e/vm/run)")
        root = tmp_path / "run"
        run = h.Proc("run", h.remnant_cmd() + ["run", "--bus", vcan, "-o", str(root), "--channels", "64",
                                               "--amplifiers", "1", "--log", "--telemetry",
                                               "--timeout", "90"], tmp_path / "run.out")
        try:
            run.wait_for_line("START", 90)
            time.sleep(0.3)
            subprocess.run(["ip", "link", "set", vcan, "down"], check=True)
            time.sleep(1.0)
            subprocess.run(["ip", "link", "set", vcan, "up"], check=True)
            rc = run.p.wait(timeout=150)
        finally:
            run.stop()
        text = run.output()
        assert rc in (0, 1) and "Traceback" not in text, text[-3000:]
        assert f"remnant: bus {vcan} is down" in text and f"bus {vcan} is back up after" in text, text[-3000:]
        folder = (root / "latest").resolve()
        assert (folder / "summary.json").exists(), text[-3000:]
        summary = json.loads((folder / "summary.json").read_text())
        UNSAFE.append(summary["plant"]["unsafe_segments"])
        assert summary["plant"]["unsafe_segments"] == 0, summary["plant"]
        for name, who in (("log.out", "remnant log"), ("telemetry.log", "remnant telemetry")):
            out = (folder / name).read_text()
            assert f"{who}: bus {vcan} is back up after" in out and "Traceback" not in out, (name, out[-2000:])
        marks = error_frames(folder / "run.blf")
        frames = sum(1 for _ in can.LogReader(str(folder / "run.blf")))
        assert len(marks) == 2 and frames > marks[1] + 10, (marks, frames)  # recorded on after the gap
        print(f"bus down during run: exit {rc}, {summary.get('converged_true', summary.get('converged_node'))} "
              f"converged, {frames} frames logged, gap at {marks}")
        ok = True
    finally:
        RESULTS.append(("bus down/up during remnant run", ok))


PLANT_BUS = os.environ.get("REMNANT_VCAN2", "vcan1")
#: (fault, share, direction): the relay's faults between the node (vcan0) and the plant (vcan1);
#: corruption only towards the node: a corrupted drive frame would be the relay's voltage, not
#: the node's (the CAN CRC stops it on a real bus); the node must survive any measurement.
VISIBLE_TO_NODE = {"drop", "duplicate"}
LINK_FAULTS = [("drop", 0.1, "both"), ("duplicate", 0.2, "both"), ("reorder", 0.3, "both"),
               ("corrupt", 0.5, "node")]


def log_frames(path, proto) -> Counter:
    """Frames of a python-can log by message name ('error' for error frames), and NodeError codes."""
    out = Counter()
    for m in can.LogReader(str(path)):
        if m.is_error_frame:
            out["error"] += 1
            continue
        name = proto.name_of(m.arbitration_id) if not m.is_extended_id else None
        out[name] += 1
        if name == "NodeError":
            out[("NodeError", proto.decode(m, scaling=False).signals["Code"])] += 1
    return out


@pytest.mark.parametrize("fault,share,to", LINK_FAULTS, ids=[f[0] for f in LINK_FAULTS])
def test_faulty_link_between_node_and_plant(vcan, tmp_path, table, procs, client, fault, share, to):
    """The node on vcan0, the plant on vcan1, a relay between them faulting a share of the
    DriveSegments / Measurements: the node survives, the plant sees no unsafe segment, the fault
    shows (NodeErrors or faulted channels or extra iterations), every channel converges once the
    link is sound again (SIGUSR1 to the relay, CLEAR_FAULT + START), and the log on vcan0 holds
    every drive frame the relay took and every measurement it delivered."""
    import json

    ok = False
    try:
        plant_json, relay_json, blf = tmp_path / "plant.json", tmp_path / "relay.json", tmp_path / "run.blf"
        plant = h.start_plant(PLANT_BUS, tmp_path / "plant.log", nodes=(0,), channels=CH,
                              extra=["--summary-json", str(plant_json)])
        procs.append(plant)
        relay = h.Proc("relay", [h.PYTHON, "-m", "remnant.relay", "--node-bus", vcan, "--plant-bus", PLANT_BUS,
                                 f"--{fault}", str(share), "--faults-to", to, "--summary-json", str(relay_json)],
                       tmp_path / "relay.log")
        procs.append(relay)
        relay.wait_for_line("remnant relay ready")
        lg = h.start_logger(vcan, blf, tmp_path / "log.out")
        procs.append(lg)
        node = h.start_node(vcan, tmp_path / "node.log", node=0, channels=CH, table=table, amplifiers=4)
        procs.append(node)
        client.set_param(0, "timeout_us", 300_000)  # a lost answer costs 0.3 s, not 1 s
        targets(client)
        client.command(0, "START")
        faulty = converge(client, timeout=90)
        assert node.alive(), node.output()[-2000:]
        os.kill(relay.pid, signal.SIGUSR1)  # the link is sound again
        time.sleep(0.2)
        rows = recover(client)
        assert all_converged(rows), rows
        assert node.alive() and plant.alive() and relay.alive()
        time.sleep(0.3)  # the last frames reach the logger
        for p in (node, lg, relay, plant):
            p.stop()
        summary, counts = json.loads(plant_json.read_text()), json.loads(relay_json.read_text())
        UNSAFE.append(summary["unsafe_segments"])
        assert summary["unsafe_segments"] == 0, summary
        faulted = counts["to_plant"].get(fault, 0) + counts["to_node"].get(fault, 0)
        assert faulted > 0, counts
        logged = log_frames(blf, client.p)
        errors = {k[1]: v for k, v in logged.items() if isinstance(k, tuple)}
        n_faulted = sum(r["state"] == ChannelState.FAULT for r in faulty)
        # dropped and duplicated frames show as NodeErrors / faults; a reordered frame is still
        # matched by its Seq and a flipped bit in a remnant is a plausible reading: the node has
        # nothing to flag (no end-to-end check on the wire; the bus CRC is the protection)
        if fault in VISIBLE_TO_NODE:
            assert errors or n_faulted, (errors, faulty)
        elif not (errors or n_faulted):
            INVISIBLE.append(fault)
        # nothing missing from the log: every drive frame the relay read on vcan0, every frame it put there
        assert logged["DriveSegments"] == counts["to_plant"]["DriveSegments"], (logged, counts)
        assert logged["Measurements"] == counts["to_node"]["sent"], (logged, counts)
        names = {int(k): Error(k).name for k in errors}
        print(f"link {fault} {share:g} ({to}): relay {faulted} faulted of "
              f"{counts['to_plant'].get('DriveSegments', 0)} drive + {counts['to_node'].get('Measurements', 0)} "
              f"measurement frames; NodeErrors {[(names[k], v) for k, v in errors.items()]}; "
              f"faulted channels {n_faulted}; unsafe 0; "
              f"{logged['DriveSegments'] + logged['Measurements']} frames logged")
        ok = True
    finally:
        RESULTS.append((f"link {fault}", ok))


def test_canopen_layout_end_to_end(vcan, tmp_path):
    """`remnant run --ids canopen --log --telemetry`: node, plant, bridge and client all on the
    canopen identifiers; every channel converges, nothing is sent at a schema-only identifier
    that CANopen uses (0x100 TIME, 0x700 heartbeats), and `remnant status --ids canopen` reads a
    node started with --ids canopen while `--ids schema` ends in a one-line error."""
    import json
    import subprocess

    from remnant.can.codec import LAYOUTS

    root = tmp_path / "run"
    r = subprocess.run(h.remnant_cmd() + ["run", "--bus", vcan, "-o", str(root), "--channels", str(CH),
                                          "--ids", "canopen", "--log", "--telemetry", "--timeout", "60"],
                       capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, (r.stdout[-2000:], r.stderr[-2000:])
    folder = (root / "latest").resolve()
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["plant"]["unsafe_segments"] == 0
    ids = Counter(m.arbitration_id & 0x7F0 for m in can.LogReader(str(folder / "run.blf"))
                  if not m.is_error_frame)
    co = LAYOUTS["canopen"]
    for name in ("DriveSegments", "Measurements", "Heartbeat", "ChannelStatus", "CommandAck"):
        assert ids[co[name]] > 0, (name, ids)
    assert ids[0x100] == 0 and ids[0x110] == 0 and ids[0x700] == 0 and ids[0x200] == 0, ids
    tele = (folder / "telemetry.log").read_text()
    assert re.search(r"remnant telemetry: (\d+) frames, ([1-9]\d*) LCM messages", tele), tele
    node = h.Proc("node0", [str(h.node_binary()), "--bus", vcan, "--node", "0", "--channels", str(CH),
                            "--ids", "canopen"], tmp_path / "node.log")
    try:
        time.sleep(0.5)
        ok = subprocess.run(h.remnant_cmd() + ["status", "--bus", vcan, "--ids", "canopen", "--json"],
                            capture_output=True, text=True, timeout=60)
        assert ok.returncode == 0 and ok.stdout.count("\n") == CH, ok.stderr
        bad = subprocess.run(h.remnant_cmd() + ["status", "--bus", vcan, "--json"],
                             capture_output=True, text=True, timeout=60)
        # commands and acks share their identifiers in both layouts; the status does not come
        assert bad.returncode == 1 and bad.stderr.startswith("remnant: error: node 0 on") \
            and bad.stderr.count("\n") == 1, bad.stderr
    finally:
        node.stop()
    RESULTS.append(("canopen layout", True))
