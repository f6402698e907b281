"""The protocol codec: messages of ``remnant.dbc`` (via cantools), identifiers ``base + node``.

Everything about layouts comes from the DBC. Two ways to encode/decode:

* :meth:`Protocol.encode` / :meth:`Protocol.decode`: cantools (physical values, choices as
  names optional), for commands, acks, status: anything off the hot path.
* :class:`FastLayout` (``Protocol.fast(name)``): the same DBC signals compiled once to
  (start bit, length, signedness) and packed/unpacked with one Python integer per frame
  (``int.from_bytes``, shifts and masks): ~10x cheaper than cantools per frame. Used by the
  plant for DriveSegments and Measurements. ``tests/python/test_can_codec.py`` checks it against
  cantools on the same DBC. Repeated slots (``Seg0_Channel`` .. ``Seg14_Channel``) are exposed as
  :attr:`FastLayout.slots` (prefix, fields, count).

The node number lives in the low 4 bits of the identifier: ``id = base + node``. The bases are
the DBC's (layout ``schema``) or, with ``protocol("canopen")`` (the tools' ``--ids canopen``,
default ``$REMNANT_IDS``), those of the node's ``--ids canopen`` (``firmware/can/src/ids.c``,
checked against this table by ``tests/python/test_can_ids_layout.py``): clear of CANopen's
predefined set, NodeError first.
"""
from __future__ import annotations

import argparse
import copy
import os
import re
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Iterable, Mapping, NamedTuple, Sequence

from remnant.can.dbc import load_database
from remnant.wire import BASE_MASK, MAX_NODES, NODE_MASK

_SLOT_RE = re.compile(r"^([A-Za-z]+?)(\d+)_(\w+)$")

IDS_ENV = "REMNANT_IDS"
#: identifier bases (node 0) per layout; None: the DBC's own
LAYOUTS: dict[str, dict[str, int] | None] = {
    "schema": None,
    "canopen": {"NodeError": 0x010, "NodeCommand": 0x020, "CommandAck": 0x030, "SetTargets": 0x040,
                "SecuredCommand": 0x050, "SecuredTargets": 0x060, "DriveSegments": 0x680,
                "Measurements": 0x690, "ChannelStatus": 0x6A0, "Heartbeat": 0x780},
}


def ids_layout(text: str) -> str:
    """argparse type of ``--ids``: a layout name."""
    if text not in LAYOUTS:
        raise argparse.ArgumentTypeError(f"unknown identifier layout {text!r} (schema or canopen)")
    return text


def add_ids_argument(p) -> None:
    """``--ids schema|canopen``: the node's identifier layout (default ``$REMNANT_IDS`` or schema)."""
    p.add_argument("--ids", type=ids_layout, default=os.environ.get(IDS_ENV, "schema"), metavar="LAYOUT",
                   help="CAN identifier layout of the node(s): schema (the DBC's) or canopen (as "
                        "remnant-node --ids canopen); default $REMNANT_IDS or schema")


class Decoded(NamedTuple):
    name: str
    node: int
    signals: dict


@dataclass(frozen=True)
class FieldSpec:
    name: str
    start: int
    length: int
    signed: bool
    scale: float
    offset: float

    @property
    def mask(self) -> int:
        return (1 << self.length) - 1


class FastLayout:
    """Pack/unpack of one DBC message with Python integers (little-endian signals only)."""

    def __init__(self, message) -> None:
        self.name = message.name
        self.frame_id = message.frame_id
        self.length = message.length
        self.fields: dict[str, FieldSpec] = {}
        for s in message.signals:
            if s.byte_order != "little_endian":
                raise ValueError(f"{message.name}.{s.name}: only little-endian signals have a fast path")
            self.fields[s.name] = FieldSpec(s.name, s.start, s.length, bool(s.is_signed),
                                            float(s.scale), float(s.offset))
        # repeated slots: prefix -> {index: {field: spec}}
        groups: dict[str, dict[int, dict[str, FieldSpec]]] = {}
        self.header: list[FieldSpec] = []
        for f in self.fields.values():
            m = _SLOT_RE.match(f.name)
            if m:
                groups.setdefault(m.group(1), {}).setdefault(int(m.group(2)), {})[m.group(3)] = f
            else:
                self.header.append(f)
        self.slot_prefix = None
        self.slot_fields: tuple[str, ...] = ()
        self.slot_specs: list[tuple[FieldSpec, ...]] = []
        if groups:
            if len(groups) != 1:
                raise ValueError(f"{message.name}: more than one slot group {sorted(groups)}")
            (prefix, slots), = groups.items()
            idx = sorted(slots)
            if idx != list(range(len(idx))):
                raise ValueError(f"{message.name}: slot indices not 0..n-1")
            names = tuple(slots[0])
            for i in idx:
                if tuple(slots[i]) != names:
                    raise ValueError(f"{message.name}: slot {i} has fields {tuple(slots[i])}")
            self.slot_prefix = prefix
            self.slot_fields = names
            self.slot_specs = [tuple(slots[i][n] for n in names) for i in idx]
        self._compile_numpy()
        # flat tuples for speed
        self._h = [(f.name, f.start, f.mask, f.length, f.signed) for f in self.header]
        self._s = [tuple((f.start, f.mask, f.length, f.signed) for f in specs) for specs in self.slot_specs]

    def _compile_numpy(self) -> None:
        import numpy as np

        def group(specs):
            length = specs[0].length
            if any(f.length != length or f.signed != specs[0].signed for f in specs):
                raise ValueError(f"{self.name}: slot fields of unequal width")
            starts = np.array([f.start for f in specs], dtype=np.intp)
            return (starts[:, None] + np.arange(length)[None, :], length, specs[0].signed)

        self._np_header = {f.name: group([f]) for f in self.header}
        self._np_slots = {n: group([s[i] for s in self.slot_specs])
                          for i, n in enumerate(self.slot_fields)}

    @staticmethod
    def _weights(length: int):
        import numpy as np

        return (np.int64(1) << np.arange(length, dtype=np.int64))

    def unpack_batch(self, data) -> dict:
        """Decode many frames at once: ``data`` is an (N, length) uint8 array. Returns raw int64
        arrays: header fields (N,) by name, slot fields (N, n_slots) by field name."""
        import numpy as np

        bits = np.unpackbits(np.ascontiguousarray(data, dtype=np.uint8), axis=1, bitorder="little")
        out = {}
        for table, squeeze in ((self._np_header, True), (self._np_slots, False)):
            for name, (idx, length, signed) in table.items():
                v = bits[:, idx].astype(np.int64) @ self._weights(length)
                if signed:
                    v -= (v >> (length - 1)) << length
                out[name] = v[:, 0] if squeeze else v
        return out

    def pack_batch(self, header: Mapping[str, Any], slots: Mapping[str, Any], n: int):
        """Encode ``n`` frames at once from raw arrays (header (n,), slot fields (n, n_slots));
        missing fields are 0. Returns an (n, length) uint8 array."""
        import numpy as np

        bits = np.zeros((n, self.length * 8), dtype=np.uint8)
        for table, values in ((self._np_header, header), (self._np_slots, slots)):
            for name, v in values.items():
                idx, length, _signed = table[name]
                v = np.asarray(v, dtype=np.int64).reshape(n, -1)
                bits[:, idx] = ((v[:, :, None] >> np.arange(length)) & 1).astype(np.uint8)
        return np.packbits(bits, axis=1, bitorder="little")

    @property
    def n_slots(self) -> int:
        return len(self.slot_specs)

    def field(self, name: str) -> FieldSpec:
        return self.fields[name]

    def slot_scale(self, field: str) -> float:
        return self.slot_specs[0][self.slot_fields.index(field)].scale

    # -------------------------------------------------------------- raw integers
    def _header_of(self, x: int) -> dict[str, int]:
        """Raw header values of the frame whose bytes are the little-endian integer ``x``."""
        out = {}
        for name, start, mask, length, signed in self._h:
            v = (x >> start) & mask
            if signed and v >> (length - 1):
                v -= 1 << length
            out[name] = v
        return out

    def unpack_header(self, data: bytes) -> dict[str, int]:
        return self._header_of(int.from_bytes(data, "little"))

    def unpack(self, data: bytes, count: int | None = None) -> tuple[dict[str, int], list[tuple[int, ...]]]:
        """Raw header values and the raw slot tuples ``0..count-1`` (``count`` = the ``Count``
        header field when not given, clipped to the number of slots)."""
        x = int.from_bytes(data, "little")
        hdr = self._header_of(x)
        if count is None:
            count = hdr.get("Count", self.n_slots)
        count = max(0, min(count, self.n_slots))
        slots = []
        for specs in self._s[:count]:
            vals = []
            for start, mask, length, signed in specs:
                v = (x >> start) & mask
                if signed and v >> (length - 1):
                    v -= 1 << length
                vals.append(v)
            slots.append(tuple(vals))
        return hdr, slots

    def pack(self, header: Mapping[str, int], slots: Sequence[Sequence[int]] = ()) -> bytes:
        """Bytes of a frame from raw header values and raw slot tuples (in ``slot_fields``
        order). Values are truncated to their field width (two's complement)."""
        if len(slots) > self.n_slots:
            raise ValueError(f"{self.name}: {len(slots)} slots (max {self.n_slots})")
        x = 0
        for name, start, mask, _l, _s in self._h:
            v = header.get(name, 0)
            x |= (int(v) & mask) << start
        for specs, vals in zip(self._s, slots):
            for (start, mask, _l, _s), v in zip(specs, vals):
                x |= (int(v) & mask) << start
        return x.to_bytes(self.length, "little")


class Protocol:
    """The messages of the DBC, addressed by name and node."""

    def __init__(self, db=None, layout: str = "schema") -> None:
        self.db = db if db is not None else load_database()
        self.layout = layout
        bases = LAYOUTS[ids_layout_checked(layout)]
        if bases is not None:  # a copy: the cached DBC stays the schema's
            self.db = copy.deepcopy(self.db)
            for m in self.db.messages:
                if m.name not in bases:
                    raise ValueError(f"layout {layout} has no identifier for {m.name}")
                m.frame_id = bases[m.name]
        self._by_base = {m.frame_id: m for m in self.db.messages}
        self._by_name = {m.name: m for m in self.db.messages}
        for m in self.db.messages:
            if m.frame_id & NODE_MASK:
                raise ValueError(f"{m.name}: DBC identifier 0x{m.frame_id:03x} is not a node-0 base")
        self._fast: dict[str, FastLayout] = {}

    # ---------------------------------------------------------------- identifiers
    def message(self, name: str):
        return self._by_name[name]

    def base(self, name: str) -> int:
        return self._by_name[name].frame_id

    def frame_id(self, name: str, node: int) -> int:
        if not 0 <= node < MAX_NODES:
            raise ValueError(f"node {node} out of range 0..{MAX_NODES - 1}")
        return self._by_name[name].frame_id + node

    def length(self, name: str) -> int:
        return self._by_name[name].length

    @staticmethod
    def split_id(can_id: int) -> tuple[int, int]:
        """(base, node) of an identifier."""
        return can_id & BASE_MASK, can_id & NODE_MASK

    def name_of(self, can_id: int) -> str | None:
        m = self._by_base.get(can_id & BASE_MASK)
        return m.name if m is not None else None

    def choices(self, name: str, signal: str) -> dict[int, str]:
        sig = self._by_name[name].get_signal_by_name(signal)
        return {int(k): str(v) for k, v in (sig.choices or {}).items()}

    def value_of(self, name: str, signal: str, label: str) -> int:
        for k, v in self.choices(name, signal).items():
            if v == label:
                return k
        raise KeyError(f"{name}.{signal} has no choice {label!r}")

    # ---------------------------------------------------------------- cantools path
    def encode_data(self, name: str, signals: Mapping[str, Any], *, scaling: bool = True) -> bytes:
        m = self._by_name[name]
        full = {s.name: 0 for s in m.signals}
        full.update(signals)
        return bytes(m.encode(full, scaling=scaling, strict=True))

    def encode(self, name: str, node: int, signals: Mapping[str, Any], *, scaling: bool = True):
        """A :class:`can.Message` (CAN FD, BRS) for ``name`` addressed to/from ``node``.
        Missing signals are 0."""
        import can

        return can.Message(arbitration_id=self.frame_id(name, node), is_extended_id=False,
                           is_fd=True, bitrate_switch=True,
                           data=self.encode_data(name, signals, scaling=scaling))

    def decode(self, msg_or_id, data: bytes | None = None, *, scaling: bool = True,
               decode_choices: bool = False) -> Decoded | None:
        """Decode a :class:`can.Message` (or ``(can_id, data)``); None for unknown identifiers
        or frames of the wrong length."""
        if data is None:
            can_id, data = msg_or_id.arbitration_id, bytes(msg_or_id.data)
        else:
            can_id = msg_or_id
        m = self._by_base.get(can_id & BASE_MASK)
        if m is None or len(data) != m.length:
            return None
        sig = m.decode(bytes(data), scaling=scaling, decode_choices=decode_choices)
        return Decoded(m.name, can_id & NODE_MASK, dict(sig))

    # ---------------------------------------------------------------- fast path
    def fast(self, name: str) -> FastLayout:
        lay = self._fast.get(name)
        if lay is None:
            lay = self._fast[name] = FastLayout(self._by_name[name])
        return lay

    # ---------------------------------------------------------------- slot helpers
    def slot_signals(self, name: str, slots: Iterable[Mapping[str, Any]], header: Mapping[str, Any]) -> dict:
        """A cantools signal dict from header signals and a list of per-slot dicts
        (``{"Channel": 5, "Target": 0.1}`` -> ``Tgt0_Channel``...); ``Count`` filled in."""
        lay = self.fast(name)
        out = dict(header)
        n = 0
        for i, slot in enumerate(slots):
            if i >= lay.n_slots:
                raise ValueError(f"{name}: more than {lay.n_slots} slots")
            for k, v in slot.items():
                out[f"{lay.slot_prefix}{i}_{k}"] = v
            n = i + 1
        if "Count" in lay.fields and "Count" not in out:
            out["Count"] = n
        return out

    def slots_of(self, name: str, signals: Mapping[str, Any]) -> list[dict]:
        """The used slots (``0..Count-1``) of decoded ``signals`` as a list of dicts."""
        lay = self.fast(name)
        n = int(signals.get("Count", lay.n_slots))
        n = max(0, min(n, lay.n_slots))
        return [{f: signals[f"{lay.slot_prefix}{i}_{f}"] for f in lay.slot_fields} for i in range(n)]


def ids_layout_checked(layout: str) -> str:
    if layout not in LAYOUTS:
        raise ValueError(f"unknown identifier layout {layout!r} (schema or canopen)")
    return layout


def protocol(layout: str | None = None) -> Protocol:
    """The protocol of the installed/source DBC in an identifier layout (default
    ``$REMNANT_IDS`` or schema; cached per layout)."""
    return _protocol(layout or os.environ.get(IDS_ENV, "schema"))


@lru_cache(maxsize=4)
def _protocol(layout: str) -> Protocol:
    return Protocol(layout=layout)

