"""protocol/gen.py: the committed DBC and wire.py are its output, the DBC loads in cantools strict
mode and agrees with wire.py and the schema, node-N DBCs decode without a mask, and a broken
schema is refused with a one-line message."""
from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import cantools
import pytest

from remnant import wire

ROOT = Path(__file__).resolve().parents[2]
GEN = ROOT / "protocol" / "gen.py"
SCHEMA = ROOT / "protocol" / "schema.toml"
DBC = ROOT / "protocol" / "remnant.dbc"


def load_gen():
    spec = importlib.util.spec_from_file_location("remnant_protocol_gen", GEN)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look the module up
    spec.loader.exec_module(mod)
    return mod


gen = load_gen()


def run_gen(*args):
    return subprocess.run([sys.executable, str(GEN), *map(str, args)], capture_output=True,
                          text=True)


@pytest.fixture(scope="module")
def schema():
    return gen.load_schema(SCHEMA)


@pytest.fixture(scope="module")
def db():
    return cantools.database.load_file(str(DBC), strict=True)


def test_committed_outputs_are_generated():
    r = run_gen("--check")
    assert r.returncode == 0, r.stdout + r.stderr


def test_check_reports_a_stale_output(tmp_path):
    text = SCHEMA.read_text()
    old = '{ name = "SAFE_SECANT", value = 3,'
    assert old in text
    edited = tmp_path / "schema.toml"
    edited.write_text(text.replace(old, '{ name = "FIFTH", value = 4 },\n  ' + old))
    r = run_gen("--schema", edited, "--check")
    assert r.returncode == 1
    assert '+VAL_ 32 Law 0 "BASELINE" 1 "NEWTON" 2 "SECANT" 4 "FIFTH" 3' in r.stdout
    assert "FIFTH = 4" in r.stdout  # wire.py too
    assert "out of date" in r.stderr


def test_messages_fd_brs_at_node0_ids(db, schema):
    assert db.dbc.attributes["BusType"].value == "CAN FD"
    assert db.dbc.attributes["ProtocolVersion"].value == wire.PROTOCOL_VERSION == 2
    assert db.dbc.attributes["Baudrate"].value == wire.NOMINAL_BITRATE
    assert db.dbc.attributes["BaudrateCANFD"].value == wire.DATA_BITRATE
    assert len(db.messages) == len(schema.messages)
    for m in db.messages:
        assert m.is_fd and not m.is_extended_frame, m.name
        assert m.dbc.attributes["CANFD_BRS"].value == 1, m.name
        assert m.dbc.attributes["VFrameFormat"].value == 14, m.name  # StandardCAN_FD
        assert m.frame_id & wire.NODE_MASK == 0, m.name
        assert "low 4 bits carry the node" in m.comment
    assert db.get_message_by_name("Heartbeat").cycle_time == wire.HEARTBEAT_MS


def test_wire_agrees_with_dbc(db, schema):
    prefix = {m.name: m.slots.prefix for m in schema.messages if m.slots}
    assert {m.name for m in db.messages} == set(wire.MESSAGE_NAMES.values()) == set(wire.LENGTHS)
    for msg, name in wire.MESSAGE_NAMES.items():
        m = db.get_message_by_name(name)
        assert m.frame_id == int(msg) and m.length == wire.LENGTHS[name], name
        expected = set()
        for field in wire.FIELDS[name].values():
            slots = range(wire.SLOTS[name]) if field.slot else [None]
            for k in slots:
                sname = field.name if k is None else f"{prefix[name]}{k}_{field.name}"
                s = m.get_signal_by_name(sname)
                start = field.start + (k or 0) * wire.SLOT_BITS.get(name, 0)
                assert (s.start, s.length, s.is_signed) == (start, field.bits, field.signed), sname
                assert s.scale == field.scale and (s.unit or "") == field.unit, sname
                assert s.minimum == field.min_raw * field.scale, sname
                assert s.maximum == field.max_raw * field.scale, sname
                assert s.byte_order == "little_endian"
                expected.add(sname)
        assert {s.name for s in m.signals} == expected, name


def test_version_2_layout(db):
    """docs/wire-contract-spec.md, 'Wire changes in protocol version 2'."""
    assert wire.LENGTHS["Heartbeat"] == 20 and wire.FIELDS["Heartbeat"]["AMax"].bits == 32
    assert wire.FIELDS["Heartbeat"]["AMax"].scale == wire.VOLT_SCALE == 2.0 ** -11
    law = db.get_message_by_name("ChannelStatus").get_signal_by_name("Ch6_Law")
    assert law.length == 4
    v = db.get_message_by_name("DriveSegments").get_signal_by_name("Seg3_Voltage")
    assert v.scale == wire.AFRAC_SCALE == 2.0 ** -19 and v.unit == "A_max"
    assert (v.minimum, v.maximum) == (-1.0, 1.0)
    detail = db.get_message_by_name("CommandAck").get_signal_by_name("Detail")
    assert detail.is_signed and detail.length == 32
    assert wire.Opcode.GET_PARAM == 9 and wire.ParamId.A_MAX == 36 and wire.PARAMS["a_max"].readonly


def test_every_enum_is_a_value_table(db, schema):
    checked = 0
    for m in schema.messages:
        dm = db.get_message_by_name(m.name)
        for g in gen.dbc_signals(m):
            if g.field.enum:
                want = {v.value: v.name for v in schema.enums[g.field.enum].values}
                got = {int(k): str(v) for k, v in dm.get_signal_by_name(g.name).choices.items()}
                assert got == want, g.name
                assert want == {int(x): x.name for x in getattr(wire, g.field.enum)}
                checked += 1
    assert checked == 7 + 7 * 3 + 3  # NodeCommand, CommandAck, NodeError, Heartbeat; 7 status slots; SecuredCommand
    param = db.get_message_by_name("NodeCommand").get_signal_by_name("ParamId").choices
    assert {int(k): str(v) for k, v in param.items()} == {
        p.id: p.name.upper() for p in wire.PARAMS.values()}


def test_sentinels_are_named(db):
    ch = db.get_message_by_name("NodeError").get_signal_by_name("Channel").choices
    assert str(ch[wire.CHANNEL_NONE]) == "CHANNEL_NONE" and wire.CHANNEL_NONE == 0xFFFF
    meas = db.get_message_by_name("Measurements")
    for k in range(wire.SLOTS["Measurements"]):
        choices = meas.get_signal_by_name(f"Meas{k}_Remnant").choices
        assert str(choices[wire.REMNANT_SENSOR_LOST]) == "SENSOR_LOST"
    assert wire.REMNANT_SENSOR_LOST == -(1 << 21)


def test_node5_dbc_decodes_without_mask(tmp_path, db):
    out = tmp_path / "node5.dbc"
    r = run_gen("--dbc-node", 5, "--dbc", out)
    assert r.returncode == 0, r.stderr
    db5 = cantools.database.load_file(str(out), strict=True)
    assert sorted(m.frame_id for m in db5.messages) == sorted(m + 5 for m in wire.Message)
    values = {"Count": 2, "Seq": 7, "Slew": 100}
    for k in range(wire.SLOTS["DriveSegments"]):
        values |= {f"Seg{k}_Channel": k, f"Seg{k}_Measure": k % 2, f"Seg{k}_Voltage": -0.5 + k / 64}
    data = db.get_message_by_name("DriveSegments").encode(values)
    back = db5.decode_message(wire.Message.DRIVE_SEGMENTS + 5, data, decode_choices=False)
    assert back == pytest.approx(values)
    assert "node 5's identifier" in db5.get_message_by_name("Heartbeat").comment


def test_node_dbc_rejects_a_node_outside_the_range(tmp_path):
    r = run_gen("--dbc-node", 16, "--dbc", tmp_path / "x.dbc")
    assert r.returncode == 2 and "outside 0..15" in r.stderr


def test_masked_lookup_still_works():
    db = cantools.database.load_file(str(DBC), frame_id_mask=wire.BASE_MASK)
    for msg, name in wire.MESSAGE_NAMES.items():
        for node in (0, 5, 15):
            assert db.get_message_by_frame_id(msg + node).name == name


def test_params_convert_physical_units():
    tol = wire.PARAMS["tol"]
    assert tol.to_raw(1e-3) == 1049 == tol.default_raw and tol.unit == "FS"
    assert wire.PARAMS_BY_ID[wire.ParamId.TIMEOUT_US].name == "timeout_us"
    assert wire.PARAMS["offset"].to_raw(-1.5 * 2 ** -20) == -2  # half away from zero
    assert wire.PARAMS["a0"].to_physical(wire.PARAMS["a0"].to_raw(50.0)) == 50.0
    with pytest.raises(ValueError, match=r"a0 = 3000 V is outside \[.*, 2000\] V"):
        wire.PARAMS["a0"].to_raw(3000)
    with pytest.raises(ValueError, match="finite"):
        wire.PARAMS["gain"].to_raw(float("nan"))
    assert set(wire.PARAMS_BY_ID) == {int(p) for p in wire.ParamId}


def test_enum_docs():
    assert wire.ENUM_DOCS[wire.Error][wire.Error.BAD_PARAM].startswith("unknown parameter")
    assert set(wire.ENUM_DOCS) == {getattr(wire, e) for e in gen.load_schema(SCHEMA).enums}


# (what to replace, by what, a phrase of the one-line error)
BROKEN = [
    ("length = 20", "length = 16", "more than its length"),
    ("count = 7\nbits = 72", "count = 7\nbits = 64", "more than the slot's 64"),
    ('{ name = "SAFE_SECANT", value = 3,', '{ name = "SAFE_SECANT", value = 16,',
     "value SAFE_SECANT = 16 does not fit 4 unsigned bits"),
    ('{ name = "SECANT", value = 2,', '{ name = "NEWTON", value = 2,', "duplicate value name 'NEWTON'"),
    ("id = 36", "id = 35", "duplicate parameter id 35"),
    ("max = 1.0\ndefault = 1e-3", "max = 1.0\ndefault = 2.0", "default 2.0 outside min..max"),
    ("max = 2147483647\ndefault = 1000000", "max = 4294967295\ndefault = 1000000",
     "does not fit the 32-bit signed Value"),
    ('name = "ChannelFirst", bits = 16, max = 1023', 'name = "ChannelFirst", bits = 16, max = 70000',
     "max = 70000 does not fit 16 unsigned bits"),
    ("base = 0x030", "base = 0x020", "duplicate message base"),
    ("base = 0x030", "base = 0x031", "must be a multiple of 16"),
    ('enum = "StopReason", doc = "Why', 'enum = "Stop", doc = "Why', "unknown enum 'Stop'"),
    ('name = "Seq", bits = 8, doc = "Sequence number chosen',
     'name = "Opcode", bits = 8, doc = "Sequence number chosen', "duplicate field name 'Opcode'"),
    ("[protocol]", "[protocol", "cannot read"),
]


@pytest.mark.parametrize("old,new,phrase", BROKEN, ids=[b[2] for b in BROKEN])
def test_broken_schema_is_refused(tmp_path, old, new, phrase):
    text = SCHEMA.read_text()
    assert old in text, "the schema changed: update this case"
    broken = tmp_path / "schema.toml"
    broken.write_text(text.replace(old, new, 1))
    r = run_gen("--schema", broken, "--c-dir", tmp_path / "c")
    assert r.returncode == 1
    assert phrase in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not (tmp_path / "c").exists()


def test_lcm_types_carry_the_enums(tmp_path, schema):
    r = run_gen("--lcm-dir", tmp_path)
    assert r.returncode == 0, r.stderr
    files = sorted(p.name for p in (tmp_path / "remnant_lcm").glob("*.lcm"))
    assert files == sorted(f"{t.name}.lcm" for t in schema.lcm_types)
    text = (tmp_path / "remnant_lcm" / "channel_telemetry_t.lcm").read_text()
    assert "package remnant_lcm;" in text and "struct channel_telemetry_t" in text
    assert "const int8_t CHANNEL_STATE_AWAIT_MEASUREMENT = 3;" in text
    assert "const int8_t LAW_SAFE_SECANT = 3;" in text
    truth = (tmp_path / "remnant_lcm" / "plant_truth_t.lcm").read_text()
    assert "double remnant[n];" in truth and "int16_t channel[n];" in truth


def lcm_gen():
    import shutil
    return shutil.which("lcm-gen") or shutil.which("lcm-gen", path=str(Path(sys.executable).parent))


@pytest.mark.skipif(lcm_gen() is None,
                    reason="lcm-gen not installed (pip install lcm==1.5.3, see requirements-dev.txt)")
def test_lcm_gen_accepts_the_types(tmp_path):
    src, py = tmp_path / "lcm", tmp_path / "py"
    assert run_gen("--lcm-dir", src).returncode == 0
    files = sorted(str(p) for p in (src / "remnant_lcm").glob("*.lcm"))
    subprocess.run([lcm_gen(), "--python", "--ppath", str(py), *files], check=True,
                   capture_output=True)
    code = ("from remnant_lcm import channel_telemetry_t as T, plant_truth_t as P\n"
            "m = T(); m.state = T.CHANNEL_STATE_HOLD; m.law = T.LAW_SECANT\n"
            "b = T.decode(m.encode()); print(b.state, b.law)\n"
            "p = P(); p.n = 2; p.channel = [3, 4]; p.remnant = [0.5, -0.25]\n"
            "q = P.decode(p.encode()); print(list(q.channel), list(q.remnant))\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=py, check=True, capture_output=True,
                         text=True).stdout.splitlines()
    assert out == [f"{wire.ChannelState.HOLD} {wire.Law.SECANT}", "[3, 4] [0.5, -0.25]"]
