"""Target shapes over the actuator layout: Zernike modes, flat, and maps from files.

The actuators of a node sit on a ``rows x cols`` grid (row-major: channel = row * cols + col;
256 channels -> 16 x 16). Pixel centres are mapped to ``[-1, 1]`` so the unit disk is the disk
inscribed in the grid; Zernike modes are evaluated there. Channels outside the unit disk get the
shape's ``offset`` only (``outside="offset"``) or the polynomial continued (``"extend"``).

Zernike modes by (n, m), n >= |m|, n - |m| even: ``Z = R_n^|m|(rho) * cos(m theta)`` for m >= 0
and ``R_n^|m|(rho) * sin(|m| theta)`` for m < 0; not normalized, so ``R_n^m(1) = 1`` and
``amplitude`` is the value at the rim where the angular term is 1. A target is
``offset + amplitude * Z``.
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
    x, y = actuator_coords(rows, cols)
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


def parse_mode(text: str) -> tuple[int, int]:
    """'2,0' -> (2, 0); checks that the mode exists."""
    try:
        n_s, m_s = text.split(",")
        n, m = int(n_s), int(m_s)
    except ValueError:
        raise ValueError(f"Zernike mode must be 'n,m' (e.g. 2,0), got {text!r}") from None
    if n > ZERNIKE_N_MAX:  # the factorials of higher orders overflow a float
        raise ValueError(f"Zernike order n={n} above {ZERNIKE_N_MAX}")
    zernike_radial(n, m, np.zeros(1))
    return n, m
