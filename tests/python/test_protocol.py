"""protocol/remnant.dbc: loads in cantools, matches docs/architecture.md, is up to date."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import cantools
import pytest

ROOT = Path(__file__).resolve().parents[2]
DBC = ROOT / "protocol" / "remnant.dbc"

# base id, name, DLC: docs/architecture.md's table
EXPECTED = [
    (0x020, "NodeCommand", 12),
    (0x030, "CommandAck", 8),
    (0x040, "SetTargets", 64),
    (0x100, "DriveSegments", 64),
    (0x110, "Measurements", 64),
    (0x200, "ChannelStatus", 64),
    (0x300, "NodeError", 8),
    (0x700, "Heartbeat", 16),
]


def load_gen():
    spec = importlib.util.spec_from_file_location("gen_dbc", ROOT / "protocol" / "gen_dbc.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["gen_dbc"] = mod
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def db():
    return cantools.database.load_file(str(DBC), frame_id_mask=0x7F0)


def test_messages_ids_and_lengths(db):
    got = [(m.frame_id, m.name, m.length) for m in db.messages]
    assert sorted(got) == sorted(EXPECTED)


def test_every_message_is_fd_with_brs_and_standard_id(db):
    assert db.dbc.attributes["BusType"].value == "CAN FD"
    for m in db.messages:
        assert m.is_fd, m.name
        assert not m.is_extended_frame, m.name
        assert m.dbc.attributes["CANFD_BRS"].value == 1, m.name
        assert m.frame_id & 0x00F == 0, f"{m.name} must be listed at its node-0 id"
        assert m.comment and "low 4 bits" in m.comment


def test_signals_fit_dlc_and_do_not_overlap(db):
    for m in db.messages:
        used = set()
        for s in m.signals:
            assert s.byte_order == "little_endian", (m.name, s.name)
            bits = set(range(s.start, s.start + s.length))
            assert max(bits) < 8 * m.length, (m.name, s.name)
            assert not bits & used, (m.name, s.name)
            used |= bits


@pytest.mark.parametrize("name,prefix,slots,fields", [
    ("SetTargets", "Tgt", 15, {"Channel": (10, False), "Target": (22, True)}),
    ("DriveSegments", "Seg", 15,
     {"Channel": (10, False), "Measure": (1, False), "Voltage": (21, True)}),
    ("Measurements", "Meas", 15, {"Channel": (10, False), "Remnant": (22, True)}),
    ("ChannelStatus", "Ch", 7,
     {"Channel": (10, False), "State": (3, False), "StopReason": (3, False), "Law": (2, False),
      "Iteration": (8, False), "Amplitude": (21, True), "Error": (22, True)}),
])
def test_repeated_slots(db, name, prefix, slots, fields):
    m = db.get_message_by_name(name)
    for k in range(slots):
        for field, (length, signed) in fields.items():
            s = m.get_signal_by_name(f"{prefix}{k}_{field}")
            assert (s.length, s.is_signed) == (length, signed), s.name
    with pytest.raises(KeyError):
        m.get_signal_by_name(f"{prefix}{slots}_Channel")


def test_units_and_scales(db):
    v = db.get_message_by_name("DriveSegments").get_signal_by_name("Seg3_Voltage")
    assert v.scale == 1 / 2048 and v.unit == "V"
    for msg, sname in [("SetTargets", "Tgt0_Target"), ("Measurements", "Meas14_Remnant"),
                       ("ChannelStatus", "Ch6_Error")]:
        s = db.get_message_by_name(msg).get_signal_by_name(sname)
        assert s.scale == 2.0 ** -20 and s.unit == "FS", sname
        assert s.comment and "2^-20" in s.comment
    assert db.get_message_by_name("DriveSegments").get_signal_by_name("Slew").unit == "V/ms"
    assert db.get_message_by_name("Heartbeat").cycle_time == 100


def test_value_tables(db):
    op = db.get_message_by_name("NodeCommand").get_signal_by_name("Opcode").choices
    assert {int(k): str(v) for k, v in op.items()} == {
        1: "START", 2: "STOP", 3: "ABORT", 4: "QUERY", 5: "SELECT_LAW", 6: "SET_PARAM",
        7: "SET_TARGET_ALL", 8: "CLEAR_FAULT", 64: "SET_TARGETS"}
    law = db.get_message_by_name("NodeCommand").get_signal_by_name("Law").choices
    assert [str(law[i]) for i in range(4)] == ["BASELINE", "NEWTON", "SECANT", "SAFE_SECANT"]
    cs = db.get_message_by_name("ChannelStatus")
    assert [str(cs.get_signal_by_name("Ch0_State").choices[i]) for i in range(7)] == [
        "IDLE", "RESET", "PULSE", "AWAIT_MEASUREMENT", "UPDATE", "HOLD", "FAULT"]
    assert [str(cs.get_signal_by_name("Ch6_StopReason").choices[i]) for i in range(6)] == [
        "NONE", "CONVERGED", "ITERATION_CAP", "UNREACHABLE", "FAULT", "STOPPED"]
    res = db.get_message_by_name("CommandAck").get_signal_by_name("Result").choices
    assert all(int(k) <= 0 for k in res)
    assert str(res[-14]) == "BAD_CHANNEL" and str(res[-32]) == "BAD_LENGTH"


def test_node_in_id_lookup(db):
    for base, name, _ in EXPECTED:
        for node in (0, 5, 15):
            assert db.get_message_by_frame_id(base + node).name == name


def test_roundtrip_full_frames(db):
    m = db.get_message_by_name("DriveSegments")
    values = {"Count": 15, "Seq": 200, "Slew": 1000}
    for k in range(15):
        values[f"Seg{k}_Channel"] = 1023 - k
        values[f"Seg{k}_Measure"] = k % 2
        values[f"Seg{k}_Voltage"] = (-512.0 if k == 0 else (k - 7) * 70.25)
    data = m.encode(values)
    assert len(data) == 64
    back = m.decode(data, decode_choices=False)
    assert back == pytest.approx(values)
    cs = db.get_message_by_name("ChannelStatus")
    values = {"Count": 7}
    for k in range(7):
        values.update({f"Ch{k}_Channel": k * 100, f"Ch{k}_State": 6 - k % 7,
                       f"Ch{k}_StopReason": k % 6, f"Ch{k}_Law": k % 4,
                       f"Ch{k}_Iteration": 255 - k, f"Ch{k}_Amplitude": 511.0 - k,
                       f"Ch{k}_Error": -2.0 + k * 0.5})
    assert cs.decode(cs.encode(values), decode_choices=False) == pytest.approx(values)


def test_committed_files_are_generated():
    gen = load_gen()
    for path, text in gen.outputs().items():
        assert path.read_text() == text, (
            f"{path.relative_to(ROOT)} is stale: run .venv/bin/python protocol/gen_dbc.py")
