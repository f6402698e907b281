"""Preisach weight matrices: loading from files, checking, and mass-conserving resampling.

A weight matrix is (n, n) float64; ``W[i, j]`` is the weight of the relay with alpha index ``i``
(row) and beta index ``j`` (column). Only ``j <= i`` (alpha >= beta) is a relay, so entries above
the diagonal must be 0. Weights are non-negative; with a sum of 1 the plant's output is in [-1, 1].
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


class WeightsError(ValueError):
    """A weight matrix (or the file holding it) is unusable; the message says why."""


def check_weights(W, n: int | None = None, source: str = "weights") -> np.ndarray:
    """Return ``W`` as a C-contiguous float64 (n, n) array, or raise WeightsError.

    Checks: 2-D and square (of size ``n`` when given), finite, non-negative, zero above the
    diagonal. ``source`` names the matrix in the messages (e.g. a file name).
    """
    W = np.ascontiguousarray(W, dtype=np.float64)
    if W.ndim != 2 or W.shape[0] != W.shape[1] or W.shape[0] == 0:
        raise WeightsError(f"{source}: expected a square (n, n) matrix, got shape {W.shape}")
    if n is not None and W.shape[0] != n:
        raise WeightsError(f"{source}: expected shape ({n}, {n}), got {W.shape}")
    bad = ~np.isfinite(W)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise WeightsError(f"{source}: entry ({i}, {j}) is {W[i, j]} (NaN or inf)")
    if (W < 0).any():
        i, j = np.argwhere(W < 0)[0]
        raise WeightsError(f"{source}: entry ({i}, {j}) is negative ({W[i, j]})")
    upper = np.triu(W, k=1)
    if upper.any():
        i, j = np.argwhere(upper != 0)[0]
        raise WeightsError(
            f"{source}: entry ({i}, {j}) above the diagonal (beta > alpha) is {W[i, j]}, must be 0"
        )
    return W


def load_weights(path, n: int | None = None) -> np.ndarray:
    """Load a weight matrix from a ``.npy`` file or a CSV file (comma-separated rows, ``#``
    comments allowed), check it with :func:`check_weights` and return it.

    Raises WeightsError (a ValueError) for a missing or unreadable file and for every check.
    """
    path = Path(path)
    if not path.is_file():
        raise WeightsError(f"weights file not found: {path}")
    try:
        if path.suffix.lower() == ".npy":
            W = np.load(path, allow_pickle=False)
        else:
            W = np.loadtxt(path, delimiter=",", dtype=np.float64, ndmin=2)
    except (ValueError, OSError) as exc:
        raise WeightsError(f"{path}: cannot read a weight matrix ({exc})") from exc
    return check_weights(W, n=n, source=str(path))


def save_weights(path, W) -> None:
    """Write a checked weight matrix as ``.npy`` (by suffix) or CSV (full precision)."""
    W = check_weights(W)
    path = Path(path)
    if path.suffix.lower() == ".npy":
        np.save(path, W)
    else:
        np.savetxt(path, W, delimiter=",", fmt="%.17g")


def _overlap(n_old: int, n_new: int) -> np.ndarray:
    """R[I, i]: the fraction of old cell i (of n_old equal cells of [0, 1]) inside new cell I."""
    old = np.linspace(0.0, 1.0, n_old + 1)
    new = np.linspace(0.0, 1.0, n_new + 1)
    lo = np.maximum(new[:-1, None], old[None, :-1])
    hi = np.minimum(new[1:, None], old[None, 1:])
    return np.clip(hi - lo, 0.0, None) * n_old


def resample(W, n_new: int) -> np.ndarray:
    """Resample weights to an (n_new, n_new) grid over the same plane, conserving mass.

    Each weight is spread uniformly over its cell; a new cell gets the mass of the old cells it
    overlaps (W_new = R W R^T with the overlap fractions R). Diagonal cells that straddle new
    cells leave some mass above the new diagonal; it is folded onto its mirror cell (the density
    reflected across alpha = beta), so the result is lower triangular, non-negative, and sums to
    exactly what W sums to (up to rounding). Used to build coarse (e.g. the firmware's 64-level)
    tables from fine weights.
    """
    W = check_weights(W)
    if int(n_new) != n_new or n_new < 1:
        raise WeightsError(f"resample: n_new must be a positive integer, got {n_new!r}")
    R = _overlap(W.shape[0], int(n_new))
    V = R @ W @ R.T
    V = np.tril(V) + np.triu(V, k=1).T
    return np.ascontiguousarray(np.clip(V, 0.0, None))
