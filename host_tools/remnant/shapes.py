"""Target shapes over the actuator layout: Zernike modes, flat, and maps from files.

The actuators of a node sit on a ``rows x cols`` grid (row-major: channel = row * cols + col;
256 channels -> 16 x 16). Pixel centres are mapped to ``[-1, 1]`` so the unit disk is the disk
inscribed in the grid; Zernike modes are evaluated there. Channels outside the unit disk get the
shape's ``offset`` only (``outside="offset"``) or the polynomial continued (``"extend"``).

Zernike modes by (n, m), n >= |m|, n - |m| even: ``Z = R_n^|m|(rho) * cos(m theta)`` for m >= 0
and ``R_n^|m|(rho) * sin(|m| theta)`` for m < 0; not normalized, so ``R_n^m(1) = 1`` and
``amplitude`` is the value at the rim where the angular term is 1. A target is
``offset + amplitude * Z``.

A mode is named by (n, m) (``"2,0"``) or by its Noll index j >= 1 (``"4"``, Noll 1976: j = 1
piston, 2 tilt x (1, 1), 3 tilt y (1, -1), 4 defocus (2, 0), 5 (2, -2), 6 (2, 2), 11 spherical
(4, 0)); Noll's index only picks the mode, the normalization stays the one above.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np


ZERNIKE_N_MAX = 40


def grid_shape(channels: int) -> tuple[int, int]:
    """The most square ``rows x cols`` grid with exactly ``channels`` cells (rows <= cols)."""
    if channels < 1:
        raise ValueError("need at least one channel")
    rows = int(math.isqrt(channels))
    while channels % rows:
        rows -= 1
    return rows, channels // rows


def actuator_coords(rows: int, cols: int) -> tuple[np.ndarray, np.ndarray]:
    """x, y (shape rows*cols, channel order) of the pixel centres; the inscribed disk has radius 1."""
    n = max(rows, cols)
    xs = (np.arange(cols) - (cols - 1) / 2) / (n / 2)
    ys = (np.arange(rows) - (rows - 1) / 2) / (n / 2)
    x, y = np.meshgrid(xs, ys)  # row-major: y varies along rows
    return x.ravel(), -y.ravel()  # row 0 at the top


def zernike_radial(n: int, m: int, rho: np.ndarray) -> np.ndarray:
    m = abs(m)
    if n < 0 or m > n or (n - m) % 2:
        raise ValueError(f"no Zernike mode (n={n}, m={m}): need n >= |m| and n - |m| even")
    out = np.zeros_like(rho, dtype=float)
    for k in range((n - m) // 2 + 1):
        c = ((-1) ** k * math.factorial(n - k)
             / (math.factorial(k) * math.factorial((n + m) // 2 - k) * math.factorial((n - m) // 2 - k)))
        out += c * rho ** (n - 2 * k)
    return out


def zernike(n: int, m: int, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Zernike mode (n, m) at points x, y (not masked to the disk)."""
    rho = np.hypot(x, y)
    theta = np.arctan2(y, x)
    r = zernike_radial(n, m, rho)
    if m > 0:
        return r * np.cos(m * theta)
    if m < 0:
        return r * np.sin(-m * theta)
    return r


def zernike_map(n: int, m: int, rows: int, cols: int, *, amplitude: float = 0.1,
                offset: float = 0.0, outside: str = "offset") -> np.ndarray:
    """Targets (rows*cols, channel order) of ``offset + amplitude * Z_n^m``."""
    return zernike_at(n, m, *actuator_coords(rows, cols), amplitude=amplitude, offset=offset,
                      outside=outside)


def zernike_at(n: int, m: int, x: np.ndarray, y: np.ndarray, *, amplitude: float = 0.1,
               offset: float = 0.0, outside: str = "offset") -> np.ndarray:
    """Targets ``offset + amplitude * Z_n^m`` at pupil positions x, y (the pupil = unit disk;
    e.g. :meth:`remnant.layout.Layout.pupil`)."""
    z = zernike(n, m, x, y)
    if outside == "offset":
        z = np.where(np.hypot(x, y) <= 1.0 + 1e-12, z, 0.0)
    elif outside != "extend":
        raise ValueError("outside must be 'offset' or 'extend'")
    return offset + amplitude * z


def flat_map(channels: int, value: float) -> np.ndarray:
    return np.full(channels, float(value))


def file_map(path: str | Path, channels: int) -> np.ndarray:
    """Targets from a file: ``.npy`` or text (whitespace/comma separated, e.g. a 16x16 table),
    with exactly ``channels`` values in channel (row-major) order."""
    path = Path(path)
    try:
        if path.suffix == ".npy":
            a = np.load(path)
        else:
            text = path.read_text().replace(",", " ")
            a = np.array([float(v) for v in text.split()])
        a = np.asarray(a, dtype=float).ravel()
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{path}: not a map of numbers ({exc})") from None
    if a.size != channels:
        raise ValueError(f"{path} holds {a.size} values, the layout has {channels} channels")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{path} holds non-finite values")
    return a


def noll_to_nm(j: int) -> tuple[int, int]:
    """(n, m) of Noll index ``j`` >= 1: n is the row of the pyramid j falls in; within it |m|
    grows, even j carry cos (m > 0), odd j sin (m < 0)."""
    if j < 1:
        raise ValueError(f"Noll index {j} below 1")
    n, k = 0, j - 1
    while k > n:  # row n holds n + 1 modes
        n += 1
        k -= n
    m = (n % 2) + 2 * ((k + (n + 1) % 2) // 2)
    return n, (m if j % 2 == 0 else -m)


def parse_mode(text: str) -> tuple[int, int]:
    """'2,0' -> (2, 0) (n, m); '4' -> (2, 0) (Noll index); checks that the mode exists."""
    try:
        if "," in text:
            n_s, m_s = text.split(",")
            n, m = int(n_s), int(m_s)
        else:
            j = int(text)
            if not 1 <= j <= (ZERNIKE_N_MAX + 1) * (ZERNIKE_N_MAX + 2) // 2:
                raise ValueError(f"Noll index {j} not in 1..{(ZERNIKE_N_MAX + 1) * (ZERNIKE_N_MAX + 2) // 2}")
            n, m = noll_to_nm(j)
    except ValueError as exc:
        if str(exc).startswith("Noll"):
            raise
        raise ValueError(f"Zernike mode must be 'n,m' (e.g. 2,0) or a Noll index (e.g. 4), "
                         f"got {text!r}") from None
    if n > ZERNIKE_N_MAX:  # the factorials of higher orders overflow a float
        raise ValueError(f"Zernike order n={n} above {ZERNIKE_N_MAX}")
    zernike_radial(n, m, np.zeros(1))
    return n, m


# ------------------------------------------------------------------ shape files (save / load)
#: the columns of a saved shape: where each actuator is and what the node said of it
SHAPE_COLUMNS = ("node", "channel", "x", "y", "target", "achieved", "state", "stop_reason")
_INTS, _FLOATS = ("node", "channel"), ("x", "y", "target", "achieved")


def shape_format(path: str | Path) -> str:
    """``csv`` or ``json`` by the suffix of ``path``; ValueError for anything else."""
    suffix = Path(path).suffix.lower()
    if suffix not in (".csv", ".json"):
        raise ValueError(f"{path}: a shape file is .csv or .json")
    return suffix[1:]


def save_shape(path: str | Path, rows: list[dict]) -> None:
    """``rows`` (dicts with :data:`SHAPE_COLUMNS`; None = unknown) to ``path``, CSV or JSON by
    suffix. Numbers are written so that they read back equal."""
    import csv
    import json

    rows = [{k: r.get(k) for k in SHAPE_COLUMNS} for r in rows]
    if shape_format(path) == "json":
        Path(path).write_text(json.dumps({"columns": list(SHAPE_COLUMNS), "channels": rows}, indent=1))
        return
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(SHAPE_COLUMNS)
        for r in rows:
            w.writerow(["" if r[k] is None else (repr(float(r[k])) if k in _FLOATS else r[k])
                        for k in SHAPE_COLUMNS])


def load_shape(path: str | Path) -> list[dict]:
    """The rows of a shape file (as :func:`save_shape` writes them; ``node``, ``channel`` and
    ``target`` required in every row); ValueError naming the file and row."""
    import csv
    import json

    fmt = shape_format(path)
    text = Path(path).read_text()
    try:
        if fmt == "json":
            raw = json.loads(text)["channels"]
            if not isinstance(raw, list) or not all(isinstance(r, dict) for r in raw):
                raise TypeError
        else:
            raw = list(csv.DictReader(text.splitlines()))
    except (ValueError, KeyError, TypeError):
        raise ValueError(f"{path}: not a shape file") from None
    rows = []
    for i, r in enumerate(raw, start=1):
        row = {}
        for k in SHAPE_COLUMNS:
            v = r.get(k)
            v = None if v in ("", None) else v
            text = v
            try:
                if v is not None and k in _INTS:
                    v = int(v)
                elif v is not None and k in _FLOATS:
                    v = float(v)
                    if not math.isfinite(v):
                        raise ValueError
            except (TypeError, ValueError):
                raise ValueError(f"{path}: row {i}: {k} {text!r} is not a number") from None
            row[k] = v
        if row["node"] is None or row["channel"] is None or row["target"] is None:
            raise ValueError(f"{path}: row {i} lacks node, channel or target")
        rows.append(row)
    if not rows:
        raise ValueError(f"{path}: no channel in it")
    return rows
