"""The codec against cantools on the same DBC: node-in-ID, round trips, and the fast path."""
import random

import cantools
import numpy as np
import pytest

from remnant import wire
from remnant.can.codec import Protocol
from remnant.can.dbc import dbc_path


@pytest.fixture(scope="module")
def proto():
    return Protocol()


@pytest.fixture(scope="module")
def masked_db():
    return cantools.database.load_file(str(dbc_path()), frame_id_mask=wire.BASE_MASK)


def _random_raw(msg, rng):
    """Random raw values of every signal within the signal's width and its DBC min/max."""
    out = {}
    for s in msg.signals:
        lo, hi = (-(1 << (s.length - 1)), (1 << (s.length - 1)) - 1) if s.is_signed else (0, (1 << s.length) - 1)
        if s.minimum is not None:
            lo = max(lo, int(round((s.minimum - s.offset) / s.scale)))
        if s.maximum is not None:
            hi = min(hi, int(round((s.maximum - s.offset) / s.scale)))
        out[s.name] = rng.randint(lo, hi)
    return out


def test_every_message_is_fd_and_at_node_zero(proto):
    bases = {name: base for base, name in wire.MESSAGE_NAMES.items()}
    for m in proto.db.messages:
        assert m.frame_id & wire.NODE_MASK == 0
        assert m.length == wire.LENGTHS[m.name]
        assert m.frame_id == bases[m.name]
        assert proto.frame_id(m.name, 5) == m.frame_id + 5
        assert proto.split_id(m.frame_id + 5) == (m.frame_id, 5)
        assert proto.name_of(m.frame_id + 15) == m.name


def test_encode_decode_round_trip_against_cantools(proto, masked_db):
    rng = random.Random(1)
    for m in proto.db.messages:
        for node in (0, 3, 15):
            raw = _random_raw(m, rng)
            msg = proto.encode(m.name, node, raw, scaling=False)
            assert msg.is_fd and msg.bitrate_switch and not msg.is_extended_id
            assert msg.arbitration_id == m.frame_id + node
            ref_msg = masked_db.get_message_by_frame_id(msg.arbitration_id)
            assert ref_msg.name == m.name
            ref = ref_msg.decode(bytes(msg.data), scaling=False, decode_choices=False)
            assert ref == raw
            dec = proto.decode(msg, scaling=False)
            assert dec.name == m.name and dec.node == node and dec.signals == raw


def test_decode_rejects_wrong_length_and_unknown_id(proto):
    assert proto.decode(0x100, bytes(8)) is None
    assert proto.decode(0x7E0, bytes(8)) is None


def test_fast_path_matches_cantools_every_message(proto):
    rng = random.Random(2)
    for m in proto.db.messages:
        lay = proto.fast(m.name)
        for _ in range(50):
            raw = _random_raw(m, rng)
            data = bytes(m.encode(raw, scaling=False))
            hdr, slots = lay.unpack(data, count=lay.n_slots)
            flat = dict(hdr)
            for i, vals in enumerate(slots):
                for f, v in zip(lay.slot_fields, vals):
                    flat[f"{lay.slot_prefix}{i}_{f}"] = v
            assert flat == raw
            assert lay.pack(hdr, slots) == data


def test_fast_batch_matches_cantools(proto):
    rng = random.Random(3)
    for name in ("DriveSegments", "Measurements", "SetTargets", "ChannelStatus"):
        m = proto.message(name)
        lay = proto.fast(name)
        raws = [_random_raw(m, rng) for _ in range(40)]
        data = np.frombuffer(b"".join(bytes(m.encode(r, scaling=False)) for r in raws),
                             dtype=np.uint8).reshape(len(raws), m.length)
        out = lay.unpack_batch(data)
        for k, raw in enumerate(raws):
            for f in lay.header:
                assert out[f.name][k] == raw[f.name]
            for i in range(lay.n_slots):
                for f in lay.slot_fields:
                    assert out[f][k, i] == raw[f"{lay.slot_prefix}{i}_{f}"]
        header = {f.name: out[f.name] for f in lay.header}
        slots = {f: out[f] for f in lay.slot_fields}
        assert lay.pack_batch(header, slots, len(raws)).tobytes() == data.tobytes()


def test_drive_segments_layout_as_documented(proto):
    lay = proto.fast("DriveSegments")
    assert lay.slot_fields == ("Channel", "Measure", "Voltage")
    assert lay.n_slots == 15
    assert lay.slot_scale("Voltage") == wire.AFRAC_SCALE  # a fraction of the node's A_max
    assert proto.fast("Measurements").slot_scale("Remnant") == wire.REMNANT_SCALE


def test_fast_layouts_agree_with_the_generated_wire_fields(proto):
    """The DBC (read by cantools) and wire.py (generated from the same schema) describe every
    field alike: the plant's fast path and the host constants cannot drift apart."""
    for m in proto.db.messages:
        lay = proto.fast(m.name)
        fields = wire.FIELDS[m.name]
        assert [f.name for f in lay.header] == [f.name for f in fields.values() if not f.slot]
        assert lay.slot_fields == tuple(f.name for f in fields.values() if f.slot)
        assert lay.n_slots == wire.SLOTS.get(m.name, 0)
        for f in lay.header + [s for specs in lay.slot_specs[:1] for s in specs]:
            w = fields[f.name.split("_", 1)[1] if f.name not in fields else f.name]
            assert (f.start, f.length, f.signed, f.scale) == (w.start, w.bits, w.signed, w.scale)


def test_slot_helpers(proto):
    sig = proto.slot_signals("SetTargets", [{"Channel": 5, "Target": 0.125}], {"Seq": 9})
    assert sig["Count"] == 1 and sig["Tgt0_Channel"] == 5
    msg = proto.encode("SetTargets", 2, sig)
    dec = proto.decode(msg)
    assert dec.node == 2
    assert proto.slots_of("SetTargets", dec.signals) == [{"Channel": 5, "Target": 0.125}]


def test_choices(proto):
    assert proto.value_of("NodeCommand", "Opcode", "QUERY") == 4
    assert proto.choices("CommandAck", "Result")[0] == "OK"
    assert proto.value_of("CommandAck", "Result", "BAD_CHANNEL") < 0
