"""Operator commands (set, get, start, stop, abort, status, shape) against a tiny Python responder
on python-can's virtual bus (host unit test; the e2e tests use the real node over vcan)."""
import threading
import time
import uuid

import can
import numpy as np
import pytest

from remnant import wire
from remnant.can.codec import Protocol
from remnant.cli import main
from remnant.wire import AFRAC_SCALE, PARAMS, REMNANT_SCALE, VOLT_SCALE, ChannelState, Error, Opcode, StopReason

Q20 = REMNANT_SCALE
A_MAX = 200.0  # the responder's A_max (V): amplitudes on the wire are fractions of it


class Responder(threading.Thread):
    """Answers like a node: CommandAck for every NodeCommand/SetTargets, ChannelStatus for QUERY,
    SET_PARAM / GET_PARAM on raw values, a Heartbeat every 50 ms. Records what it received."""

    def __init__(self, channel, node=0, channels=256, mute=False, a_max=A_MAX, get_param=True):
        super().__init__(daemon=True)
        self.p = Protocol()
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.node, self.channels, self.mute, self.a_max = node, channels, mute, a_max
        self.get_param = get_param  # False: a node that rejects GET_PARAM (BAD_OPCODE)
        self.targets = {}
        self.states = {}  # channel -> (state, stop reason, fault cause); default HOLD, CONVERGED
        self.v_now = {}  # channel -> volts applied now
        self.commands = []
        self.params = {}  # (param id, channel or None) -> raw
        self.stop_evt = threading.Event()

    def ack(self, seq, op, result=0, detail=0):
        self.bus.send(self.p.encode("CommandAck", self.node,
                                    {"Seq": seq, "Opcode": op, "Result": result, "Detail": detail},
                                    scaling=False))

    def run(self):
        last_hb = 0.0
        while not self.stop_evt.is_set():
            if time.monotonic() - last_hb > 0.05:
                self.bus.send(self.p.encode("Heartbeat", self.node, {
                    "Channels": self.channels, "ProtocolVersion": wire.PROTOCOL_VERSION,
                    "AMax": round(self.a_max / VOLT_SCALE)}, scaling=False))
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
                if op in (Opcode.START, Opcode.GET_PARAM, Opcode.QUERY) \
                        and s["ChannelFirst"] >= self.channels:
                    self.ack(s["Seq"], op, Error.BAD_CHANNEL, s["ChannelFirst"])
                    continue
                span = range(s["ChannelFirst"], s["ChannelFirst"] + n)
                faulted = [ch for ch in span if self.state(ch)[0] == ChannelState.FAULT]
                if op == Opcode.START and faulted:  # as the node: refused whole
                    self.ack(s["Seq"], op, Error.CHANNELS_FAULTED, len(faulted))
                    continue
                if op == Opcode.CLEAR_FAULT:
                    for ch in faulted:
                        self.states[ch] = (ChannelState.IDLE, StopReason.NONE, 0)
                if op == Opcode.ABORT:
                    for ch in span:
                        self.v_now[ch] = 0.0
                if op == Opcode.GET_PARAM and not self.get_param:
                    self.ack(s["Seq"], op, Error.BAD_OPCODE, op)
                    continue
                if op in (Opcode.SET_PARAM, Opcode.GET_PARAM):
                    self.param(s, n)
                    continue
                if op == 7:
                    for ch in range(self.channels):
                        self.targets[ch] = s["Value"] * Q20
                self.ack(s["Seq"], op, 0, n)
                if op == 4:
                    chans = list(range(s["ChannelFirst"], s["ChannelFirst"] + n))
                    for i in range(0, len(chans), 7):
                        slots = [{"Channel": ch, "State": self.state(ch)[0],
                                  "StopReason": self.state(ch)[1], "Law": 3,
                                  "Iteration": ch % 9, "Amplitude": ch * 1000,
                                  "Error": -ch} for ch in chans[i:i + 7]]
                        sig = self.p.slot_signals("ChannelStatus", slots, {})
                        self.bus.send(self.p.encode("ChannelStatus", self.node, sig, scaling=False))
        self.bus.shutdown()

    def state(self, ch):
        return self.states.get(ch, (ChannelState.HOLD, StopReason.CONVERGED, 0))

    def readonly(self, name, ch):
        """The raw value of a read-only channel parameter, as the node keeps it."""
        if name == "target":
            return round(self.targets.get(ch, 0.0) / Q20)
        if name == "v_now":
            return round(self.v_now.get(ch, 0.0) / VOLT_SCALE)
        if name == "fault_cause":
            return int(self.state(ch)[2])
        return None

    def param(self, s, n):
        p = wire.PARAMS_BY_ID.get(s["ParamId"])
        if p is None or (s["Opcode"] == Opcode.SET_PARAM and p.readonly):
            self.ack(s["Seq"], s["Opcode"], Error.BAD_PARAM, s["ParamId"])
            return
        chans = range(s["ChannelFirst"], s["ChannelFirst"] + n) if p.scope == "channel" else [None]
        if s["Opcode"] == Opcode.GET_PARAM:
            ch = s["ChannelFirst"] if p.scope == "channel" else None
            raw = round(self.a_max / VOLT_SCALE) if p.name == "a_max" else p.default_raw
            if self.readonly(p.name, ch) is not None:
                raw = self.readonly(p.name, ch)
            self.ack(s["Seq"], s["Opcode"], 0, self.params.get((p.id, ch), raw))
            return
        for ch in chans:
            self.params[(p.id, ch)] = s["Value"]
        self.ack(s["Seq"], s["Opcode"], 0, n if p.scope == "channel" else 0)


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
    assert ops == [Opcode.SET_TARGET_ALL, Opcode.GET_PARAM, Opcode.SELECT_LAW]  # + hold_needs_start
    assert r.commands[0]["Value"] == round(0.1 / Q20)
    assert r.commands[2]["Law"] == 2


@pytest.mark.parametrize("cmd,op", [("start", 1), ("stop", 2), ("abort", 3)])
def test_start_stop_abort(node, cmd, op, capsys):
    r, chan = node
    assert cli(chan, cmd, "--channels", "4-7") == 0
    c = r.commands[-1]
    assert (c["Opcode"], c["ChannelFirst"], c["ChannelCount"]) == (op, 4, 4)
    assert "accepted (4 channels)" in capsys.readouterr().out


def test_rejection_is_a_clear_error(node, capsys):
    r, chan = node
    assert cli(chan, "start", "--channel", "300") == 1  # the node rejects it: runtime
    assert "rejected QUERY: BAD_CHANNEL (detail 300)" in capsys.readouterr().err
    assert not any(c["Opcode"] == Opcode.START for c in r.commands)  # nothing sent blind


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
    # 9000 x 2^-19 of the node's A_max (its Heartbeat.AMax / GET_PARAM a_max)
    assert row["a_last_frac"] == pytest.approx(9000 * AFRAC_SCALE)
    assert row["a_last_v"] == pytest.approx(9000 * AFRAC_SCALE * A_MAX)
    assert row["error"] == pytest.approx(-9 * Q20)


def test_status_table_in_volts_of_the_node_a_max(capsys):
    chan = f"t{uuid.uuid4().hex[:8]}"
    r = Responder(chan, a_max=1200.0)
    r.start()
    try:
        assert cli(chan, "status", "--channel", "100") == 0
    finally:
        r.stop_evt.set()
        r.join(2)
    out = capsys.readouterr().out
    assert "A_max 1200 V" in out
    assert f"{100_000 * AFRAC_SCALE * 1200.0:.2f}" in out  # 228.88 V


def test_status_volts_from_the_heartbeat_when_get_param_is_refused(capsys):
    import json

    chan = f"t{uuid.uuid4().hex[:8]}"
    r = Responder(chan, a_max=600.0, get_param=False)
    r.start()
    try:
        assert cli(chan, "status", "--channel", "9", "--json") == 0
    finally:
        r.stop_evt.set()
        r.join(2)
    row = json.loads(capsys.readouterr().out.strip())
    assert row["a_last_v"] == pytest.approx(9000 * AFRAC_SCALE * 600.0)
    assert any(c["Opcode"] == Opcode.GET_PARAM for c in r.commands)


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
        assert cli(chan, "start", "--node", "0") == 1  # runtime: the node is silent
        assert time.monotonic() - t0 < 2.0
        assert f"no answer from node 0 on {chan} within 0.5 s" in capsys.readouterr().err
    finally:
        r.stop_evt.set()
        r.join(2)


@pytest.mark.parametrize("cmd", [["plant"], ["log", "-o", "x.blf"], ["status"], ["run"]])
def test_missing_bus_is_a_clear_error(cmd, capsys):
    assert main([cmd[0], "--bus", "nosuchcan9", *cmd[1:]]) == 1  # runtime: no such bus
    err = capsys.readouterr().err
    assert "remnant: error:" in err and "nosuchcan9" in err
    assert ("does not exist" in err) or ("no SocketCAN" in err)


# ------------------------------------------------------------------ parameters by name
def param_commands(r):
    return [c for c in r.commands if c["Opcode"] in (Opcode.SET_PARAM, Opcode.GET_PARAM)]


@pytest.mark.parametrize("name,text,raw", [
    ("tol", "1e-3", 1049),  # round(1e-3 * 2^20), as the schema's default
    ("tol", "1e-3FS", 1049),
    ("a0", "500mV", round(0.5 / VOLT_SCALE)),
    ("a0", "50 V", round(50 / VOLT_SCALE)),
    ("a0", "0.05kV", round(50 / VOLT_SCALE)),
    ("timeout_us", "2ms", 2000),
    ("timeout_us", "1.5 s", 1_500_000),
    ("max_iter", "30", 30),
    ("fallback", "bisect", 1),
    ("lambda", "12.5", round(12.5 / wire.LAMBDA_SCALE)),
    ("offset", "-0.25", round(-0.25 / REMNANT_SCALE)),
])
def test_set_param_by_name_in_physical_units(node, capsys, name, text, raw):
    r, chan = node
    assert cli(chan, "set", "--channels", "2-5", "--param", name, text) == 0
    c = param_commands(r)[-1]
    assert (c["Opcode"], c["ParamId"], c["Value"]) == (Opcode.SET_PARAM, PARAMS[name].id, raw)
    assert (c["ChannelFirst"], c["ChannelCount"]) == (2, 4)
    assert f"{name} = " in capsys.readouterr().out


def test_set_several_params_then_get_them_back(node, capsys):
    import json

    r, chan = node
    assert cli(chan, "set", "--channel", "7", "--param", "tol", "2e-3", "--param", "a0", "75V") == 0
    capsys.readouterr()
    assert cli(chan, "get", "--channel", "7", "--param", "tol", "--param", "a0", "--json") == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [(x["name"], x["channel"], x["unit"]) for x in rows] == [("tol", 7, "FS"), ("a0", 7, "V")]
    assert rows[0]["value"] == pytest.approx(2e-3, abs=Q20) and rows[0]["raw"] == 2097
    assert rows[1]["value"] == 75.0
    assert cli(chan, "get", "--param", "tol") == 0  # channel 0 still at the default
    out = capsys.readouterr().out
    assert "tol" in out and "0.001 FS" in out and "channel 0" in out


def test_get_all_lists_every_parameter_with_defaults(node, capsys):
    import json

    r, chan = node
    assert cli(chan, "get", "--all", "--json") == 0
    rows = {x["name"]: x for x in map(json.loads, capsys.readouterr().out.splitlines())}
    assert list(rows) == list(PARAMS)
    assert rows["timeout_us"]["value"] == 1_000_000 and rows["timeout_us"]["channel"] is None
    assert rows["a_max"]["value"] == A_MAX
    gets = param_commands(r)
    assert len(gets) == len(PARAMS) and {c["Opcode"] for c in gets} == {Opcode.GET_PARAM}


@pytest.mark.parametrize("args,err", [
    (["--param", "tol", "5"], "tol 5 outside [1e-06, 1] FS"),
    (["--param", "tol", "0"], "tol 0 outside [1e-06, 1] FS"),
    (["--param", "a0", "2500V"], "a0 2500 outside [0.0005, 2000] V, at most the node's a_max"),
    (["--param", "max_iter", "2.5"], "max_iter 2.5: a whole number of pulses, in [1, 255] pulses"),
    (["--param", "max_iter", "256"], "max_iter 256 outside [1, 255] pulses"),
    (["--param", "a_max", "100"], "a_max is read-only"),
    (["--param", "a0", "5ms"], "a0: unit 'ms' not accepted (V, mV, kV)"),
    (["--param", "tol", "small"], "tol: 'small' is not a number"),
    (["--param", "fallback", "sideways"], "fallback: 'sideways' is not a number or one of slope, bisect"),
    (["--param", "nosuch", "1"], "unknown parameter 'nosuch' (known: tol, "),
])
def test_set_param_errors_are_one_line_and_send_nothing(node, capsys, args, err):
    r, chan = node
    assert cli(chan, "set", "--all", *args) == 2
    msg = capsys.readouterr().err
    assert msg.startswith("remnant: error: ") and msg.count("\n") == 1
    assert err in msg
    assert param_commands(r) == []


def test_get_unknown_parameter_and_nothing_to_get(node, capsys):
    r, chan = node
    assert cli(chan, "get", "--param", "nosuch") == 2
    assert "unknown parameter 'nosuch'" in capsys.readouterr().err
    assert cli(chan, "get") == 2
    assert "give --param NAME or --all" in capsys.readouterr().err


def test_get_rejected_channel_is_a_clear_error(node, capsys):
    r, chan = node
    assert cli(chan, "get", "--param", "tol", "--channel", "300") == 1
    assert "rejected GET_PARAM tol: BAD_CHANNEL (detail 300)" in capsys.readouterr().err


@pytest.mark.parametrize("cmd", ["set", "get"])
def test_help_lists_every_parameter_with_unit_and_range(cmd, capsys):
    from remnant import params

    with pytest.raises(SystemExit) as exc:
        main([cmd, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for p in PARAMS.values():
        line = next(ln for ln in out.splitlines() if ln.strip().startswith(p.name + " "))
        assert p.scope in line
        enum_names = "|".join(v.name.lower() for v in getattr(wire, p.enum)) if p.enum else ""
        assert (params.range_text(p) if not p.enum else enum_names) in line
    assert "[1e-06, 1] FS" in out and "[1, 2147483647] us" in out and "read-only" in out


# ------------------------------------------------------------------ the operator's console
def test_status_json_carries_target_achieved_and_enum_names(node, capsys):
    import json

    r, chan = node
    r.targets[9] = 0.25
    r.v_now[9] = 12.5
    assert cli(chan, "status", "--channel", "9", "--json") == 0
    row = json.loads(capsys.readouterr().out.strip())
    assert (row["state"], row["stop_reason"], row["law"]) == ("HOLD", "CONVERGED", "SAFE_SECANT")
    assert row["target"] == pytest.approx(0.25, abs=Q20)
    assert row["achieved"] == pytest.approx(0.25 - 9 * Q20, abs=Q20)  # target + e
    assert row["v_now"] == pytest.approx(12.5) and row["fault_cause"] == "OK"


def test_status_table_has_both_voltages_and_the_fault_cause(node, capsys):
    r, chan = node
    r.states[3] = (ChannelState.FAULT, StopReason.FAULT, Error.MEASUREMENT_TIMEOUT)
    r.v_now[4] = 77.0
    assert cli(chan, "status", "--channels", "0-7") == 0
    out = capsys.readouterr().out
    assert "A_last [V]" in out and "V_now [V]" in out and "77.00" in out
    assert "MEASUREMENT_TIMEOUT" in out and "1 FAULT, 7 HOLD" in out


def test_status_watch_refreshes(node, capsys):
    r, chan = node
    assert cli(chan, "status", "--channels", "0-3", "--watch", "--interval", "0.05",
               "--refreshes", "3") == 0
    queries = [c for c in r.commands if c["Opcode"] == Opcode.QUERY]
    assert len(queries) == 3
    out = capsys.readouterr().out
    assert "4 HOLD" in out and "node 0 IDLE, up 0.0 s: 0 active" in out


def test_clear_sends_clear_fault_and_names_the_causes(node, capsys):
    r, chan = node
    for ch in (1, 2):
        r.states[ch] = (ChannelState.FAULT, StopReason.FAULT, Error.SENSOR_LOST)
    assert cli(chan, "clear", "--channels", "0-7") == 0
    out = capsys.readouterr().out
    assert "2 faulted -> IDLE (causes: SENSOR_LOST 2)" in out
    c = r.commands[-1]
    assert (c["Opcode"], c["ChannelFirst"], c["ChannelCount"]) == (Opcode.CLEAR_FAULT, 0, 8)
    assert r.state(1)[0] == ChannelState.IDLE
    assert cli(chan, "clear", "--channels", "0-7") == 0
    assert "no channel was faulted" in capsys.readouterr().out


def test_start_on_faulted_channels_says_so_and_exits_1(node, capsys):
    r, chan = node
    r.states[5] = (ChannelState.FAULT, StopReason.FAULT, Error.MEASUREMENT_TIMEOUT)
    r.targets.update({ch: 0.1 for ch in range(8)})
    assert cli(chan, "start", "--channels", "0-7") == 1
    err = capsys.readouterr().err
    assert "nothing started" in err and "1 faulted not started (MEASUREMENT_TIMEOUT 1)" in err
    assert "remnant clear" in err
    assert cli(chan, "clear", "--channel", "5") == 0
    assert cli(chan, "start", "--channels", "0-7") == 0
    out = capsys.readouterr().out
    assert "START accepted (8 channels): 8 started" in out and "warning" not in out


def test_start_without_targets_warns(node, capsys):
    r, chan = node
    r.targets.update({ch: 0.1 for ch in range(0, 8, 2)})
    assert cli(chan, "start", "--channels", "0-7") == 0
    out = capsys.readouterr().out
    assert "warning: 4 channel(s) have target 0 FS" in out and "e.g. 1, 3, 5, 7" in out


def test_abort_on_hold_says_what_it_does(node, capsys):
    r, chan = node
    r.states[0] = (ChannelState.PULSE, StopReason.NONE, 0)
    assert cli(chan, "abort", "--channels", "0-3") == 0
    out = capsys.readouterr().out
    assert "1 iterating: stopped, ramped to 0 V" in out
    assert "3 HOLD: already at 0 V, unchanged (the remnant stays)" in out


# ------------------------------------------------------------------ mirror-wide shapes
@pytest.fixture
def two_nodes():
    chan = f"t{uuid.uuid4().hex[:8]}"
    rs = [Responder(chan, node=n, channels=64) for n in (0, 2)]
    for r in rs:
        r.start()
    yield rs, chan
    for r in rs:
        r.stop_evt.set()
        r.join(2)


def test_shape_by_noll_index_equals_n_m(node):
    r, chan = node
    assert cli(chan, "shape", "--zernike", "4", "--amplitude", "0.1", "--offset", "0.1") == 0
    noll = dict(r.targets)
    assert cli(chan, "shape", "--zernike", "2,0", "--amplitude", "0.1", "--offset", "0.1") == 0
    assert noll == r.targets and len(set(noll.values())) > 5


def test_shape_layout_sends_each_node_its_part(two_nodes, tmp_path, capsys):
    from remnant import layout, shapes

    rs, chan = two_nodes
    assert cli(chan, "shape", "layout", str(tmp_path / "l.csv"), "--nodes", "0,2",
               "--channels-count", "64") == 0
    lay = layout.read(tmp_path / "l.csv")
    assert len(lay) == 128 and lay.nodes() == [0, 2]
    assert cli(chan, "shape", "--layout", str(tmp_path / "l.csv"), "--zernike", "2,0",
               "--amplitude", "0.1", "--offset", "0.2", "--start") == 0
    want = shapes.zernike_at(2, 0, *lay.pupil(), amplitude=0.1, offset=0.2)
    for r in rs:
        idx = lay.of_node(r.node)
        assert sorted(r.targets) == list(range(64))
        got = np.array([r.targets[int(ch)] for ch in lay.channel[idx]])
        assert np.allclose(got, want[idx], atol=Q20)
        assert r.commands[-1]["Opcode"] == Opcode.START
    out = capsys.readouterr().out
    assert "node 0: 64 targets" in out and "node 2: 64 targets" in out


@pytest.mark.parametrize("suffix", [".csv", ".json"])
def test_shape_save_then_load_reads_back_equal(two_nodes, tmp_path, suffix):
    from remnant import layout, shapes

    rs, chan = two_nodes
    layout.write(tmp_path / "l.csv", layout.grid([0, 2], 64))
    assert cli(chan, "shape", "--layout", str(tmp_path / "l.csv"), "--zernike", "6",
               "--offset", "0.1") == 0
    rs[1].states[7] = (ChannelState.FAULT, StopReason.FAULT, Error.SENSOR_LOST)
    saved = tmp_path / f"s{suffix}"
    assert cli(chan, "shape", "save", str(saved), "--layout", str(tmp_path / "l.csv")) == 0
    rows = shapes.load_shape(saved)
    assert len(rows) == 128
    by = {(r["node"], r["channel"]): r for r in rows}
    for r in rs:
        for ch, t in r.targets.items():
            row = by[(r.node, ch)]
            assert row["target"] == pytest.approx(t, abs=0) and row["achieved"] == pytest.approx(t - ch * Q20)
    assert by[(2, 7)]["state"] == "FAULT" and by[(0, 7)]["state"] == "HOLD"
    assert by[(2, 0)]["x"] == 8.0 and by[(0, 9)]["y"] == -1.0
    before = {r.node: dict(r.targets) for r in rs}
    for r in rs:
        r.targets.clear()
    assert cli(chan, "shape", "load", str(saved)) == 0
    assert {r.node: r.targets for r in rs} == before
    again = tmp_path / f"again{suffix}"
    assert cli(chan, "shape", "save", str(again), "--layout", str(tmp_path / "l.csv")) == 0
    assert shapes.load_shape(again) == rows


def test_shape_save_of_one_node_uses_its_grid(node, tmp_path):
    from remnant import shapes

    r, chan = node
    assert cli(chan, "shape", "save", str(tmp_path / "s.csv")) == 0
    rows = shapes.load_shape(tmp_path / "s.csv")
    assert len(rows) == 256 and (rows[17]["x"], rows[17]["y"]) == (1.0, -1.0)


def test_status_watch_json_streams_every_refresh(node, capsys):
    import json

    r, chan = node
    assert cli(chan, "status", "--channels", "0-2", "--watch", "--json", "--interval", "0.05",
               "--refreshes", "2") == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [row["channel"] for row in rows] == [0, 1, 2, 0, 1, 2] and all("t" in row for row in rows)


@pytest.mark.parametrize("raw, text", [(1, "keep their shape until START"), (0, "move to a new target at once")])
def test_a_target_says_what_it_does_to_hold_channels(node, capsys, raw, text):
    r, chan = node
    r.params[(PARAMS["hold_needs_start"].id, None)] = raw
    assert cli(chan, "set", "--channel", "3", "--target", "0.1") == 0
    assert text in capsys.readouterr().out
