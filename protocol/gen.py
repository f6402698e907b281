#!/usr/bin/env python3
"""Generate every side of the remnant wire contract from protocol/schema.toml.

Standard library only (Python >= 3.11, tomllib), so an MCU build needs nothing else.

    python3 protocol/gen.py                       # rewrite protocol/remnant.dbc, host_tools/remnant/wire.py
    python3 protocol/gen.py --check               # exit 1 (with a diff) when a committed output is stale
    python3 protocol/gen.py --c-dir DIR           # DIR/include/remnant_wire.h, DIR/src/remnant_wire.c
    python3 protocol/gen.py --lcm-dir DIR         # DIR/remnant_lcm/<type>.lcm
    python3 protocol/gen.py --dbc-node N --dbc P  # the DBC with node N's identifiers (base + N)

The generated names are fixed in docs/wire-contract-spec.md; protocol/README.md explains the
outputs. A schema error is reported in one line and the exit status is 1.
"""
from __future__ import annotations

import argparse
import difflib
import math
import re
import sys
import tomllib
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SCHEMA_PATH = HERE / "schema.toml"
DBC_PATH = HERE / "remnant.dbc"
WIRE_PY_PATH = ROOT / "host_tools" / "remnant" / "wire.py"

MAX_FIELD_BITS = 32  # every field fits an (u)int32_t, so the codec needs no wider arithmetic
FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
PARAM_RAW_MIN, PARAM_RAW_MAX = -(1 << 31), (1 << 31) - 1  # NodeCommand.Value / CommandAck.Detail
PARAM_SCOPES = ("channel", "node")
LCM_TYPES = ("int8_t", "int16_t", "int32_t", "int64_t", "float", "double", "string", "boolean",
             "byte")
LCM_INT_BITS = {"int8_t": 8, "int16_t": 16, "int32_t": 32, "int64_t": 64, "byte": 8}
CAMEL = re.compile(r"^[A-Z][A-Za-z0-9]*$")
UPPER = re.compile(r"^[A-Z][A-Z0-9_]*$")
LOWER = re.compile(r"^[a-z][a-z0-9_]*$")


class SchemaError(Exception):
    """The schema is inconsistent; the message says where and why."""


# ------------------------------------------------------------------------------------ model
@dataclass
class Format:
    name: str
    scale_log2: int
    unit: str
    doc: str

    @property
    def frac_bits(self) -> int:
        return -self.scale_log2

    @property
    def scale(self) -> Fraction:
        return Fraction(2) ** self.scale_log2


@dataclass
class EnumValue:
    name: str
    value: int
    doc: str


@dataclass
class Enum:
    name: str
    doc: str
    values: list[EnumValue]


@dataclass
class Field:
    name: str
    start: int  # bit offset in the message (slot fields: in slot 0)
    bits: int
    signed: bool
    min: int  # raw
    max: int  # raw
    doc: str
    enum: str | None = None
    format: Format | None = None
    unit: str = ""

    @property
    def scale(self) -> Fraction:
        return self.format.scale if self.format else Fraction(1)


@dataclass
class Slots:
    prefix: str
    count: int
    bits: int
    start: int
    fields: list[Field]


@dataclass
class Message:
    name: str
    base: int
    length: int
    senders: list[str]
    receivers: list[str]
    doc: str
    fields: list[Field]
    slots: Slots | None
    cycle_ms: int | None


@dataclass
class Param:
    id: int
    name: str
    scope: str
    format: Format
    unit: str
    min_raw: int
    max_raw: int
    default_raw: int
    readonly: bool
    enum: str | None
    max_is: str | None
    doc: str


@dataclass
class Sentinel:
    name: str
    value: int
    doc: str
    signal: str | None  # "Message.Field": the DBC names the value there
    label: str


@dataclass
class LcmField:
    name: str
    type: str
    doc: str
    enum: str | None
    array: str | None


@dataclass
class LcmType:
    name: str
    doc: str
    fields: list[LcmField]


@dataclass
class Schema:
    version: int
    id_bits: int
    node_bits: int
    nominal_bitrate: int
    data_bitrate: int
    heartbeat_ms: int
    a_max_limit_v: int
    formats: dict[str, Format]
    sentinels: list[Sentinel]
    enums: dict[str, Enum]
    params: list[Param]
    messages: list[Message]
    nodes: dict[str, str]
    lcm_package: str
    lcm_types: list[LcmType] = field(default_factory=list)

    @property
    def node_mask(self) -> int:
        return (1 << self.node_bits) - 1

    @property
    def base_mask(self) -> int:
        return ((1 << self.id_bits) - 1) & ~self.node_mask


# ------------------------------------------------------------------------------- loading
def _need(table: dict, key: str, where: str, kind=None):
    if key not in table:
        raise SchemaError(f"{where}: missing '{key}'")
    value = table[key]
    if kind is not None and (not isinstance(value, kind) or isinstance(value, bool) and kind is int):
        raise SchemaError(f"{where}: '{key}' must be {getattr(kind, '__name__', kind)}, got {value!r}")
    return value


def _name(value: str, pattern: re.Pattern, where: str, what: str) -> str:
    if not isinstance(value, str) or not pattern.match(value):
        raise SchemaError(f"{where}: {what} {value!r} is not of the form {pattern.pattern}")
    return value


def _unique(items, what: str, where: str):
    seen = set()
    for item in items:
        if item in seen:
            raise SchemaError(f"{where}: duplicate {what} {item!r}")
        seen.add(item)


def _known_keys(table: dict, allowed: set[str], where: str):
    extra = sorted(set(table) - allowed)
    if extra:
        raise SchemaError(f"{where}: unknown key(s) {', '.join(extra)}")


def raw_range(bits: int, signed: bool) -> tuple[int, int]:
    if signed:
        return -(1 << (bits - 1)), (1 << (bits - 1)) - 1
    return 0, (1 << bits) - 1


def round_half_away(x: Fraction) -> int:
    n = math.floor(abs(x) + Fraction(1, 2))
    return n if x >= 0 else -n


def camel_to_snake(name: str) -> str:
    s = re.sub(r"([A-Z]+)([A-Z][a-z])", r"\1_\2", name)
    s = re.sub(r"([a-z0-9])([A-Z])", r"\1_\2", s)
    return s.lower()


def upper_snake(name: str) -> str:
    return camel_to_snake(name).upper()


def _load_formats(doc: dict) -> dict[str, Format]:
    formats = {}
    for name, t in doc.get("formats", {}).items():
        where = f"formats.{name}"
        _name(name, LOWER, where, "format name")
        _known_keys(t, {"scale_log2", "unit", "doc"}, where)
        formats[name] = Format(name, _need(t, "scale_log2", where, int), t.get("unit", ""),
                               t.get("doc", ""))
    if "int" not in formats:
        raise SchemaError("formats: an 'int' format (scale_log2 = 0) is required")
    return formats


def _load_enums(doc: dict, params_doc: list) -> dict[str, Enum]:
    enums = {}
    for name, t in doc.get("enums", {}).items():
        where = f"enums.{name}"
        _name(name, CAMEL, where, "enum name")
        _known_keys(t, {"doc", "values"}, where)
        values = []
        for i, v in enumerate(_need(t, "values", where, list)):
            w = f"{where}.values[{i}]"
            _known_keys(v, {"name", "value", "doc"}, w)
            values.append(EnumValue(_name(_need(v, "name", w), UPPER, w, "value name"),
                                    _need(v, "value", w, int), v.get("doc", "")))
        if not values:
            raise SchemaError(f"{where}: no values")
        _unique([v.name for v in values], "value name", where)
        _unique([v.value for v in values], "value", where)
        enums[name] = Enum(name, t.get("doc", ""), values)
    if "ParamId" in enums:
        raise SchemaError("enums.ParamId: made from [[params]], do not write it")
    enums["ParamId"] = Enum("ParamId", "NodeCommand.ParamId: the parameters of SET_PARAM / GET_PARAM",
                            [EnumValue(str(p.get("name", "")).upper(), p.get("id"), p.get("doc", ""))
                             for p in params_doc])
    return enums


def _field(t: dict, start: int, where: str, formats, enums) -> Field:
    _known_keys(t, {"name", "bits", "signed", "enum", "format", "unit", "min", "max", "doc"}, where)
    name = _name(_need(t, "name", where), CAMEL, where, "field name")
    where = f"{where} ({name})"
    bits = _need(t, "bits", where, int)
    if not 1 <= bits <= MAX_FIELD_BITS:
        raise SchemaError(f"{where}: bits = {bits} outside 1..{MAX_FIELD_BITS}")
    signed = t.get("signed", False)
    if not isinstance(signed, bool):
        raise SchemaError(f"{where}: signed must be true or false")
    lo, hi = raw_range(bits, signed)
    fmin, fmax = t.get("min", lo), t.get("max", hi)
    for key, v in (("min", fmin), ("max", fmax)):
        if not isinstance(v, int) or isinstance(v, bool):
            raise SchemaError(f"{where}: {key} must be a raw integer, got {v!r}")
        if not lo <= v <= hi:
            raise SchemaError(f"{where}: {key} = {v} does not fit {bits} "
                              f"{'signed' if signed else 'unsigned'} bits [{lo}, {hi}]")
    if fmin > fmax:
        raise SchemaError(f"{where}: min {fmin} > max {fmax}")
    fmt = None
    if "format" in t:
        if t["format"] not in formats:
            raise SchemaError(f"{where}: unknown format {t['format']!r}")
        fmt = formats[t["format"]]
    enum = t.get("enum")
    if enum is not None:
        if enum not in enums:
            raise SchemaError(f"{where}: unknown enum {enum!r}")
        for v in enums[enum].values:
            if not lo <= v.value <= hi:
                raise SchemaError(f"{where}: enum {enum} value {v.name} = {v.value} does not fit "
                                  f"{bits} {'signed' if signed else 'unsigned'} bits [{lo}, {hi}]")
    unit = t.get("unit", fmt.unit if fmt else "")
    return Field(name, start, bits, signed, fmin, fmax, t.get("doc", ""), enum, fmt, unit)


def _fields(items: list, start: int, where: str, formats, enums) -> tuple[list[Field], int]:
    out, at = [], start
    for i, t in enumerate(items):
        w = f"{where}.fields[{i}]"
        if "reserved" in t:
            _known_keys(t, {"reserved"}, w)
            n = t["reserved"]
            if not isinstance(n, int) or n < 1:
                raise SchemaError(f"{w}: reserved must be a positive number of bits")
            at += n
            continue
        f = _field(t, at, w, formats, enums)
        out.append(f)
        at += f.bits
    return out, at


def _load_messages(doc: dict, formats, enums, node_bits: int, id_bits: int) -> list[Message]:
    messages = []
    node_mask = (1 << node_bits) - 1
    for i, t in enumerate(doc.get("messages", [])):
        where = f"messages[{i}]"
        _known_keys(t, {"name", "base", "length", "senders", "receivers", "doc", "fields",
                        "slots", "cycle_ms"}, where)
        name = _name(_need(t, "name", where), CAMEL, where, "message name")
        where = f"message {name}"
        base = _need(t, "base", where, int)
        if base & node_mask or not 0 <= base <= (1 << id_bits) - 1 - node_mask:
            raise SchemaError(f"{where}: base 0x{base:03X} must be a multiple of {node_mask + 1} "
                              f"with room for every node below 0x{(1 << id_bits) - 1:X}")
        length = _need(t, "length", where, int)
        if length not in FD_LENGTHS:
            raise SchemaError(f"{where}: length {length} is not a CAN FD frame length {FD_LENGTHS}")
        fields, end = _fields(t.get("fields", []), 0, where, formats, enums)
        slots = None
        if "slots" in t:
            s = t["slots"]
            w = f"{where}.slots"
            _known_keys(s, {"prefix", "count", "bits", "fields"}, w)
            prefix = _name(_need(s, "prefix", w), CAMEL, w, "prefix")
            count = _need(s, "count", w, int)
            sbits = _need(s, "bits", w, int)
            if count < 1 or sbits < 1:
                raise SchemaError(f"{w}: count and bits must be positive")
            sfields, send = _fields(_need(s, "fields", w, list), end, w, formats, enums)
            if send - end > sbits:
                raise SchemaError(f"{w}: fields take {send - end} bits, more than the slot's {sbits}")
            slots = Slots(prefix, count, sbits, end, sfields)
            end += count * sbits
        if end > 8 * length:
            raise SchemaError(f"{where}: fields take {end} bits, more than its length "
                              f"({length} bytes = {8 * length} bits)")
        names = [f.name for f in fields] + ([f.name for f in slots.fields] if slots else [])
        _unique(names, "field name", where)
        cycle = t.get("cycle_ms")
        if cycle is not None and (not isinstance(cycle, int) or cycle < 1):
            raise SchemaError(f"{where}: cycle_ms must be a positive integer")
        messages.append(Message(name, base, length, list(t.get("senders", [])),
                                list(t.get("receivers", [])), t.get("doc", ""), fields, slots,
                                cycle))
    _unique([m.name for m in messages], "message name", "messages")
    _unique([m.base for m in messages], "message base", "messages")
    _unique([m.slots.prefix for m in messages if m.slots], "slot prefix", "messages")
    return messages


def _phys_to_raw(value, fmt: Format, where: str, key: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SchemaError(f"{where}: {key} must be a finite number, got {value!r}")
    raw = round_half_away(Fraction(value) / fmt.scale)
    if not PARAM_RAW_MIN <= raw <= PARAM_RAW_MAX:
        raise SchemaError(f"{where}: {key} = {value} is raw {raw} in format {fmt.name}, which does "
                          f"not fit the 32-bit signed Value [{PARAM_RAW_MIN}, {PARAM_RAW_MAX}]")
    return raw


def _load_params(doc: dict, formats, enums) -> list[Param]:
    params = []
    for i, t in enumerate(doc.get("params", [])):
        where = f"params[{i}]"
        _known_keys(t, {"id", "name", "scope", "format", "unit", "min", "max", "default",
                        "readonly", "enum", "max_is", "doc"}, where)
        name = _name(_need(t, "name", where), LOWER, where, "parameter name")
        where = f"param {name}"
        pid = _need(t, "id", where, int)
        if not 1 <= pid <= 255:
            raise SchemaError(f"{where}: id {pid} outside 1..255 (NodeCommand.ParamId)")
        scope = _need(t, "scope", where)
        if scope not in PARAM_SCOPES:
            raise SchemaError(f"{where}: scope {scope!r} is not one of {PARAM_SCOPES}")
        fname = _need(t, "format", where)
        if fname not in formats:
            raise SchemaError(f"{where}: unknown format {fname!r}")
        fmt = formats[fname]
        raws = {k: _phys_to_raw(_need(t, k, where), fmt, where, k) for k in ("min", "max", "default")}
        if raws["min"] > raws["max"]:
            raise SchemaError(f"{where}: min {t['min']} > max {t['max']}")
        if not raws["min"] <= raws["default"] <= raws["max"]:
            raise SchemaError(f"{where}: default {t['default']} outside min..max "
                              f"[{t['min']}, {t['max']}]")
        enum = t.get("enum")
        if enum is not None:
            if enum not in enums:
                raise SchemaError(f"{where}: unknown enum {enum!r}")
            for v in enums[enum].values:
                if not raws["min"] <= v.value <= raws["max"]:
                    raise SchemaError(f"{where}: enum {enum} value {v.name} = {v.value} outside "
                                      f"min..max")
        readonly = t.get("readonly", False)
        if not isinstance(readonly, bool):
            raise SchemaError(f"{where}: readonly must be true or false")
        params.append(Param(pid, name, scope, fmt, t.get("unit", fmt.unit), raws["min"],
                            raws["max"], raws["default"], readonly, enum, t.get("max_is"),
                            t.get("doc", "")))
    _unique([p.id for p in params], "parameter id", "params")
    _unique([p.name for p in params], "parameter name", "params")
    return params


def _load_sentinels(doc: dict, messages: list[Message]) -> list[Sentinel]:
    out = []
    for name, t in doc.get("sentinels", {}).items():
        where = f"sentinels.{name}"
        _name(name, UPPER, where, "sentinel name")
        _known_keys(t, {"value", "doc", "signal", "label"}, where)
        value = _need(t, "value", where, int)
        signal = t.get("signal")
        if signal is not None:
            mname, _, fname = signal.partition(".")
            msg = next((m for m in messages if m.name == mname), None)
            fields = (msg.fields + (msg.slots.fields if msg.slots else [])) if msg else []
            f = next((f for f in fields if f.name == fname), None)
            if f is None:
                raise SchemaError(f"{where}: signal {signal!r} names no message field")
            lo, hi = raw_range(f.bits, f.signed)
            if not lo <= value <= hi:
                raise SchemaError(f"{where}: value {value} does not fit {signal} [{lo}, {hi}]")
        out.append(Sentinel(name, value, t.get("doc", ""), signal, t.get("label", name)))
    return out


def _load_telemetry(doc: dict, enums) -> tuple[str, list[LcmType]]:
    tel = doc.get("telemetry", {})
    package = tel.get("package", "remnant_lcm")
    _name(package, LOWER, "telemetry", "package")
    types = []
    for i, t in enumerate(tel.get("types", [])):
        where = f"telemetry.types[{i}]"
        _known_keys(t, {"name", "doc", "fields"}, where)
        name = _name(_need(t, "name", where), LOWER, where, "type name")
        where = f"telemetry type {name}"
        fields = []
        for j, f in enumerate(_need(t, "fields", where, list)):
            w = f"{where}.fields[{j}]"
            _known_keys(f, {"name", "type", "doc", "enum", "array"}, w)
            fname = _name(_need(f, "name", w), LOWER, w, "field name")
            ftype = _need(f, "type", w)
            if ftype not in LCM_TYPES:
                raise SchemaError(f"{w} ({fname}): type {ftype!r} is not one of {LCM_TYPES}")
            enum = f.get("enum")
            if enum is not None:
                if enum not in enums:
                    raise SchemaError(f"{w} ({fname}): unknown enum {enum!r}")
                if ftype not in LCM_INT_BITS:
                    raise SchemaError(f"{w} ({fname}): enum on a non-integer type {ftype}")
                lo, hi = raw_range(LCM_INT_BITS[ftype], True)
                for v in enums[enum].values:
                    if not lo <= v.value <= hi:
                        raise SchemaError(f"{w} ({fname}): enum {enum} value {v.name} does not "
                                          f"fit {ftype}")
            array = f.get("array")
            if array is not None:
                size = next((x for x in fields if x.name == array), None)
                if size is None or size.type not in LCM_INT_BITS or size.array:
                    raise SchemaError(f"{w} ({fname}): array size {array!r} must be an earlier "
                                      f"integer field")
            fields.append(LcmField(fname, ftype, f.get("doc", ""), enum, array))
        _unique([f.name for f in fields], "field name", where)
        consts = [f"{upper_snake(f.enum)}_{v.name}" for f in fields if f.enum
                  for v in enums[f.enum].values]
        _unique(consts, "constant (two fields with the same enum?)", where)
        types.append(LcmType(name, t.get("doc", ""), fields))
    _unique([t.name for t in types], "type name", "telemetry")
    return package, types


def load_schema(path: Path = SCHEMA_PATH) -> Schema:
    try:
        doc = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise SchemaError(f"cannot read {path}: {exc}") from None
    try:
        return _build(doc)
    except (TypeError, AttributeError, ValueError) as exc:  # a table where a value was expected...
        raise SchemaError(f"malformed schema: {exc}") from None


def _build(doc: dict) -> Schema:
    p = _need(doc, "protocol", "schema", dict)
    ints = {k: _need(p, k, "protocol", int) for k in
            ("version", "id_bits", "node_bits", "nominal_bitrate", "data_bitrate", "heartbeat_ms",
             "a_max_limit_v")}
    if not 0 <= ints["version"] <= 255:
        raise SchemaError("protocol: version must fit 8 bits (Heartbeat.ProtocolVersion)")
    if not 1 <= ints["node_bits"] < ints["id_bits"] <= 29:
        raise SchemaError("protocol: need 1 <= node_bits < id_bits <= 29")
    formats = _load_formats(doc)
    params_doc = doc.get("params", [])
    enums = _load_enums(doc, params_doc)
    params = _load_params(doc, formats, enums)
    for e in enums.values():
        for v in e.values:
            if not isinstance(v.value, int) or not -(1 << 31) <= v.value < (1 << 31):
                raise SchemaError(f"enums.{e.name}: value {v.name} must be a 32-bit integer")
    messages = _load_messages(doc, formats, enums, ints["node_bits"], ints["id_bits"])
    sentinels = _load_sentinels(doc, messages)
    nodes = dict(doc.get("nodes", {}))
    for m in messages:
        for n in m.senders + m.receivers:
            _name(n, UPPER, f"message {m.name}", "node")
            nodes.setdefault(n, "")
    package, types = _load_telemetry(doc, enums)
    schema = Schema(formats=formats, sentinels=sentinels, enums=enums, params=params,
                    messages=messages, nodes=nodes, lcm_package=package, lcm_types=types, **ints)
    _check_c_names(schema)
    return schema


def _check_c_names(s: Schema):
    """Every generated C identifier once: two schema names can map to the same macro."""
    names = [f"RM_WIRE_{k}" for k in ("PROTOCOL_VERSION", "NODE_BITS", "NODE_MASK", "BASE_MASK",
                                       "HEARTBEAT_MS", "A_MAX_LIMIT_V", "NOMINAL_BITRATE",
                                       "DATA_BITRATE", "E_SIZE", "E_RANGE", "PARAM_SCOPE_CHANNEL",
                                       "PARAM_SCOPE_NODE", "PARAM_COUNT")]
    names += [f"RM_WIRE_FMT_{f.upper()}_FRAC_BITS" for f in s.formats]
    names += [f"RM_WIRE_{x.name}" for x in s.sentinels]
    for e in s.enums.values():
        u = upper_snake(e.name)
        names += [f"RM_WIRE_{u}_{v.name}" for v in e.values] + [f"RM_WIRE_{u}_MIN", f"RM_WIRE_{u}_MAX"]
    for p in s.params:
        names += [f"RM_WIRE_PARAM_{p.name.upper()}_{k}" for k in
                  ("MIN", "MAX", "DEFAULT", "SCOPE", "READONLY")]
    for m in s.messages:
        u = upper_snake(m.name)
        names += [f"RM_WIRE_{u}_{k}" for k in ("BASE", "LENGTH")]
        if m.slots:
            names.append(f"RM_WIRE_{u}_SLOTS")
        for f in all_fields(m):
            names += [f"RM_WIRE_{u}_{upper_snake(f.name)}_{k}" for k in ("BITS", "MIN", "MAX")]
    _unique(names, "generated C name", "schema")


def all_fields(m: Message) -> list[Field]:
    return m.fields + (m.slots.fields if m.slots else [])


# ------------------------------------------------------------------------------------ C
def c_int(v: int) -> str:
    if v == -(1 << 31):
        return "(-2147483647 - 1)"
    if v < 0:
        return f"({v})"
    return f"{v}u" if v > (1 << 31) - 1 else str(v)


def c_type(f: Field) -> str:
    for w in (8, 16, 32):
        if f.bits <= w:
            return f"{'int' if f.signed else 'uint'}{w}_t"
    raise AssertionError(f.bits)


def c_comment(text: str) -> str:
    return text.replace("*/", "* /")


def render_c(s: Schema) -> dict[str, str]:
    return {"include/remnant_wire.h": _c_header(s), "src/remnant_wire.c": _c_source(s)}


def _c_header(s: Schema) -> str:
    o = []
    w = o.append
    w("/* remnant_wire.h: the remnant wire contract (GENERATED by protocol/gen.py from")
    w(" * protocol/schema.toml; do not edit). Integer only: ids, sizes, enums, parameters and the")
    w(" * pack/unpack codec of every CAN message. See protocol/README.md. */")
    w("#ifndef REMNANT_WIRE_H")
    w("#define REMNANT_WIRE_H")
    w("")
    w("#include <stddef.h>")
    w("#include <stdint.h>")
    w("")
    w("#ifdef __cplusplus")
    w('extern "C" {')
    w("#endif")
    w("")
    w("/* ---- protocol */")
    for k, v in (("PROTOCOL_VERSION", s.version), ("NODE_BITS", s.node_bits),
                 ("HEARTBEAT_MS", s.heartbeat_ms), ("A_MAX_LIMIT_V", s.a_max_limit_v),
                 ("NOMINAL_BITRATE", s.nominal_bitrate), ("DATA_BITRATE", s.data_bitrate)):
        w(f"#define RM_WIRE_{k} {c_int(v)}")
    w(f"#define RM_WIRE_NODE_MASK 0x{s.node_mask:03X}  /* ID = base + node */")
    w(f"#define RM_WIRE_BASE_MASK 0x{s.base_mask:03X}")
    w("")
    w("/* ---- fixed-point formats: physical = raw * 2^-FRAC_BITS */")
    for f in s.formats.values():
        w(f"#define RM_WIRE_FMT_{f.name.upper()}_FRAC_BITS {f.frac_bits}  /* {c_comment(f.doc)} */")
    w("")
    w("/* ---- sentinels */")
    for x in s.sentinels:
        w(f"#define RM_WIRE_{x.name} {c_int(x.value)}  /* {c_comment(x.doc)} */")
    w("")
    w("/* ---- codec results (negative, like every remnant error) */")
    w("#define RM_WIRE_E_SIZE (-1)   /* buffer too small (pack) or length differs (unpack), or NULL */")
    w("#define RM_WIRE_E_RANGE (-2)  /* a value does not fit its field's bits (pack) */")
    w("")
    w("/* ---- enumerations */")
    for e in s.enums.values():
        u = upper_snake(e.name)
        w(f"/* {c_comment(e.doc)} */")
        w("typedef enum {")
        for v in e.values:
            doc = f"  /* {c_comment(v.doc)} */" if v.doc else ""
            w(f"    RM_WIRE_{u}_{v.name} = {v.value},{doc}")
        w(f"}} rm_wire_{camel_to_snake(e.name)}_t;")
        w(f"#define RM_WIRE_{u}_MIN {c_int(min(v.value for v in e.values))}")
        w(f"#define RM_WIRE_{u}_MAX {c_int(max(v.value for v in e.values))}")
        w("")
    w("/* ---- parameters (SET_PARAM / GET_PARAM); MIN/MAX/DEFAULT are raw values of the")
    w(" * parameter's format, carried in NodeCommand.Value / CommandAck.Detail */")
    w("#define RM_WIRE_PARAM_SCOPE_CHANNEL 0")
    w("#define RM_WIRE_PARAM_SCOPE_NODE 1")
    w(f"#define RM_WIRE_PARAM_COUNT {len(s.params)}")
    for p in s.params:
        u = p.name.upper()
        bound = f", max also <= {p.max_is}" if p.max_is else ""
        w(f"/* {u}: {c_comment(p.doc)} [{p.unit or p.format.name}, format {p.format.name}{bound}] */")
        w(f"#define RM_WIRE_PARAM_{u}_MIN {c_int(p.min_raw)}")
        w(f"#define RM_WIRE_PARAM_{u}_MAX {c_int(p.max_raw)}")
        w(f"#define RM_WIRE_PARAM_{u}_DEFAULT {c_int(p.default_raw)}")
        w(f"#define RM_WIRE_PARAM_{u}_SCOPE RM_WIRE_PARAM_SCOPE_{p.scope.upper()}")
        w(f"#define RM_WIRE_PARAM_{u}_READONLY {int(p.readonly)}")
    w("/* X(NAME, id, scope, min, max, dflt, readonly) for every parameter */")
    w("#define RM_WIRE_PARAMS(X) \\")
    for p in s.params:
        u = p.name.upper()
        w(f"    X({u}, {p.id}, RM_WIRE_PARAM_{u}_SCOPE, RM_WIRE_PARAM_{u}_MIN, "
          f"RM_WIRE_PARAM_{u}_MAX, RM_WIRE_PARAM_{u}_DEFAULT, RM_WIRE_PARAM_{u}_READONLY) \\")
    w("")
    w("")
    w("/* ---- messages: ID = BASE + node; field MIN/MAX are raw */")
    for m in s.messages:
        u = upper_snake(m.name)
        sn = camel_to_snake(m.name)
        w(f"/* {m.name}: {c_comment(m.doc)} */")
        w(f"#define RM_WIRE_{u}_BASE 0x{m.base:03X}")
        w(f"#define RM_WIRE_{u}_LENGTH {m.length}")
        if m.slots:
            w(f"#define RM_WIRE_{u}_SLOTS {m.slots.count}")
        for f in all_fields(m):
            fu = upper_snake(f.name)
            w(f"#define RM_WIRE_{u}_{fu}_BITS {f.bits}")
            w(f"#define RM_WIRE_{u}_{fu}_MIN {c_int(f.min)}")
            w(f"#define RM_WIRE_{u}_{fu}_MAX {c_int(f.max)}")
        if m.slots:
            w("typedef struct {")
            for f in m.slots.fields:
                w(f"    {c_type(f)} {camel_to_snake(f.name)};  /* {c_comment(f.doc)} */")
            w(f"}} rm_wire_{sn}_slot_t;")
        w("typedef struct {")
        for f in m.fields:
            w(f"    {c_type(f)} {camel_to_snake(f.name)};  /* {c_comment(f.doc)} */")
        if m.slots:
            w(f"    rm_wire_{sn}_slot_t slot[RM_WIRE_{u}_SLOTS];")
        w(f"}} rm_wire_{sn}_t;")
        w(f"int rm_wire_{sn}_pack(uint8_t *dst, size_t size, const rm_wire_{sn}_t *src);")
        w(f"int rm_wire_{sn}_unpack(rm_wire_{sn}_t *dst, const uint8_t *src, size_t size);")
        w("")
    w("/* pack: returns LENGTH (every slot packed), RM_WIRE_E_SIZE if size < LENGTH, RM_WIRE_E_RANGE")
    w(" * if a value does not fit its field (dst untouched then). unpack: returns 0, or")
    w(" * RM_WIRE_E_SIZE if size != LENGTH; decodes every slot (the receiver checks Count). */")
    w("")
    w("/* The Error enum's name (\"BAD_PARAM\") or NULL; its documentation or \"unknown error\". */")
    w("const char *rm_wire_error_name(int code);")
    w("const char *rm_wire_error_text(int code);")
    w("")
    w("#ifdef __cplusplus")
    w("}")
    w("#endif")
    w("")
    w("#endif /* REMNANT_WIRE_H */")
    return "\n".join(o) + "\n"


C_SEXT = """\
/* two's complement of 32 bits to int32_t (narrower fields: inline, see _c_get) */
static int32_t rm_wire_sext32(uint32_t raw)
{
    int64_t sign = (int64_t)1 << 31;
    return (int32_t)((int64_t)raw - (((int64_t)raw & sign) << 1));
}
"""

C_FITS_U = """\
static int rm_wire_fits_u(uint32_t v, unsigned bits)
{
    return bits >= 32u || v <= ((1u << bits) - 1u);
}
"""

C_FITS_S = """\
static int rm_wire_fits_s(int32_t v, unsigned bits) /* bits <= 31 (32: no test needed) */
{
    int32_t lim = (int32_t)1 << (bits - 1u);
    return v >= -lim && v < lim;
}
"""


def _c_fits(f: Field, expr: str) -> str | None:
    """The range test of a field, or None when its C type cannot hold a value outside it."""
    if f.bits in (8, 16, 32):
        return None
    if f.signed:
        return f"!rm_wire_fits_s({expr}, {f.bits}u)"
    return f"!rm_wire_fits_u({expr}, {f.bits}u)"


def _c_bytes(f: Field, at: int):
    """The bytes a field at bit offset ``at`` (little-endian / Intel bit order: bit ``at`` is bit
    at % 8 of byte at / 8) touches, as (byte index, left shift of the field's raw value into it;
    negative = right shift)."""
    first, sh = divmod(at, 8)
    last = (at + f.bits - 1) // 8
    return [(first + d, sh - 8 * d) for d in range(last - first + 1)]


def _c_mask(bits: int) -> str:
    return f"0x{(1 << bits) - 1:X}u"


def _c_put(f: Field, expr: str, ptr: str, at: int) -> str:
    """Straight-line pack of one field: every position is a constant, so each byte is one shift
    and one OR into the zeroed frame (the generator, not the MCU, works out the bit layout)."""
    raw = f"(uint32_t){expr}" if f.signed or c_type(f) != "uint32_t" else expr
    if f.bits < 32:
        raw = f"({raw} & {_c_mask(f.bits)})"
    parts = []
    for byte, sh in _c_bytes(f, at):
        v = "r" if sh == 0 else (f"(r << {sh}u)" if sh > 0 else f"(r >> {-sh}u)")
        parts.append(f"{ptr}[{byte}] = (uint8_t)({ptr}[{byte}] | (uint8_t){v});")
    return "{ const uint32_t r = " + raw + "; " + " ".join(parts) + " }"


def _c_assign(f: Field, lhs: str, raw: str) -> str:
    """``lhs`` = the field's value from ``raw`` (its bits at the bottom, nothing above them)."""
    if f.signed and f.bits == 32:
        get = "rm_wire_sext32(r)"
    elif f.signed:
        # the value bits minus the sign bit's weight: no 64-bit arithmetic, no implementation-
        # defined conversion (both terms fit int32_t)
        get = f"(int32_t)(r & {_c_mask(f.bits - 1)}) - (int32_t)(r & 0x{1 << (f.bits - 1):X}u)"
    else:
        get = "r"
    t = c_type(f)
    if t != ("int32_t" if f.signed else "uint32_t"):
        get = f"({t})({get})"
    return "{ const uint32_t r = " + raw + "; " + f"{lhs} = {get};" + " }"


def _c_get(f: Field, lhs: str, ptr: str, at: int) -> str:
    """Straight-line unpack of one field: its bytes shifted into place, masked, sign-extended."""
    terms = []
    for byte, sh in _c_bytes(f, at):
        b = f"(uint32_t){ptr}[{byte}]"  # the field's bits of this byte go -sh bits up
        terms.append(b if sh == 0 else (f"({b} << {-sh}u)" if sh < 0 else f"({b} >> {sh}u)"))
    raw = " | ".join(terms)
    if f.bits < 32 and not (at % 8 == 0 and f.bits % 8 == 0):  # neighbours' bits share its bytes
        raw = f"({raw}) & {_c_mask(f.bits)}"
    return _c_assign(f, lhs, raw)


def _c_word_slot(w, sl: Slots, member, ptr: str, pack: bool):
    """A byte-aligned slot of at most 32 bits as one word: pack ORs every field into it and
    stores its bytes, unpack loads its bytes once and shifts each field out of it."""
    nbytes = sl.bits // 8
    if pack:
        terms = []
        for f in sl.fields:
            raw = f"(uint32_t){member(f)}" if f.signed or c_type(f) != "uint32_t" else member(f)
            if f.bits < 32:
                raw = f"({raw} & {_c_mask(f.bits)})"
            sh = f.start - sl.start
            terms.append(raw if sh == 0 else f"({raw} << {sh}u)")
        w(f"        const uint32_t v = {' | '.join(terms)};")
        w("        " + " ".join(f"{ptr}[{j}] = (uint8_t)({'v' if j == 0 else f'v >> {8 * j}u'});"
                            for j in range(nbytes)))
    else:
        w("        const uint32_t v = " + " | ".join(
            f"(uint32_t){ptr}[0]" if j == 0 else f"((uint32_t){ptr}[{j}] << {8 * j}u)"
            for j in range(nbytes)) + ";")
        for f in sl.fields:
            sh = f.start - sl.start
            raw = "v" if sh == 0 else f"(v >> {sh}u)"
            if sh + f.bits < sl.bits:  # fields above it in the word
                raw = f"{raw} & {_c_mask(f.bits)}"
            w(f"        {_c_assign(f, member(f), raw)}")


def _c_each_field(w, m: Message, emit, struct: str, buf: str):
    """One ``emit(field, member, byte pointer, bit offset)`` statement per field of ``m``, every
    bit offset a constant: when the slots are byte aligned (start and size multiples of 8) a loop
    over the slots with a byte pointer per slot (a slot of <= 32 bits as one word), else the slots
    unrolled (pack and unpack differ only in ``emit`` and the struct pointer)."""
    for f in m.fields:
        w(f"    {emit(f, f'{struct}->{camel_to_snake(f.name)}', buf, f.start)}")
    sl = m.slots
    if not sl:
        return
    member = lambda f, k: f"{struct}->slot[{k}].{camel_to_snake(f.name)}"  # noqa: E731
    if sl.start % 8 == 0 and sl.bits % 8 == 0:
        const = "const " if buf == "src" else ""
        w(f"    for (unsigned k = 0u; k < RM_WIRE_{upper_snake(m.name)}_SLOTS; k++) {{")
        w(f"        {const}uint8_t *p = {buf} + {sl.start // 8}u + {sl.bits // 8}u * k;")
        if sl.bits <= 32:
            _c_word_slot(w, sl, lambda f: member(f, "k"), "p", pack=emit is _c_put)
        else:
            for f in sl.fields:
                w(f"        {emit(f, member(f, 'k'), 'p', f.start - sl.start)}")
        w("    }")
    else:
        for k in range(sl.count):
            for f in sl.fields:
                w(f"    {emit(f, member(f, k), buf, f.start + sl.bits * k)}")


def _c_source(s: Schema) -> str:
    o = []
    w = o.append
    w("/* remnant_wire.c: GENERATED by protocol/gen.py from protocol/schema.toml; do not edit.")
    w(" * Integer-only pack/unpack of every remnant CAN message, and the error names. */")
    w('#include "remnant_wire.h"')
    w("")
    w("#include <string.h>")
    w("")
    fields = [f for m in s.messages for f in all_fields(m)]
    if any(f.signed and f.bits == 32 for f in fields):
        w(C_SEXT)
    if any(_c_fits(f, "") and not f.signed for f in fields):
        w(C_FITS_U)
    if any(_c_fits(f, "") and f.signed for f in fields):
        w(C_FITS_S)
    for m in s.messages:
        u = upper_snake(m.name)
        sn = camel_to_snake(m.name)
        sl = m.slots
        checks = [c for f in m.fields if (c := _c_fits(f, f"src->{camel_to_snake(f.name)}"))]
        schecks = ([c for f in sl.fields if (c := _c_fits(f, f"src->slot[k].{camel_to_snake(f.name)}"))]
                   if sl else [])
        w(f"int rm_wire_{sn}_pack(uint8_t *dst, size_t size, const rm_wire_{sn}_t *src)")
        w("{")
        w(f"    if (dst == NULL || src == NULL || size < RM_WIRE_{u}_LENGTH) {{")
        w("        return RM_WIRE_E_SIZE;")
        w("    }")
        if checks:
            w(f"    if ({(' ||' + chr(10) + '        ').join(checks)}) {{")
            w("        return RM_WIRE_E_RANGE;")
            w("    }")
        if schecks:
            w(f"    for (unsigned k = 0u; k < RM_WIRE_{u}_SLOTS; k++) {{")
            w(f"        if ({(' ||' + chr(10) + '            ').join(schecks)}) {{")
            w("            return RM_WIRE_E_RANGE;")
            w("        }")
            w("    }")
        w(f"    memset(dst, 0, RM_WIRE_{u}_LENGTH);")
        _c_each_field(w, m, _c_put, "src", "dst")
        w(f"    return RM_WIRE_{u}_LENGTH;")
        w("}")
        w("")
        w(f"int rm_wire_{sn}_unpack(rm_wire_{sn}_t *dst, const uint8_t *src, size_t size)")
        w("{")
        w(f"    if (dst == NULL || src == NULL || size != RM_WIRE_{u}_LENGTH) {{")
        w("        return RM_WIRE_E_SIZE;")
        w("    }")
        _c_each_field(w, m, _c_get, "dst", "src")
        w("    return 0;")
        w("}")
        w("")
    err = s.enums.get("Error")
    for kind, default in (("name", "NULL"), ("text", '"unknown error"')):
        w(f"const char *rm_wire_error_{kind}(int code)")
        w("{")
        w("    switch (code) {")
        for v in (err.values if err else []):
            text = v.name if kind == "name" else (v.doc or v.name)
            w(f"    case RM_WIRE_ERROR_{v.name}:")
            w(f"        return {c_string(text)};")
        w("    default:")
        w(f"        return {default};")
        w("    }")
        w("}")
        w("")
    return "\n".join(o).rstrip("\n") + "\n"


def c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


# ------------------------------------------------------------------------------- Python
def py_float(x: Fraction) -> str:
    return repr(float(x))


def py_dict(w, decl: str, items):
    """A one-line-per-entry dict literal ``decl = {key: value, ...}``."""
    w(f"{decl} = {{")
    for key, value in items:
        w(f"    {key}: {value},")
    w("}")


def render_python(s: Schema) -> str:
    o = []
    w = o.append
    w('"""The remnant wire contract: GENERATED by protocol/gen.py from protocol/schema.toml.')
    w("")
    w("Do not edit: change the schema and run `python3 protocol/gen.py`. Every host module takes its")
    w("wire numbers from here (see docs/wire-contract-spec.md for the names).")
    w('"""')
    w("from __future__ import annotations")
    w("")
    w("from dataclasses import dataclass")
    w("from enum import IntEnum")
    w("")
    w("from remnant._param import Param  # hand-written (remnant/_param.py); here it is only data")
    w("")
    for k, v in (("PROTOCOL_VERSION", s.version), ("NODE_BITS", s.node_bits),
                 ("NODE_MASK", f"0x{s.node_mask:03X}"), ("BASE_MASK", f"0x{s.base_mask:03X}"),
                 ("MAX_NODES", 1 << s.node_bits), ("HEARTBEAT_MS", s.heartbeat_ms),
                 ("A_MAX_LIMIT_V", s.a_max_limit_v), ("NOMINAL_BITRATE", s.nominal_bitrate),
                 ("DATA_BITRATE", s.data_bitrate)):
        w(f"{k} = {v}")
    for x in s.sentinels:
        w(f"{x.name} = {x.value}  # {x.doc}")
    w("")
    w("")
    w("@dataclass(frozen=True)")
    w("class Format:")
    w("    name: str")
    w("    frac_bits: int")
    w("    scale: float")
    w("    unit: str")
    w("    doc: str")
    w("")
    w("")
    for f in s.formats.values():
        w(f"{f.name.upper()}_SCALE = {py_float(f.scale)}  # 2**{f.scale_log2}")
    w("FORMATS: dict[str, Format] = {")
    for f in s.formats.values():
        w(f"    {f.name!r}: Format({f.name!r}, {f.frac_bits}, {f.name.upper()}_SCALE, {f.unit!r},")
        w(f"                {f.doc!r}),")
    w("}")
    w("")
    for e in s.enums.values():
        w("")
        w(f"class {e.name}(IntEnum):")
        w(f"    {e.doc!r}")
        w("")
        for v in e.values:
            w(f"    {v.name} = {v.value}")
    w("")
    w("")
    w("ENUM_DOCS: dict[type, dict[IntEnum, str]] = {")
    for e in s.enums.values():
        w(f"    {e.name}: {{")
        for v in e.values:
            w(f"        {e.name}.{v.name}: {v.doc!r},")
        w("    },")
    w("}")
    w("")
    w("")
    w("class Message(IntEnum):")
    w('    """Message bases: ID = base + node."""')
    w("")
    for m in s.messages:
        w(f"    {upper_snake(m.name)} = 0x{m.base:03X}")
    w("")
    w("")
    py_dict(w, "MESSAGE_NAMES: dict[Message, str]",
            ((f"Message.{upper_snake(m.name)}", repr(m.name)) for m in s.messages))
    py_dict(w, "LENGTHS: dict[str, int]", ((repr(m.name), m.length) for m in s.messages))
    py_dict(w, "SLOTS: dict[str, int]",
            ((repr(m.name), m.slots.count) for m in s.messages if m.slots))
    w("")
    w("")
    w("@dataclass(frozen=True)")
    w("class Field:")
    w('    """A field of a message (slot fields: start in slot 0, slot k at start + k * slot_bits)."""')
    w("")
    w("    name: str")
    w("    start: int")
    w("    bits: int")
    w("    signed: bool")
    w("    scale: float")
    w("    unit: str")
    w("    min_raw: int")
    w("    max_raw: int")
    w("    enum: str | None")
    w("    slot: bool")
    w("")
    w("")
    w("# DBC name -> field name -> Field; SLOT_BITS: DBC name -> bits of one slot")
    w("FIELDS: dict[str, dict[str, Field]] = {")
    for m in s.messages:
        w(f"    {m.name!r}: {{")
        for f in all_fields(m):
            slot = m.slots is not None and f in m.slots.fields
            w(f"        {f.name!r}: Field({f.name!r}, {f.start}, {f.bits}, {f.signed}, "
              f"{py_float(f.scale)}, {f.unit!r}, {f.min}, {f.max}, {f.enum!r}, {slot}),")
        w("    },")
    w("}")
    py_dict(w, "SLOT_BITS: dict[str, int]",
            ((repr(m.name), m.slots.bits) for m in s.messages if m.slots))
    w("")
    w("")
    w("PARAMS: dict[str, Param] = {")
    for p in s.params:
        w(f"    {p.name!r}: Param({p.id}, {p.name!r}, {p.scope!r}, {p.format.name!r}, {p.unit!r},")
        w(f"                {py_float(p.format.scale)}, {p.min_raw}, {p.max_raw}, {p.default_raw}, "
          f"{p.readonly}, {p.enum!r}, {p.max_is!r},")
        w(f"                {p.doc!r}),")
    w("}")
    w("PARAMS_BY_ID: dict[int, Param] = {p.id: p for p in PARAMS.values()}")
    return "\n".join(o) + "\n"


# ------------------------------------------------------------------------------------ DBC
DBC_NS = ("NS_DESC_ CM_ BA_DEF_ BA_ VAL_ CAT_DEF_ CAT_ FILTER BA_DEF_DEF_ EV_DATA_ ENVVAR_DATA_ "
          "SGTYPE_ SGTYPE_VAL_ BA_DEF_SGTYPE_ BA_SGTYPE_ SIG_TYPE_REF_ VAL_TABLE_ SIG_GROUP_ "
          "SIG_VALTYPE_ SIGTYPE_VALTYPE_ BO_TX_BU_ BA_DEF_REL_ BA_REL_ BA_DEF_DEF_REL_ BU_SG_REL_ "
          "BU_EV_REL_ BU_BO_REL_ SG_MUL_VAL_").split()
# Vector's frame formats; 14 = StandardCAN_FD (every remnant frame: 11-bit id, FD, BRS)
VFRAME_FORMATS = (["StandardCAN", "ExtendedCAN", "reserved", "J1939PG"] + ["reserved"] * 10
                  + ["StandardCAN_FD", "ExtendedCAN_FD"])
VFRAME_STANDARD_FD = 14


@dataclass
class DbcSignal:
    name: str
    field: Field
    start: int
    slot: int | None = None  # slot index of a slot field


def dbc_signals(m: Message) -> list[DbcSignal]:
    out = [DbcSignal(f.name, f, f.start) for f in m.fields]
    if m.slots:
        for k in range(m.slots.count):
            out += [DbcSignal(f"{m.slots.prefix}{k}_{f.name}", f, f.start + k * m.slots.bits, k)
                    for f in m.slots.fields]
    return out


def dbc_num(raw: int, scale: Fraction) -> str:
    return str(raw) if scale == 1 else repr(float(raw * scale))


def dbc_str(text: str) -> str:
    return '"' + text.replace('"', "'") + '"'


def render_dbc(s: Schema, node: int = 0) -> str:
    """The DBC, by hand (no cantools): messages at node `node`'s identifiers, CAN FD + BRS."""
    o = []
    w = o.append
    w(f'VERSION "{s.version}"')
    w("")
    w("")
    w("NS_ : ")
    o += [f"\t{n}" for n in DBC_NS]
    w("")
    w("BS_:")
    w("")
    w(f"BU_: {' '.join(s.nodes)}")
    w("")
    sigs = {m.name: dbc_signals(m) for m in s.messages}
    ident = {m.name: m.base + node for m in s.messages}
    for m in s.messages:
        w("")
        w(f"BO_ {ident[m.name]} {m.name}: {m.length} {m.senders[0] if m.senders else 'Vector__XXX'}")
        recv = ",".join(m.receivers) or "Vector__XXX"
        for g in sigs[m.name]:
            f = g.field
            w(f" SG_ {g.name} : {g.start}|{f.bits}@1{'-' if f.signed else '+'} "
              f"({dbc_num(1, f.scale)},0) [{dbc_num(f.min, f.scale)}|{dbc_num(f.max, f.scale)}] "
              f"{dbc_str(f.unit)} {recv}")
    w("")
    for m in s.messages:
        if len(m.senders) > 1:
            w(f"BO_TX_BU_ {ident[m.name]} : {','.join(m.senders)};")
    w("")
    w("")
    for n, doc in s.nodes.items():
        if doc:
            w(f"CM_ BU_ {n} {dbc_str(doc)};")
    mask = s.node_mask
    where = ("its node-0 identifier" if node == 0 else f"node {node}'s identifier (base + {node})")
    rule = (f"Listed at {where}: ID = base + node, the low {s.node_bits} bits carry the node "
            f"(0..{mask}); receivers mask them off.")
    for m in s.messages:
        w(f"CM_ BO_ {ident[m.name]} {dbc_str(f'{m.doc} {rule}'.strip())};")
        for g in sigs[m.name]:
            f = g.field
            text = " ".join(x for x in (f.doc, f.format.doc if f.format and f.format.name != "int"
                                        else "") if x)
            if text:
                w(f"CM_ SG_ {ident[m.name]} {g.name} {dbc_str(text)};")
    attrs = [
        ('BA_DEF_  "BusType" STRING ;', 'BA_DEF_DEF_  "BusType" "";', 'BA_ "BusType" "CAN FD";'),
        ('BA_DEF_  "DBName" STRING ;', 'BA_DEF_DEF_  "DBName" "";',
         f'BA_ "DBName" "remnant{"" if node == 0 else f"_node{node}"}";'),
        ('BA_DEF_  "ProtocolVersion" INT 0 255;', 'BA_DEF_DEF_  "ProtocolVersion" 0;',
         f'BA_ "ProtocolVersion" {s.version};'),
        (f'BA_DEF_  "Baudrate" INT 1 {max(1000000, s.nominal_bitrate)};',
         'BA_DEF_DEF_  "Baudrate" 500000;', f'BA_ "Baudrate" {s.nominal_bitrate};'),
        (f'BA_DEF_  "BaudrateCANFD" INT 1 {max(16000000, s.data_bitrate)};',
         'BA_DEF_DEF_  "BaudrateCANFD" 2000000;', f'BA_ "BaudrateCANFD" {s.data_bitrate};'),
        ('BA_DEF_ BO_  "CANFD_BRS" ENUM  "0","1";', 'BA_DEF_DEF_  "CANFD_BRS" "1";', None),
        ('BA_DEF_ BO_  "GenMsgCycleTime" INT 0 65535;', 'BA_DEF_DEF_  "GenMsgCycleTime" 0;', None),
        ('BA_DEF_ BO_  "VFrameFormat" ENUM  ' + ",".join(f'"{x}"' for x in VFRAME_FORMATS) + ";",
         'BA_DEF_DEF_  "VFrameFormat" "StandardCAN";', None),
    ]
    o += [a[0] for a in attrs] + [a[1] for a in attrs] + [a[2] for a in attrs if a[2]]
    for m in s.messages:
        w(f'BA_ "CANFD_BRS" BO_ {ident[m.name]} 1;')
        w(f'BA_ "VFrameFormat" BO_ {ident[m.name]} {VFRAME_STANDARD_FD};')
        if m.cycle_ms:
            w(f'BA_ "GenMsgCycleTime" BO_ {ident[m.name]} {m.cycle_ms};')
    named = {}
    for x in s.sentinels:
        if x.signal:
            named.setdefault(x.signal, []).append((x.value, x.label))
    for m in s.messages:
        for g in sigs[m.name]:
            f = g.field
            pairs = [(v.value, v.name) for v in s.enums[f.enum].values] if f.enum else []
            pairs += named.get(f"{m.name}.{f.name}", [])
            if pairs:
                w(f"VAL_ {ident[m.name]} {g.name} " + " ".join(f'{v} "{n}"' for v, n in pairs) + " ;")
    return "\n".join(o) + "\n"


# ------------------------------------------------------------------------------------ LCM
def render_lcm(s: Schema) -> dict[str, str]:
    """One .lcm file per telemetry type; `enum = X` adds X's values as const members."""
    out = {}
    for t in s.lcm_types:
        o = [f"// {t.name}: GENERATED by protocol/gen.py from protocol/schema.toml; do not edit.",
             f"package {s.lcm_package};", ""]
        if t.doc:
            o.append(f"// {t.doc}")
        o += [f"struct {t.name}", "{"]
        for f in t.fields:
            decl = f"{f.name}[{f.array}]" if f.array else f.name
            o.append(f"    {f.type} {decl};" + (f"  // {f.doc}" if f.doc else ""))
        for f in t.fields:
            if f.enum:
                e = s.enums[f.enum]
                o += ["", f"    // {f.name}: {e.name} ({e.doc})" if e.doc else f"    // {f.name}: {e.name}"]
                o += [f"    const {f.type} {upper_snake(e.name)}_{v.name} = {v.value};"
                      for v in e.values]
        o.append("}")
        out[f"{s.lcm_package}/{t.name}.lcm"] = "\n".join(o) + "\n"
    return out


# ------------------------------------------------------------------------------------ CLI
def committed_outputs(s: Schema) -> dict[Path, str]:
    return {DBC_PATH: render_dbc(s), WIRE_PY_PATH: render_python(s)}


def write_tree(root: Path, files: dict[str, str]):
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)  # always: the build tool compares its mtime with the schema's


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="gen.py", description=__doc__.splitlines()[0])
    ap.add_argument("--schema", type=Path, default=SCHEMA_PATH, help="schema (default: %(default)s)")
    ap.add_argument("--check", action="store_true",
                    help="write nothing; exit 1 with a diff when a committed output is stale")
    ap.add_argument("--c-dir", type=Path, help="write include/remnant_wire.h and src/remnant_wire.c here")
    ap.add_argument("--lcm-dir", type=Path, help="write <package>/<type>.lcm here")
    ap.add_argument("--dbc-node", type=int, metavar="N", help="with --dbc: identifiers of node N")
    ap.add_argument("--dbc", type=Path, metavar="PATH", help="with --dbc-node: the DBC to write")
    args = ap.parse_args(argv)
    if (args.dbc_node is None) != (args.dbc is None):
        ap.error("--dbc-node and --dbc go together")
    try:
        schema = load_schema(args.schema)
        if args.dbc_node is not None and not 0 <= args.dbc_node <= schema.node_mask:
            ap.error(f"--dbc-node {args.dbc_node} outside 0..{schema.node_mask}")
        if args.c_dir:
            write_tree(args.c_dir, render_c(schema))
        if args.lcm_dir:
            write_tree(args.lcm_dir, render_lcm(schema))
        if args.dbc_node is not None:
            args.dbc.parent.mkdir(parents=True, exist_ok=True)
            args.dbc.write_text(render_dbc(schema, args.dbc_node))
        if args.check:
            return check(schema)
        if not (args.c_dir or args.lcm_dir or args.dbc):
            for path, text in committed_outputs(schema).items():
                if not path.exists() or path.read_text() != text:
                    path.write_text(text)
                    print(f"wrote {path.relative_to(ROOT)}")
    except SchemaError as exc:
        print(f"gen.py: {args.schema}: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        print(f"gen.py: {exc}", file=sys.stderr)
        return 1
    return 0


def check(schema: Schema) -> int:
    stale = 0
    for path, text in committed_outputs(schema).items():
        old = path.read_text() if path.exists() else ""
        if old != text:
            stale += 1
            rel = path.relative_to(ROOT)
            sys.stdout.writelines(difflib.unified_diff(
                old.splitlines(True), text.splitlines(True), f"{rel} (committed)",
                f"{rel} (generated)", n=1))
    if stale:
        print(f"gen.py: {stale} file(s) out of date: run python3 protocol/gen.py", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
