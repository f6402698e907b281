"""The firmware table blob writer/reader (remnant.table_blob) and `remnant table`."""
from __future__ import annotations

import hashlib
import struct
import zlib

import numpy as np
import pytest

from remnant import table_blob as tb
from remnant import wire


def uniform_weights(n: int) -> np.ndarray:
    W = np.tril(np.ones((n, n)))
    return W / W.sum()


def gaussian_weights(n: int, a_max: float = 400.0) -> np.ndarray:
    t = tb.thresholds(n, a_max)
    a, b = np.meshgrid(t, t, indexing="ij")
    W = np.exp(-(((a - b) / 2 - 100.0) ** 2) / (2 * 80.0**2)) * np.exp(-(((a + b) / 2) ** 2) / (2 * 150.0**2))
    W = np.tril(W)
    return W / W.sum()


def test_round_trip_and_header():
    blob = tb.build_blob(uniform_weights(200), 400.0)
    assert len(blob) == tb.HEADER_SIZE + tb.payload_bytes() == 8384
    assert blob[:4] == b"RMEV"
    t = tb.read_blob(blob)
    assert (t.levels, t.a_max, t.a_max_q, t.offset) == (64, 400.0, round(400 / wire.VOLT_SCALE), 0.0)
    assert t.gain == pytest.approx(1.0)
    assert t.F[-1, 0] == 1 << 30  # exactly normalized
    assert np.all(np.diag(t.F) == 0)
    assert np.all(tb.cell_masses(t.F) >= 0)
    # CRC is zlib.crc32 over header bytes 0..59 and the payload
    (crc,) = struct.unpack_from("<I", blob, 60)
    assert crc == zlib.crc32(blob[64:], zlib.crc32(blob[:60]))


def test_golden_uniform_n1000_matches_the_c_writer():
    # The paper plant (n = 1000 uniform, centres): this blob is byte-identical to the one the C
    # test writer (tests/unit/firmware/support.c) produces from the sim plant (checked when it
    # was written); a change of format on either side shows up here.
    blob = tb.build_blob(uniform_weights(1000), 400.0)
    assert hashlib.sha256(blob).hexdigest() == GOLDEN_UNIFORM_1000


GOLDEN_UNIFORM_1000 = "0280d4354e6512a7bfb3ed6f4286c8fae6b37a1b84f1289c77cbe1a4ce9a1ad4"


def test_mass_conservation_and_everett():
    for W in (uniform_weights(300), gaussian_weights(252)):
        C = tb.cells_from_weights(W, 400.0)
        assert C.shape == (63, 63)
        assert C.sum() == pytest.approx(W.sum(), rel=1e-12)
        assert np.allclose(np.triu(C, 1), 0)
        F = tb.everett_nodes(C)
        assert F[-1, 0] == pytest.approx(W.sum(), rel=1e-12)
        assert np.allclose(tb.cell_masses(F), C, atol=1e-15)
    # uniform (n a multiple of 63 -> every cell gets whole relays): E(t_i, t_j) ~ ((i-j)/63)^2
    t = tb.read_blob(tb.build_blob(uniform_weights(63 * 8), 400.0))
    E = t.everett()
    assert E[63, 0] == pytest.approx(1.0)
    assert E[40, 10] == pytest.approx((30 / 63) ** 2, rel=2e-2)


def test_quantization_keeps_monotone():
    W = gaussian_weights(252)
    W[W < 1e-9] = 0.0  # zero cells next to tiny ones
    t = tb.read_blob(tb.build_blob(W, 300.0))
    assert np.all(tb.cell_masses(t.F) >= 0)
    assert t.F[-1, 0] == 1 << 30


def _bad(blob: bytes, off: int, data: bytes, fix_crc: bool = True) -> bytes:
    b = bytearray(blob)
    b[off : off + len(data)] = data
    if fix_crc:
        b[60:64] = struct.pack("<I", zlib.crc32(bytes(b[64:]), zlib.crc32(bytes(b[:60]))))
    return bytes(b)


@pytest.mark.parametrize(
    "mutate,code",
    [
        (lambda b: b[:10], "BLOB_LENGTH"),
        (lambda b: b[:-4], "BLOB_LENGTH"),
        (lambda b: b + b"\0\0\0\0", "BLOB_LENGTH"),
        (lambda b: _bad(b, 0, b"XMEV"), "BLOB_MAGIC"),
        (lambda b: _bad(b, 4, struct.pack("<H", 2)), "BLOB_VERSION"),
        (lambda b: _bad(b, 8, struct.pack("<H", 32)), "BLOB_LEVELS"),
        (lambda b: _bad(b, 10, bytes([29])), "BLOB_FORMAT"),
        (lambda b: _bad(b, 28, struct.pack("<I", 8316)), "BLOB_LENGTH"),
        (lambda b: _bad(b, 200, b"\x55", fix_crc=False), "BLOB_CRC"),
        (lambda b: _bad(b, 16, struct.pack("<i", 0)), "BLOB_A_MAX"),
        (lambda b: _bad(b, 16, struct.pack("<i", tb.A_MAX_LIMIT_Q + 1)), "BLOB_A_MAX"),
        (lambda b: _bad(b, 20, struct.pack("<i", 0)), "BLOB_FORMAT"),
        (lambda b: _bad(b, 64 + 4 * (5 * 6 // 2 + 5), struct.pack("<i", 7)), "BLOB_MONOTONE"),
        (lambda b: _bad(b, 64 + 4 * (30 * 31 // 2 + 10), struct.pack("<i", 1 << 29)), "BLOB_MONOTONE"),
    ],
)
def test_rejects_like_the_firmware(mutate, code):
    blob = tb.build_blob(uniform_weights(126), 400.0)
    with pytest.raises(tb.TableBlobError) as exc:
        tb.read_blob(mutate(blob))
    assert exc.value.code == code
    assert code in wire.Error.__members__


def test_build_refuses_bad_input():
    with pytest.raises(ValueError, match=f"outside \\[1, {wire.A_MAX_LIMIT_V}\\] V"):
        tb.build_blob(uniform_weights(10), wire.A_MAX_LIMIT_V + 1.0)
    with pytest.raises(ValueError):
        tb.build_blob(-uniform_weights(10), 400.0)
    with pytest.raises(ValueError):
        tb.build_blob(np.zeros((10, 10)), 400.0)
    with pytest.raises(ValueError):
        tb.build_blob(np.ones((3, 4)), 400.0)


@pytest.mark.parametrize("a_max", [1200.0, float(wire.A_MAX_LIMIT_V)])
def test_a_max_up_to_the_schema_limit(a_max, tmp_path):
    from remnant.cli import main

    assert tb.read_blob(tb.build_blob(uniform_weights(20), a_max)).a_max == a_max
    src = tmp_path / "w.npy"
    np.save(src, uniform_weights(20))
    out = tmp_path / "t.bin"
    assert main(["table", "build", "--weights", str(src), "--a-max", f"{a_max:g}", "-o", str(out)]) == 0
    assert tb.read_blob(out.read_bytes()).a_max == a_max


def test_gain_and_offset_fields():
    W = uniform_weights(100) * 0.5
    t = tb.read_blob(tb.build_blob(W, 250.0, offset=-0.125))
    assert t.gain == pytest.approx(0.5, abs=2e-5)
    assert t.offset == -0.125
    assert t.a_max == 250.0
    assert t.F[-1, 0] == 1 << 30


def test_cli_build_and_info(tmp_path, capsys):
    from remnant.cli import main

    W = gaussian_weights(126)
    src = tmp_path / "w.npy"
    np.save(src, W)
    out = tmp_path / "table.bin"
    assert main(["table", "build", "--weights", str(src), "--a-max", "400", "-o", str(out)]) == 0
    assert tb.read_blob(out.read_bytes()).levels == 64
    assert out.read_bytes() == tb.build_blob(W, 400.0)
    assert main(["table", "info", str(out)]) == 0
    assert "valid" in capsys.readouterr().out
    bad = tmp_path / "bad.bin"
    bad.write_bytes(out.read_bytes()[:-1])
    assert main(["table", "info", str(bad)]) == 1
    assert main(["table", "build", "--weights", str(tmp_path / "missing.npy"), "-o", str(out)]) == 1


def test_cli_uniform_from_sim(tmp_path):
    pytest.importorskip("remnant._sim")
    from remnant.cli import main

    out = tmp_path / "u.bin"
    assert main(["table", "build", "--weights", "uniform", "--a-max", "400", "-o", str(out)]) == 0
    assert out.read_bytes() == tb.build_blob(uniform_weights(1000), 400.0)
    assert main(["table", "build", "--weights", "gaussian", "--n", "252", "-o", str(out)]) == 0
    assert tb.read_blob(out.read_bytes()).gain == pytest.approx(1.0, abs=1e-4)
