"""The generated C pack/unpack (protocol/c/remnant_can.c) agrees bit for bit with cantools.

A C program is generated here from the DBC: for every message and a few raw-value vectors
(all minimum, all maximum, pseudo-random) it packs the values and prints the bytes, and it
unpacks the bytes cantools encoded and prints the values. It is compiled with gcc under the
firmware's warning flags and its output is compared with cantools'.
"""
from __future__ import annotations

import random
import shutil
import subprocess
from pathlib import Path

import cantools
import pytest
from cantools.database.can.c_source import camel_to_snake_case

ROOT = Path(__file__).resolve().parents[2]
DBC = ROOT / "protocol" / "remnant.dbc"
CDIR = ROOT / "protocol" / "c"
CFLAGS = ["-std=c11", "-O1", "-Wall", "-Wextra", "-Wconversion", "-Wshadow", "-Wpedantic",
          "-Werror"]

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")


def raw_bounds(s):
    lo = round(s.minimum / s.scale)
    hi = round(s.maximum / s.scale)
    return lo, hi


def vectors(m, seed):
    rng = random.Random(seed)
    out = []
    for kind in ("min", "max", "rand", "rand"):
        v = {}
        for s in m.signals:
            lo, hi = raw_bounds(s)
            v[s.name] = lo if kind == "min" else hi if kind == "max" else rng.randint(lo, hi)
        out.append(v)
    return out


def snake(name):
    return camel_to_snake_case(name)


@pytest.fixture(scope="module")
def db():
    return cantools.database.load_file(str(DBC))


@pytest.fixture(scope="module")
def cases(db):
    result = []
    for i, m in enumerate(db.messages):
        for j, v in enumerate(vectors(m, 1000 + i)):
            data = m.encode(v, scaling=False, padding=False)
            assert len(data) == m.length
            result.append((m, j, v, bytes(data)))
    return result


@pytest.fixture(scope="module")
def c_output(tmp_path_factory, cases):
    lines = ['#include <inttypes.h>', '#include <stdio.h>', '#include <string.h>',
             '#include "remnant_can.h"', '',
             'static void hex(const char *tag, const uint8_t *b, int n) {',
             '  printf("%s", tag);',
             '  for (int i = 0; i < n; i++) printf("%02x", b[i]);',
             '  printf("\\n");', '}', '', 'int main(void) {', '  uint8_t buf[64];', '  int n;']
    for m, j, v, data in cases:
        msg = snake(m.name)
        st = f"struct remnant_can_{msg}_t"
        lines.append('  {')
        lines.append(f'    {st} s; memset(&s, 0xA5, sizeof s);')
        lines.append(f'    (void)remnant_can_{msg}_init(&s);')
        for name, raw in v.items():
            lines.append(f'    s.{snake(name)} = {raw_literal(raw)};')
        lines.append('    memset(buf, 0xEE, sizeof buf);')
        lines.append(f'    n = remnant_can_{msg}_pack(buf, &s, sizeof buf);')
        lines.append(f'    hex("pack {m.name} {j} ", buf, n);')
        arr = ", ".join(f"0x{b:02x}" for b in data)
        lines.append(f'    static const uint8_t in[] = {{{arr}}};')
        lines.append(f'    {st} u; memset(&u, 0, sizeof u);')
        lines.append(f'    n = remnant_can_{msg}_unpack(&u, in, sizeof in);')
        lines.append(f'    printf("unpack {m.name} {j} %d", n);')
        for name in v:
            lines.append(f'    printf(" %" PRIdMAX, (intmax_t)u.{snake(name)});')
        lines.append('    printf("\\n");')
        lines.append('  }')
    lines += ['  return 0;', '}', '']
    d = tmp_path_factory.mktemp("cpack")
    src = d / "check.c"
    src.write_text("\n".join(lines))
    exe = d / "check"
    subprocess.run(["gcc", *CFLAGS, "-I", str(CDIR), str(src), str(CDIR / "remnant_can.c"),
                    "-o", str(exe)], check=True)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    return out.splitlines()


def raw_literal(raw):
    # INT32_MIN cannot be written as a plain negative literal in C without a warning
    if raw == -(1 << 31):
        return "INT32_MIN"
    return f"{raw}" if raw >= 0 else f"({raw})"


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


def test_c_rejects_short_buffer(tmp_path):
    src = tmp_path / "short.c"
    src.write_text('#include "remnant_can.h"\n#include <stdio.h>\n'
                   'int main(void) { uint8_t b[64] = {0}; struct remnant_can_set_targets_t t = {0};\n'
                   '  printf("%d %d\\n", remnant_can_set_targets_unpack(&t, b, 63),\n'
                   '         remnant_can_set_targets_pack(b, &t, 10)); return 0; }\n')
    exe = tmp_path / "short"
    subprocess.run(["gcc", *CFLAGS, "-I", str(CDIR), str(src), str(CDIR / "remnant_can.c"),
                    "-o", str(exe)], check=True)
    a, b = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split()
    assert int(a) < 0 and int(b) < 0
