"""`remnant dbc --node N`: a DBC whose identifiers are node N's, so plain cantools (no
frame_id_mask), SavvyCAN or Wireshark decode a node-N capture."""
import cantools
import pytest

from remnant import wire
from remnant.can.codec import Protocol
from remnant.cli import main


@pytest.fixture(scope="module")
def proto():
    return Protocol()


def test_node5_frames_decode_with_the_written_dbc_and_plain_cantools(tmp_path, proto, capsys):
    out = tmp_path / "node5.dbc"
    assert main(["dbc", "--node", "5", "-o", str(out)]) == 0
    assert "node 5" in capsys.readouterr().out
    db = cantools.database.load_file(str(out), strict=True)  # no mask
    assert sorted(m.frame_id for m in db.messages) == sorted(b + 5 for b in wire.MESSAGE_NAMES)
    hb = proto.encode("Heartbeat", 5, {"State": 1, "ProtocolVersion": wire.PROTOCOL_VERSION,
                                       "Channels": 256, "AMax": 1200.0})
    assert hb.arbitration_id == wire.Message.HEARTBEAT + 5
    sig = db.decode_message(hb.arbitration_id, bytes(hb.data))
    assert sig["Channels"] == 256 and sig["AMax"] == 1200.0
    assert str(sig["State"]) == "RUNNING"  # the value tables came along
    assert "node 5's identifier" in db.get_message_by_name("Heartbeat").comment
    ack = proto.encode("CommandAck", 5, {"Seq": 3, "Opcode": wire.Opcode.GET_PARAM,
                                         "Result": wire.Error.BAD_PARAM, "Detail": -7},
                       scaling=False)
    sig = db.decode_message(ack.arbitration_id, bytes(ack.data), decode_choices=False)
    assert (sig["Opcode"], sig["Result"], sig["Detail"]) == (9, -17, -7)
    # the committed DBC (node 0 identifiers) does not know the frame without a mask
    plain = cantools.database.load_file(str(proto_path()), strict=True)
    with pytest.raises(KeyError):
        plain.decode_message(hb.arbitration_id, bytes(hb.data))


def proto_path():
    from remnant.can.dbc import dbc_path

    return dbc_path()


def test_node0_dbc_equals_the_committed_one(capsys):
    assert main(["dbc", "--node", "0"]) == 0
    db = cantools.database.load_string(capsys.readouterr().out, database_format="dbc", strict=True)
    ref = cantools.database.load_file(str(proto_path()), strict=True)
    assert [(m.name, m.frame_id, m.length, len(m.signals)) for m in db.messages] == \
        [(m.name, m.frame_id, m.length, len(m.signals)) for m in ref.messages]


@pytest.mark.parametrize("node", ["-1", str(wire.MAX_NODES)])
def test_bad_node_is_a_clear_error(node, capsys):
    assert main(["dbc", "--node", node]) == 2
    assert f"--node: {node} is not in 0..{wire.MAX_NODES - 1}" in capsys.readouterr().err


def test_unwritable_output_is_a_runtime_failure(tmp_path, capsys):
    assert main(["dbc", "--node", "1", "-o", str(tmp_path / "no" / "such" / "x.dbc")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("remnant: error: cannot write") and err.count("\n") == 1


def test_missing_dbc_is_a_runtime_failure_not_a_traceback(tmp_path, monkeypatch):
    import subprocess
    import sys

    monkeypatch.setenv("REMNANT_DBC", str(tmp_path / "gone.dbc"))
    r = subprocess.run([sys.executable, "-m", "remnant", "dbc", "--node", "1"],
                       capture_output=True, text=True)
    assert r.returncode == 1 and r.stdout == ""
    assert r.stderr == f"remnant: error: REMNANT_DBC={tmp_path / 'gone.dbc'} does not exist\n"
