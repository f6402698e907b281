"""Everett table blobs for the firmware core (``firmware/core/include/remnant/table.h``).

The firmware's model is a Preisach operator whose weight is a piecewise-constant density on the
cells of an ``LEVELS``-node grid over [-A_max, A_max] (nodes t_k = -A_max + k 2 A_max / (LEVELS-1),
``LEVELS - 1`` cells per axis). A blob holds the Everett function at the nodes,
``F[i, j] = E(t_i, t_j)`` = mass in {t_j <= beta <= alpha <= t_i}, as int32 Q1.30 normalized to a
total of 1.0, plus a gain (Q16.16, = the weights' total mass) and an offset (Q11.20).

Building from a sim weight matrix ``W`` (n x n, ``W[i, j]`` = relay with alpha index i, beta
index j, thresholds at cell centres or nodes as in docs/architecture.md) is mass conserving:
each relay's weight goes to the coarse cell that contains its threshold point (alpha, beta);
the cell masses are rounded to Q1.30 cumulatively (so every mass stays >= 0 and the total is
exactly 1.0) and summed in integers, so the table is exactly monotone.

Layout (little endian): see table.h; 64-byte header, CRC-32 (zlib.crc32) over header bytes
0..59 and the payload at offset 60, payload = packed lower triangle F[i][0..i], row-major.
"""
from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from remnant.wire import A_MAX_LIMIT_V, FORMATS, PARAMS, Error

LEVELS = 64
MAGIC = b"RMEV"
VERSION = 1
HEADER_SIZE = 64
EV_FRAC_BITS = 30
VOLT_FRAC_BITS = FORMATS["volt"].frac_bits
Y_FRAC_BITS = FORMATS["remnant"].frac_bits
GAIN_FRAC_BITS = FORMATS["gain"].frac_bits
LAYOUT_PACKED_LOWER = 0
A_MAX_MIN_Q = 1 << VOLT_FRAC_BITS  # 1 V
A_MAX_LIMIT_Q = A_MAX_LIMIT_V << VOLT_FRAC_BITS
OFFSET_MIN_Q, OFFSET_MAX_Q = PARAMS["offset"].min_raw, PARAMS["offset"].max_raw

_HEADER = struct.Struct("<4sHHHBBBBBBiiiI24sII")
assert _HEADER.size == HEADER_SIZE

class TableBlobError(ValueError):
    """A blob the firmware would reject; ``code`` is the firmware's error name (e.g. BLOB_CRC,
    a :class:`remnant.wire.Error` member name)."""

    def __init__(self, code: str, message: str):
        super().__init__(f"{code}: {message}")
        self.code = code
        self.error = Error[code]


def entries(levels: int = LEVELS) -> int:
    return levels * (levels + 1) // 2


def payload_bytes(levels: int = LEVELS) -> int:
    return 4 * entries(levels)


def thresholds(n: int, a_max: float, placement: str = "centres") -> np.ndarray:
    """The sim's relay thresholds (docs/architecture.md)."""
    k = np.arange(n, dtype=np.float64)
    if placement == "centres":
        return -a_max + (k + 0.5) * (2.0 * a_max / n)
    if placement == "nodes":
        return -a_max + k * (2.0 * a_max / (n - 1))
    raise ValueError(f"unknown threshold placement {placement!r} (centres or nodes)")


def cells_from_weights(W, a_max: float, levels: int = LEVELS, placement: str = "centres") -> np.ndarray:
    """Mass-conserving resampling: (levels-1, levels-1) lower-triangular cell masses, each relay's
    weight in the cell that contains its threshold point (alpha index = row)."""
    W = np.asarray(W, dtype=np.float64)
    if W.ndim != 2 or W.shape[0] != W.shape[1] or W.shape[0] < 2:
        raise ValueError(f"expected a square (n, n) weight matrix, got shape {W.shape}")
    if not np.all(np.isfinite(W)) or (W < 0).any():
        raise ValueError("weights must be finite and non-negative")
    if not a_max > 0:
        raise ValueError("a_max must be > 0")
    n = W.shape[0]
    nc = levels - 1
    t = thresholds(n, a_max, placement)
    cell = np.floor((t + a_max) / (2.0 * a_max / nc)).astype(np.int64)
    cell = np.clip(cell, 0, nc - 1)
    Wl = np.tril(W)
    # C[p, q] = sum_{i in p, j in q} W[i, j]
    onehot = np.zeros((nc, n))
    onehot[cell, np.arange(n)] = 1.0
    C = onehot @ Wl @ onehot.T
    # relays in the same cell pair above the diagonal cannot exist (j <= i => cell_j <= cell_i)
    return np.tril(C)


def everett_nodes(cells: np.ndarray) -> np.ndarray:
    """F[i, j] = sum of cells (p, q) with j <= q <= p < i (any numeric dtype, exact for ints)."""
    nc = cells.shape[0]
    n = nc + 1
    F = np.zeros((n, n), dtype=cells.dtype)
    for j in range(n):
        for i in range(j + 1, n):
            F[i, j] = F[i - 1, j] + cells[i - 1, j:i].sum()
    return F


def quantize_cells(cells: np.ndarray) -> np.ndarray:
    """Normalized Q1.30 integer cell masses by cumulative rounding (row-major order): every mass
    >= 0 and the total exactly 2^30."""
    tot = float(cells.sum())
    if not tot > 0:
        raise ValueError("the weights have no mass")
    flat = cells.reshape(-1) / tot * float(1 << EV_FRAC_BITS)
    acc = np.rint(np.cumsum(flat)).astype(np.int64)
    acc[-1] = 1 << EV_FRAC_BITS
    q = np.diff(np.concatenate(([0], acc)))
    return q.reshape(cells.shape)


@dataclass
class Table:
    levels: int
    a_max: float  # volts
    gain: float
    offset: float
    F: np.ndarray  # (levels, levels) int64, Q1.30, lower triangle
    a_max_q: int = 0
    gain_q: int = 0
    offset_q: int = 0

    def everett(self) -> np.ndarray:
        """F as floats (normalized, total 1.0)."""
        return self.F.astype(np.float64) / (1 << EV_FRAC_BITS)


def build_blob(W, a_max: float, *, gain: float | None = None, offset: float = 0.0,
               placement: str = "centres", levels: int = LEVELS) -> bytes:
    """The blob for weight matrix W over [-a_max, a_max] (gain defaults to the total mass)."""
    cells = cells_from_weights(W, a_max, levels, placement)
    total = float(cells.sum())
    g = total if gain is None else float(gain)
    a_q = int(round(a_max * (1 << VOLT_FRAC_BITS)))
    g_q = int(round(g * (1 << GAIN_FRAC_BITS)))
    o_q = int(round(offset * (1 << Y_FRAC_BITS)))
    if not A_MAX_MIN_Q <= a_q <= A_MAX_LIMIT_Q:
        raise ValueError(f"a_max {a_max:g} V outside [1, {A_MAX_LIMIT_V}] V")
    if not 0 < g_q <= 0x7FFFFFFF:
        raise ValueError(f"gain {g} out of range")
    if not OFFSET_MIN_Q <= o_q <= OFFSET_MAX_Q:
        raise ValueError(f"offset {offset:g} outside [{PARAMS['offset'].min:g}, {PARAMS['offset'].max:g}]")
    F = everett_nodes(quantize_cells(cells))
    tri = np.concatenate([F[i, : i + 1] for i in range(levels)]).astype("<i4")
    payload = tri.tobytes()
    head = _HEADER.pack(MAGIC, VERSION, HEADER_SIZE, levels, EV_FRAC_BITS, VOLT_FRAC_BITS, Y_FRAC_BITS,
                        GAIN_FRAC_BITS, LAYOUT_PACKED_LOWER, 0, a_q, g_q, o_q, len(payload), b"\0" * 24, 0, 0)
    crc = zlib.crc32(payload, zlib.crc32(head[:60]))
    return head[:60] + struct.pack("<I", crc) + payload


def read_blob(data: bytes, levels: int = LEVELS) -> Table:
    """Parse and validate a blob exactly as the firmware does (same checks, same order);
    raises TableBlobError with the firmware's error name."""
    data = bytes(data)
    if len(data) < HEADER_SIZE:
        raise TableBlobError("BLOB_LENGTH", f"{len(data)} bytes, shorter than the header")
    (magic, version, hsize, lev, evb, vb, yb, gb, layout, _r, a_q, g_q, o_q, plen, _res, _flags,
     crc) = _HEADER.unpack(data[:HEADER_SIZE])
    if magic != MAGIC:
        raise TableBlobError("BLOB_MAGIC", f"magic {magic!r}")
    if version != VERSION:
        raise TableBlobError("BLOB_VERSION", f"version {version}")
    if (hsize, evb, vb, yb, gb, layout) != (HEADER_SIZE, EV_FRAC_BITS, VOLT_FRAC_BITS, Y_FRAC_BITS,
                                            GAIN_FRAC_BITS, LAYOUT_PACKED_LOWER):
        raise TableBlobError("BLOB_FORMAT", "header size, Q formats or layout differ")
    if lev != levels:
        raise TableBlobError("BLOB_LEVELS", f"{lev} levels, the firmware has {levels}")
    if plen != payload_bytes(levels) or len(data) != HEADER_SIZE + plen:
        raise TableBlobError("BLOB_LENGTH", f"payload {plen} bytes, blob {len(data)} bytes")
    if zlib.crc32(data[HEADER_SIZE:], zlib.crc32(data[:60])) != crc:
        raise TableBlobError("BLOB_CRC", "CRC-32 mismatch")
    if not A_MAX_MIN_Q <= a_q <= A_MAX_LIMIT_Q:
        raise TableBlobError("BLOB_A_MAX", f"A_max {a_q / (1 << VOLT_FRAC_BITS)} V")
    if g_q <= 0 or not OFFSET_MIN_Q <= o_q <= OFFSET_MAX_Q:
        raise TableBlobError("BLOB_FORMAT", "gain <= 0 or offset out of range")
    tri = np.frombuffer(data[HEADER_SIZE:], dtype="<i4").astype(np.int64)
    F = np.zeros((levels, levels), dtype=np.int64)
    k = 0
    for i in range(levels):
        F[i, : i + 1] = tri[k : k + i + 1]
        k += i + 1
    if np.any(np.diag(F) != 0) or np.any(np.tril(F) < 0):
        raise TableBlobError("BLOB_MONOTONE", "E(t, t) != 0 or a negative value")
    cells = cell_masses(F)
    if np.any(cells < 0):
        p, q = np.argwhere(cells < 0)[0]
        raise TableBlobError("BLOB_MONOTONE", f"negative mass in cell ({p}, {q})")
    return Table(levels, a_q / (1 << VOLT_FRAC_BITS), g_q / (1 << GAIN_FRAC_BITS), o_q / (1 << Y_FRAC_BITS), F,
                 a_q, g_q, o_q)


def cell_masses(F: np.ndarray) -> np.ndarray:
    """Cell masses from node values (inverse of everett_nodes), lower triangle."""
    n = F.shape[0]
    C = np.zeros((n - 1, n - 1), dtype=F.dtype)
    for p in range(n - 1):
        C[p, p] = F[p + 1, p]
        for q in range(p):
            C[p, q] = F[p + 1, q] - F[p, q] - F[p + 1, q + 1] + F[p, q + 1]
    return C


def write_blob(path, W, a_max: float, **kw) -> bytes:
    blob = build_blob(W, a_max, **kw)
    Path(path).write_bytes(blob)
    return blob
