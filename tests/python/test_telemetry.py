"""The CAN -> LCM bridge: frames of a python-can virtual bus in, decoded LCM messages out."""
from __future__ import annotations

import math
import subprocess
import sys

import can
import pytest

from remnant.can.codec import protocol
from remnant.telemetry import types as tt
from remnant.telemetry.bridge import NO_CHANNEL, Bridge
from remnant.telemetry.channels import CHANNEL_TELEMETRY, NODE_HEALTH, ROUTE_FIX, RUN_EVENT
from remnant.telemetry.publisher import LcmSendError, Publisher
from remnant.wire import (AFRAC_SCALE, CHANNEL_NONE, REMNANT_SCALE, REMNANT_SENSOR_LOST, VOLT_SCALE,
                          ChannelState, Error, Opcode, RunEvent, StopReason)

P = protocol()
T = tt.lcm_types()
NODE = 2
A_MAX = 400.0


class Rig:
    """A virtual bus: frames sent on ``tx`` are received on ``rx`` and fed to the bridge."""

    def __init__(self):
        self.tx = can.Bus(interface="virtual", channel="telemetry-test", receive_own_messages=False)
        self.rx = can.Bus(interface="virtual", channel="telemetry-test")
        self.out: list[tuple[str, bytes]] = []
        self.bridge = Bridge(lambda c, d: self.out.append((c, d)), clock=lambda: 12.5)

    def send(self, name, signals, slots=None, node=NODE):
        if slots is not None:
            signals = P.slot_signals(name, slots, signals)
        self.tx.send(P.encode(name, node, signals, scaling=False))
        m = self.rx.recv(1.0)
        assert m is not None
        self.bridge.feed(m.arbitration_id, bytes(m.data))

    def take(self, channel):
        cls = {CHANNEL_TELEMETRY: T.channel_telemetry_t, NODE_HEALTH: T.node_health_t,
               RUN_EVENT: T.run_event_t}[channel]
        got = [cls.decode(d) for c, d in self.out if c == channel]
        self.out = [(c, d) for c, d in self.out if c != channel]
        return got

    def heartbeat(self, channels=16):
        self.send("Heartbeat", {"State": 0, "ProtocolVersion": 1, "Channels": channels, "UptimeMs": 1234,
                                "Holding": 3, "Active": 2, "Faulted": 1, "FramesDropped": 7,
                                "AMax": round(A_MAX / VOLT_SCALE)})

    def iteration(self, ch, pulse, y, seq=1):
        self.send("DriveSegments", {"Seq": seq, "Slew": 100},
                  [{"Channel": ch, "Measure": 0, "Voltage": round(v / AFRAC_SCALE)} for v in (-1.0, 0.0, pulse)]
                  + [{"Channel": ch, "Measure": 1, "Voltage": 0}])
        self.send("Measurements", {"Seq": seq}, [{"Channel": ch, "Remnant": y}])

    def close(self):
        self.tx.shutdown()
        self.rx.shutdown()


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.close()


def test_heartbeat_gives_node_health_with_a_max(rig):
    rig.heartbeat()
    (h,) = rig.take(NODE_HEALTH)
    assert (h.node, h.channels, h.uptime_ms, h.holding, h.active, h.faulted, h.frames_dropped) == \
        (NODE, 16, 1234, 3, 2, 1, 7)
    assert h.a_max_v == A_MAX and h.utime == 12_500_000 and h.tick_overruns == -1


def test_iteration_from_drive_and_measurement_frames(rig):
    rig.heartbeat()
    rig.send("SetTargets", {"Seq": 1}, [{"Channel": 5, "Target": round(0.25 / REMNANT_SCALE)}])
    rig.iteration(5, 0.5, round(0.2 / REMNANT_SCALE))
    rig.iteration(5, 0.625, round(0.24 / REMNANT_SCALE), seq=2)
    a, b = rig.take(CHANNEL_TELEMETRY)
    assert (a.node, a.channel, a.iteration, b.iteration) == (NODE, 5, 1, 2)
    assert a.amplitude_v == pytest.approx(0.5 * A_MAX) and b.amplitude_v == pytest.approx(0.625 * A_MAX)
    assert b.voltage_v == 0.0  # the return segment: 0 V applied now
    assert b.remnant == pytest.approx(0.24, abs=REMNANT_SCALE)
    assert b.target == pytest.approx(0.25, abs=REMNANT_SCALE)
    assert b.error == pytest.approx(-0.01, abs=2 * REMNANT_SCALE)


def test_sensor_lost_is_nan_with_its_cause(rig):
    rig.heartbeat()
    rig.iteration(1, 0.5, REMNANT_SENSOR_LOST)
    (m,) = rig.take(CHANNEL_TELEMETRY)
    assert math.isnan(m.remnant) and m.cause == Error.SENSOR_LOST


def test_status_fault_and_clear_events(rig):
    rig.heartbeat()
    rig.send("NodeError", {"Code": int(Error.MEASUREMENT_TIMEOUT), "Channel": 3, "Detail": 0})
    (e,) = rig.take(RUN_EVENT)
    assert (e.event, e.channel, e.code) == (RunEvent.FAULT, 3, Error.MEASUREMENT_TIMEOUT)
    st = {"Channel": 3, "State": int(ChannelState.FAULT), "StopReason": int(StopReason.FAULT), "Law": 3,
          "Iteration": 4, "Amplitude": round(0.25 / AFRAC_SCALE), "Error": round(0.01 / REMNANT_SCALE)}
    rig.send("ChannelStatus", {}, [st])
    (m,) = rig.take(CHANNEL_TELEMETRY)
    assert (m.state, m.stop_reason, m.iteration, m.law, m.cause) == (ChannelState.FAULT, StopReason.FAULT, 4, 3,
                                                                     Error.MEASUREMENT_TIMEOUT)
    assert m.amplitude_v == pytest.approx(100.0) and m.error == pytest.approx(0.01, abs=REMNANT_SCALE)
    (e,) = rig.take(RUN_EVENT)
    assert e.event == RunEvent.FAULT and "MEASUREMENT_TIMEOUT" in e.text
    rig.send("ChannelStatus", {}, [{**st, "State": int(ChannelState.IDLE), "StopReason": 0}])
    (e,) = rig.take(RUN_EVENT)
    assert e.event == RunEvent.CLEAR and rig.take(CHANNEL_TELEMETRY)[0].cause == 0


def test_node_wide_error_has_no_channel(rig):
    rig.send("NodeError", {"Code": int(Error.TX_OVERFLOW), "Channel": CHANNEL_NONE, "Detail": 9})
    (e,) = rig.take(RUN_EVENT)
    assert e.channel == NO_CHANNEL and "TX_OVERFLOW" in e.text and "9" in e.text


def test_start_event_only_when_accepted(rig):
    rig.heartbeat()
    cmd = {"Opcode": int(Opcode.START), "Seq": 9, "ChannelFirst": 0, "ChannelCount": 0}
    rig.send("NodeCommand", cmd)
    rig.send("CommandAck", {"Seq": 9, "Opcode": int(Opcode.START), "Result": int(Error.STATE), "Detail": 0})
    assert rig.take(RUN_EVENT) == []
    rig.send("NodeCommand", {**cmd, "Seq": 10})
    rig.send("CommandAck", {"Seq": 10, "Opcode": int(Opcode.START), "Result": 0, "Detail": 16})
    (e,) = rig.take(RUN_EVENT)
    assert (e.event, e.channel) == (RunEvent.START, NO_CHANNEL) and "16 affected" in e.text
    # the started channels iterate: their HOLD is a STOP event without a status in between
    rig.send("ChannelStatus", {}, [{"Channel": 4, "State": int(ChannelState.HOLD), "StopReason": 1, "Law": 3,
                                    "Iteration": 3, "Amplitude": 0, "Error": 0}])
    (e,) = rig.take(RUN_EVENT)
    assert (e.event, e.channel) == (RunEvent.STOP, 4)


def test_set_target_all_and_stop_event(rig):
    rig.heartbeat(channels=4)
    rig.send("NodeCommand", {"Opcode": int(Opcode.SET_TARGET_ALL), "Seq": 1, "ChannelFirst": 0,
                             "ChannelCount": 0, "Value": round(0.1 / REMNANT_SCALE)})
    st = {"Channel": 2, "State": int(ChannelState.UPDATE), "StopReason": 0, "Law": 3, "Iteration": 1,
          "Amplitude": 0, "Error": 0}
    rig.send("ChannelStatus", {}, [st])
    rig.send("ChannelStatus", {}, [{**st, "State": int(ChannelState.HOLD), "StopReason": 1}])
    ms = rig.take(CHANNEL_TELEMETRY)
    assert all(m.target == pytest.approx(0.1, abs=REMNANT_SCALE) for m in ms) and len(ms) == 2
    (e,) = rig.take(RUN_EVENT)
    assert e.event == RunEvent.STOP and "CONVERGED" in e.text


def test_wrong_length_and_unknown_frames_are_ignored(rig):
    rig.bridge.feed(P.frame_id("Heartbeat", 1), b"\x00" * 3)
    rig.bridge.feed(0x5F1, b"\x00" * 8)  # no message has base 0x5F0
    assert rig.out == []


def test_publish_failure_names_the_route_fix():
    class Refusing:
        def publish(self, c, d):
            raise OSError(101, "Network is unreachable")

    with pytest.raises(LcmSendError, match=ROUTE_FIX.replace(".", r"\.")):
        Publisher(Refusing(), "udpm://239.255.76.67:7667?ttl=0")("X", b"")


def test_missing_lcm_gen_is_one_clear_error(monkeypatch, tmp_path):
    monkeypatch.setattr(tt.sys, "executable", str(tmp_path / "python"))
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(tt.LcmToolMissing, match="lcm-gen not found"):
        tt.lcm_tool("lcm-gen")


def test_types_are_cached_by_schema_hash(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    d = tt.types_dir()
    assert d.parent == tmp_path / "remnant" and tt.schema_hash() in d.name
    assert sorted(p.name for p in (d / "lcm" / "remnant_lcm").glob("*.lcm")) == \
        ["channel_telemetry_t.lcm", "node_health_t.lcm", "plant_truth_t.lcm", "run_event_t.lcm"]
    assert tt.types_dir() == d  # second call: the cache


def test_cli_usage_errors():
    r = subprocess.run([sys.executable, "-m", "remnant", "telemetry", "--lcm-url", "nonsense"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "not an LCM URL" in r.stderr and "Traceback" not in r.stderr
    r = subprocess.run([sys.executable, "-m", "remnant", "telemetry", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "REMNANT_CHANNEL" in r.stdout and "[V]" in r.stdout and ROUTE_FIX in r.stdout


def test_no_multicast_route_is_one_line_naming_the_fix():
    """In a network namespace of its own (lo down, no route) LCM cannot be created."""
    import shutil

    if shutil.which("unshare") is None or subprocess.run(["unshare", "-n", "true"]).returncode != 0:
        pytest.skip("cannot make a network namespace here (unshare -n)")
    r = subprocess.run(["unshare", "-n", sys.executable, "-m", "remnant", "telemetry", "--bus", "vcan0"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 1, r.stderr
    assert r.stderr.count("\n") == 1 and ROUTE_FIX in r.stderr and "no multicast route" in r.stderr, r.stderr


def test_cli_types_dir_holds_the_lcm_files():
    r = subprocess.run([sys.executable, "-m", "remnant", "telemetry", "--types-dir"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    d = tt.Path(r.stdout.strip())
    assert (d / "lcm" / "remnant_lcm" / "channel_telemetry_t.lcm").is_file() and d == tt.types_dir()


def test_bus_load_is_time_on_the_wire_per_window():
    from remnant.can.bitlen import frame_seconds
    from remnant.telemetry.busload import BusLoad

    now = [0.0]
    load = BusLoad(1e6, 5e6, clock=lambda: now[0])
    for _ in range(100):
        load.add(64, True, True)
    now[0] = 0.1
    one = frame_seconds(64, fd=True, brs=True, bitrate=1e6, data_bitrate=5e6)
    assert load.take() == pytest.approx(100 * one / 0.1)
    now[0] = 0.12  # within 50 ms: the same figure for every node's heartbeat
    assert load.take() == pytest.approx(100 * one / 0.1)
    now[0] = 0.3
    assert load.take() == 0.0
