"""The generated C codec (protocol/gen.py --c-dir) agrees bit for bit with cantools on the DBC.

For every message and raw-value vectors (schema min, schema max, the extremes of the field's
bits, pseudo-random) a C program packs the values and prints the bytes, and unpacks the bytes
cantools encoded and prints the values. It is built by gcc under the firmware's warnings; its
output is compared with cantools'. The generated C must hold no floating-point type.
"""
from __future__ import annotations

import platform
import random
import re
import shutil
import subprocess
import sys
from pathlib import Path

import cantools
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_protocol import gen  # noqa: E402  (the generator module, loaded once)

DBC = ROOT / "protocol" / "remnant.dbc"
CFLAGS = ["-std=c11", "-O1", "-Wall", "-Wextra", "-Wconversion", "-Wshadow", "-Wpedantic",
          "-Werror"]

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")


@pytest.fixture(scope="module")
def schema():
    return gen.load_schema()


@pytest.fixture(scope="module")
def cdir(tmp_path_factory, schema):
    d = tmp_path_factory.mktemp("wire")
    gen.write_tree(d, gen.render_c(schema))
    return d


def build(cdir, src: Path, extra=()):
    exe = src.with_suffix("")
    subprocess.run(["gcc", *CFLAGS, *extra, "-I", str(cdir / "include"), str(src),
                    str(cdir / "src" / "remnant_wire.c"), "-o", str(exe)], check=True)
    return subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout


def c_lvalue(var, g):
    name = gen.camel_to_snake(g.field.name)
    return f"{var}.{name}" if g.slot is None else f"{var}.slot[{g.slot}].{name}"


def vectors(m, seed):
    rng = random.Random(seed)
    out = []
    for kind in ("min", "max", "bitmin", "bitmax", "rand", "rand", "rand"):
        v = {}
        for g in gen.dbc_signals(m):
            f = g.field
            lo, hi = gen.raw_range(f.bits, f.signed)
            v[g.name] = {"min": f.min, "max": f.max, "bitmin": lo, "bitmax": hi}.get(
                kind, rng.randint(lo, hi) if kind == "rand" else 0)
        out.append(v)
    return out


@pytest.fixture(scope="module")
def cases(schema):
    db = cantools.database.load_file(str(DBC), strict=True)
    result = []
    for i, m in enumerate(schema.messages):
        dm = db.get_message_by_name(m.name)
        for j, v in enumerate(vectors(m, 1000 + i)):
            data = dm.encode(v, scaling=False, padding=False, strict=False)
            assert len(data) == m.length
            result.append((m, j, v, bytes(data)))
    return result


def c_literal(raw):
    if raw == -(1 << 31):
        return "INT32_MIN"
    return f"{raw}" if raw >= 0 else f"({raw})"


@pytest.fixture(scope="module")
def c_output(tmp_path_factory, cdir, cases):
    lines = ['#include <inttypes.h>', '#include <stdio.h>', '#include <string.h>',
             '#include "remnant_wire.h"', '',
             'static void hex(const char *tag, const uint8_t *b, int n) {',
             '  printf("%s", tag);',
             '  for (int i = 0; i < n; i++) printf("%02x", b[i]);',
             '  printf("\\n");', '}', '', 'int main(void) {', '  uint8_t buf[64];', '  int n;']
    for m, j, v, data in cases:
        sn = gen.camel_to_snake(m.name)
        sigs = {g.name: g for g in gen.dbc_signals(m)}
        lines += ['  {', f'    rm_wire_{sn}_t s; memset(&s, 0xA5, sizeof s);']
        lines += [f'    {c_lvalue("s", sigs[k])} = {c_literal(raw)};' for k, raw in v.items()]
        lines += ['    memset(buf, 0xEE, sizeof buf);',
                  f'    n = rm_wire_{sn}_pack(buf, sizeof buf, &s);',
                  f'    hex("pack {m.name} {j} ", buf, n);',
                  '    static const uint8_t in[] = {' + ", ".join(f"0x{b:02x}" for b in data) + '};',
                  f'    rm_wire_{sn}_t u; memset(&u, 0x5A, sizeof u);',
                  f'    n = rm_wire_{sn}_unpack(&u, in, sizeof in);',
                  f'    printf("unpack {m.name} {j} %d", n);']
        lines += [f'    printf(" %" PRIdMAX, (intmax_t){c_lvalue("u", sigs[k])});' for k in v]
        lines += ['    printf("\\n");', '  }']
    lines += ['  return 0;', '}', '']
    src = tmp_path_factory.mktemp("cpack") / "check.c"
    src.write_text("\n".join(lines))
    return build(cdir, src).splitlines()


def test_c_pack_equals_cantools(cases, c_output):
    packed = {tuple(line.split()[1:3]): line.split()[3] for line in c_output
              if line.startswith("pack ")}
    assert len(packed) == len(cases)
    for m, j, _, data in cases:
        assert packed[(m.name, str(j))] == data.hex(), f"{m.name} vector {j}"


def test_c_unpack_equals_cantools(cases, c_output):
    unpacked = {tuple(line.split()[1:3]): line.split()[3:] for line in c_output
                if line.startswith("unpack ")}
    for m, j, v, _ in cases:
        got = unpacked[(m.name, str(j))]
        assert got[0] == "0", f"{m.name} unpack returned {got[0]}"
        assert [int(x) for x in got[1:]] == list(v.values()), f"{m.name} vector {j}"


def test_c_refuses_bad_sizes_and_out_of_range_values(tmp_path, cdir):
    src = tmp_path / "errors.c"
    src.write_text(r'''#include "remnant_wire.h"
#include <stdio.h>
#include <string.h>
int main(void) {
    uint8_t b[64];
    rm_wire_set_targets_t t = {0};
    printf("%d %d %d\n", rm_wire_set_targets_unpack(&t, b, 63), rm_wire_set_targets_pack(b, 63, &t),
           rm_wire_set_targets_pack(b, 64, &t));
    memset(b, 0xEE, sizeof b);
    t.slot[14].channel = RM_WIRE_SET_TARGETS_CHANNEL_MAX + 1;  /* 1024: 11 bits */
    int r1 = rm_wire_set_targets_pack(b, sizeof b, &t);
    t.slot[14].channel = 0;
    t.slot[3].target = -(1 << 21) - 1;  /* one below the 22-bit range */
    int r2 = rm_wire_set_targets_pack(b, sizeof b, &t);
    printf("%d %d %d\n", r1, r2, b[0] == 0xEE && b[63] == 0xEE);
    rm_wire_heartbeat_t h = {0};
    printf("%d %d\n", rm_wire_heartbeat_pack(b, sizeof b, &h), rm_wire_heartbeat_unpack(&h, b, 16));
    printf("%s|%s|%s|%s\n", rm_wire_error_name(RM_WIRE_ERROR_BAD_PARAM), rm_wire_error_text(-17),
           rm_wire_error_name(-99) == NULL ? "null" : "?", rm_wire_error_text(-99));
    return 0;
}
''')
    out = build(cdir, src).splitlines()
    assert out[0].split() == ["-1", "-1", "64"]
    assert out[1].split() == ["-2", "-2", "1"]  # refused, nothing written
    assert out[2].split() == ["20", "-1"]
    assert out[3] == "BAD_PARAM|unknown parameter, read-only, or value out of range|null|unknown error"


def test_c_header_constants(tmp_path, cdir, schema):
    src = tmp_path / "consts.c"
    src.write_text(r'''#include "remnant_wire.h"
#include <stdio.h>
#define P(x) printf(#x " %ld\n", (long)(x));
#define ROW(name, id, scope, min, max, dflt, ro) printf("param %s %d %d %ld %ld %ld %d\n", #name, id, scope, (long)(min), (long)(max), (long)(dflt), ro);
int main(void) {
    P(RM_WIRE_PROTOCOL_VERSION) P(RM_WIRE_NODE_MASK) P(RM_WIRE_BASE_MASK) P(RM_WIRE_A_MAX_LIMIT_V)
    P(RM_WIRE_FMT_AFRAC_FRAC_BITS) P(RM_WIRE_CHANNEL_STATUS_LAW_BITS) P(RM_WIRE_OPCODE_GET_PARAM)
    P(RM_WIRE_ERROR_BAD_PARAM) P(RM_WIRE_PARAM_ID_TOL) P(RM_WIRE_DRIVE_SEGMENTS_BASE)
    P(RM_WIRE_LAW_MAX) P(RM_WIRE_ERROR_MIN) P(RM_WIRE_PARAM_COUNT) P(RM_WIRE_REMNANT_SENSOR_LOST)
    RM_WIRE_PARAMS(ROW)
    return 0;
}
''')
    out = build(cdir, src).splitlines()
    got = dict(line.split(" ", 1) for line in out if not line.startswith("param "))
    assert got == {"RM_WIRE_PROTOCOL_VERSION": "2", "RM_WIRE_NODE_MASK": "15",
                   "RM_WIRE_BASE_MASK": str(0x7F0), "RM_WIRE_A_MAX_LIMIT_V": "2000",
                   "RM_WIRE_FMT_AFRAC_FRAC_BITS": "19", "RM_WIRE_CHANNEL_STATUS_LAW_BITS": "4",
                   "RM_WIRE_OPCODE_GET_PARAM": "9", "RM_WIRE_ERROR_BAD_PARAM": "-17",
                   "RM_WIRE_PARAM_ID_TOL": "1", "RM_WIRE_DRIVE_SEGMENTS_BASE": str(0x100),
                   "RM_WIRE_LAW_MAX": "3",
                   # these two grow with the schema: counted from it, not typed in
                   "RM_WIRE_ERROR_MIN": str(min(v.value for v in schema.enums["Error"].values)),
                   "RM_WIRE_PARAM_COUNT": str(len(schema.params)),
                   "RM_WIRE_REMNANT_SENSOR_LOST": str(-(1 << 21))}
    from remnant import wire
    rows = [line.split()[1:] for line in out if line.startswith("param ")]
    assert [r[0] for r in rows] == [p.name.upper() for p in wire.PARAMS.values()]
    for name, pid, scope, lo, hi, dflt, ro in rows:
        p = wire.PARAMS[name.lower()]
        assert [int(pid), int(scope), int(lo), int(hi), int(dflt), int(ro)] == [
            p.id, ("channel", "node").index(p.scope), p.min_raw, p.max_raw, p.default_raw,
            int(p.readonly)], name


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="x86-64 gcc flag")
def test_c_builds_without_floating_point_registers(tmp_path, cdir):
    obj = tmp_path / "wire.o"
    subprocess.run(["gcc", *CFLAGS, "-mgeneral-regs-only", "-I", str(cdir / "include"), "-c",
                    str(cdir / "src" / "remnant_wire.c"), "-o", str(obj)], check=True)
    assert obj.stat().st_size > 0


def test_c_has_no_floating_point_type(cdir):
    for path in (cdir / "include" / "remnant_wire.h", cdir / "src" / "remnant_wire.c"):
        text = path.read_text()
        assert "rm_wire_" in text
        assert not re.search(r"\b(float|double|long\s+double|_Float\d+)\b", text), path.name
