"""The host's identifier layouts (remnant.can.codec.LAYOUTS) against the node's
(firmware/can/src/ids.c), and a protocol in the canopen layout."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from remnant.can.codec import LAYOUTS, Protocol, protocol

IDS_C = Path(__file__).resolve().parents[2] / "firmware" / "can" / "src" / "ids.c"


def c_table(name: str) -> dict[str, int]:
    """``[RM_CAN_MSG_NODE_ERROR] = 0x010`` lines of the C table ``name`` -> {"NodeError": 0x10}."""
    text = IDS_C.read_text()
    body = re.search(name + r"\[RM_CAN_MSGS\] = \{(.*?)\};", text, re.S).group(1)
    out = {}
    for key, val in re.findall(r"\[RM_CAN_MSG_(\w+)\] = (\w+)", body):
        out["".join(w.capitalize() for w in key.split("_"))] = val
    return out


def test_canopen_bases_match_the_node():
    c = {k: int(v, 16) for k, v in c_table("canopen_bases").items()}
    assert c == LAYOUTS["canopen"]


def test_canopen_protocol_moves_every_identifier_and_keeps_the_schema_one():
    sch, co = protocol("schema"), protocol("canopen")
    assert set(c_table("schema_bases")) == set(LAYOUTS["canopen"])
    for name, base in LAYOUTS["canopen"].items():
        assert co.base(name) == base and co.frame_id(name, 3) == base + 3
        assert co.fast(name).frame_id == base
        assert co.name_of(base + 5) == name
    assert sch.base("Heartbeat") == 0x700 and sch.name_of(0x700) == "Heartbeat"
    assert co.name_of(0x700) is None  # a CANopen heartbeat is not ours
    msg = co.encode("NodeError", 2, {"Code": -37, "Channel": 4, "Detail": 1}, scaling=False)
    assert msg.arbitration_id == 0x012
    d = co.decode(msg, scaling=False)
    assert d.name == "NodeError" and d.node == 2 and d.signals["Code"] == -37
    assert sch.decode(msg) is None or sch.decode(msg).name != "NodeError"


def test_unknown_layout_refused():
    with pytest.raises(ValueError, match="unknown identifier layout"):
        Protocol(layout="j1939")
