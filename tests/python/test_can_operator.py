"""Operator commands (set, start, stop, abort, status, shape) against a tiny Python responder on
python-can's virtual bus (host unit test; the e2e tests use the real node over vcan)."""
import threading
import time
import uuid

import can
import pytest

from remnant.can.client import Q11, Q20
from remnant.can.codec import Protocol
from remnant.cli import main


class Responder(threading.Thread):
    """Answers like a node: CommandAck for every NodeCommand/SetTargets, ChannelStatus for QUERY,
    a Heartbeat every 50 ms. Records what it received."""

    def __init__(self, channel, node=0, channels=256, mute=False):
        super().__init__(daemon=True)
        self.p = Protocol()
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.node, self.channels, self.mute = node, channels, mute
        self.targets = {}
        self.commands = []
        self.stop_evt = threading.Event()

    def ack(self, seq, op, result=0, detail=0):
        self.bus.send(self.p.encode("CommandAck", self.node,
                                    {"Seq": seq, "Opcode": op, "Result": result, "Detail": detail},
                                    scaling=False))

    def run(self):
        last_hb = 0.0
        while not self.stop_evt.is_set():
            if time.monotonic() - last_hb > 0.05:
                self.bus.send(self.p.encode("Heartbeat", self.node, {"Channels": self.channels,
                                                                     "ProtocolVersion": 1}))
                last_hb = time.monotonic()
            msg = self.bus.recv(timeout=0.01)
            if msg is None or self.mute:
                continue
            d = self.p.decode(msg, scaling=False)
            if d is None or d.node != self.node:
                continue
            s = d.signals
            if d.name == "SetTargets":
                for slot in self.p.slots_of("SetTargets", s):
                    self.targets[slot["Channel"]] = slot["Target"] * Q20
                self.ack(s["Seq"], 64, 0, s["Count"])
            elif d.name == "NodeCommand":
                self.commands.append(s)
                op = s["Opcode"]
                n = s["ChannelCount"] or self.channels - s["ChannelFirst"]
                if op == 1 and s["ChannelFirst"] >= self.channels:
                    self.ack(s["Seq"], op, self.p.value_of("CommandAck", "Result", "BAD_CHANNEL"),
                             s["ChannelFirst"])
                    continue
                if op == 7:
                    for ch in range(self.channels):
                        self.targets[ch] = s["Value"] * Q20
                self.ack(s["Seq"], op, 0, n)
                if op == 4:
                    chans = list(range(s["ChannelFirst"], s["ChannelFirst"] + n))
                    for i in range(0, len(chans), 7):
                        slots = [{"Channel": ch, "State": 5, "StopReason": 1, "Law": 3,
                                  "Iteration": ch % 9, "Amplitude": ch * 100,
                                  "Error": -ch} for ch in chans[i:i + 7]]
                        sig = self.p.slot_signals("ChannelStatus", slots, {})
                        self.bus.send(self.p.encode("ChannelStatus", self.node, sig, scaling=False))
        self.bus.shutdown()


@pytest.fixture
def node():
    chan = f"t{uuid.uuid4().hex[:8]}"
    r = Responder(chan)
    r.start()
    yield r, chan
    r.stop_evt.set()
    r.join(2)


def cli(chan, *args):
    return main([args[0], "--interface", "virtual", "--bus", chan, *args[1:]])


def test_set_one_channel(node):
    r, chan = node
    assert cli(chan, "set", "--node", "0", "--channel", "5", "--target", "0.12") == 0
    assert r.targets == {5: pytest.approx(0.12, abs=Q20)}


def test_set_range_uses_several_frames(node):
    r, chan = node
    assert cli(chan, "set", "--channels", "0-39", "--target", "-0.25") == 0
    assert sorted(r.targets) == list(range(40))
    assert set(r.targets.values()) == {-0.25}


def test_set_all_and_law(node):
    r, chan = node
    assert cli(chan, "set", "--all", "--target", "0.1", "--law", "secant") == 0
    ops = [c["Opcode"] for c in r.commands]
    assert ops == [7, 5]
    assert r.commands[0]["Value"] == round(0.1 / Q20)
    assert r.commands[1]["Law"] == 2


@pytest.mark.parametrize("cmd,op", [("start", 1), ("stop", 2), ("abort", 3)])
def test_start_stop_abort(node, cmd, op, capsys):
    r, chan = node
    assert cli(chan, cmd, "--channels", "4-7") == 0
    c = r.commands[-1]
    assert (c["Opcode"], c["ChannelFirst"], c["ChannelCount"]) == (op, 4, 4)
    assert "accepted (4 channels)" in capsys.readouterr().out


def test_rejection_is_a_clear_error(node, capsys):
    r, chan = node
    assert cli(chan, "start", "--channel", "300") == 2
    assert "rejected START: BAD_CHANNEL (detail 300)" in capsys.readouterr().err


def test_status_table(node, capsys):
    r, chan = node
    assert cli(chan, "status", "--channels", "0-19") == 0
    out = capsys.readouterr().out
    assert "HOLD" in out and "CONVERGED" in out and "SAFE_SECANT" in out
    assert "20 HOLD" in out


def test_status_json_values(node, capsys):
    import json

    r, chan = node
    assert cli(chan, "status", "--channel", "9", "--json") == 0
    row = json.loads(capsys.readouterr().out.strip())
    assert row["channel"] == 9 and row["iteration"] == 0
    assert row["amplitude"] == pytest.approx(900 * Q11) and row["error"] == pytest.approx(-9 * Q20)


def test_shape_zernike_sets_every_channel(node):
    from remnant import shapes

    r, chan = node
    assert cli(chan, "shape", "--zernike", "2,0", "--amplitude", "0.1", "--offset", "0.1",
               "--start") == 0
    want = shapes.zernike_map(2, 0, 16, 16, amplitude=0.1, offset=0.1)
    assert sorted(r.targets) == list(range(256))
    for ch in range(256):
        assert r.targets[ch] == pytest.approx(want[ch], abs=Q20)
    assert r.commands[-1]["Opcode"] == 1


def test_no_answer(capsys):
    chan = f"t{uuid.uuid4().hex[:8]}"
    r = Responder(chan, mute=True)
    r.start()
    try:
        t0 = time.monotonic()
        assert cli(chan, "start", "--node", "0") == 2
        assert time.monotonic() - t0 < 2.0
        assert f"no answer from node 0 on {chan} within 0.5 s" in capsys.readouterr().err
    finally:
        r.stop_evt.set()
        r.join(2)


@pytest.mark.parametrize("cmd", [["plant"], ["log", "-o", "x.blf"], ["status"], ["run"]])
def test_missing_bus_is_a_clear_error(cmd, capsys):
    assert main([cmd[0], "--bus", "nosuchcan9", *cmd[1:]]) == 2
    err = capsys.readouterr().err
    assert "remnant: error:" in err and "nosuchcan9" in err
    assert ("does not exist" in err) or ("no SocketCAN" in err)
