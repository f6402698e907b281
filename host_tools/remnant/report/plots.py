"""The report's PNGs: error against iteration as an aggregate, the histogram of iterations and
the final remnant map (matplotlib, Agg: no display needed)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from remnant.monitor.grid import grid_for
from remnant.telemetry.mirror import Mirror, enum_name
from remnant.wire import StopReason


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def error_matrix(m: Mirror) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """|e| after iteration k (row k-1) for every channel (column); a channel that stopped keeps
    its last error (the mirror's state after k iterations). NaN before a channel's first."""
    keys = sorted(k for k, c in m.channels.items() if c.errors)
    K = max((max(m.channels[k].errors) for k in keys), default=0)
    E = np.full((K, len(keys)), np.nan)
    for j, k in enumerate(keys):
        last = np.nan
        errs = m.channels[k].errors
        for i in range(1, K + 1):
            if i in errs:
                last = abs(errs[i])
            E[i - 1, j] = last
    return E, keys


def error_plot(path: Path, m: Mirror, title: str, worst: int = 5) -> None:
    plt = _plt()
    E, keys = error_matrix(m)
    fig, ax = plt.subplots(figsize=(8, 4.8), constrained_layout=True)
    if E.size:
        k = np.arange(1, E.shape[0] + 1)
        floor = 1e-7  # |e| = 0 on a log axis
        Ec = np.where(np.isnan(E), np.nan, np.maximum(E, floor))
        with np.errstate(all="ignore"):
            lo, p10, med, p90, hi = (np.nanpercentile(Ec, q, axis=1) for q in (0, 10, 50, 90, 100))
        ax.fill_between(k, lo, hi, color="tab:blue", alpha=0.12, label="min..max")
        ax.fill_between(k, p10, p90, color="tab:blue", alpha=0.3, label="10th..90th percentile")
        ax.plot(k, med, color="tab:blue", lw=2, label=f"median of {E.shape[1]} channels")
        final = np.nan_to_num(E[-1], nan=-1.0)
        for j in np.argsort(-final)[:worst]:
            n, c = keys[j]
            ax.plot(k, Ec[:, j], lw=0.9, ls="--", label=f"node {n} ch {c}: final {E[-1, j]:.1e}")
        ax.set_yscale("log")
        ax.xaxis.get_major_locator().set_params(integer=True)
        ax.legend(fontsize=7, loc="best")
    else:
        ax.text(0.5, 0.5, "no iteration in the log", ha="center", transform=ax.transAxes)
    ax.set_xlabel("iteration k")
    ax.set_ylabel("|e_k| = |y_k - target| [FS]")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def iterations_plot(path: Path, m: Mirror, title: str) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.2), constrained_layout=True)
    by: dict[str, list[int]] = {}
    for c in m.channels.values():
        by.setdefault(enum_name(StopReason, c.stop_reason), []).append(c.iteration)
    top = max((max(v) for v in by.values()), default=0)
    bins = np.arange(-0.5, top + 1.5, 1.0)
    names = sorted(by)
    if names:
        ax.hist([by[n] for n in names], bins=bins, stacked=True, label=[f"{n} ({len(by[n])})" for n in names])
        ax.legend(fontsize=8, title="stop reason")
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.set_xlabel("iterations of the channel")
    ax.set_ylabel("channels")
    ax.set_title(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def remnant_map(path: Path, m: Mirror, title: str, spec=None) -> None:
    """One panel per node over its actuator grid, one colour scale for all, labelled colour bar."""
    plt = _plt()
    nodes = m.nodes()
    cols = min(4, max(1, len(nodes)))
    rows = max(1, math.ceil(len(nodes) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols + 1.2, 3.2 * rows + 0.8), squeeze=False,
                             constrained_layout=True)
    vals = [c.remnant for c in m.channels.values() if not math.isnan(c.remnant)]
    vmin, vmax = (min(vals), max(vals)) if vals else (-1.0, 1.0)
    if vmin == vmax:
        vmin, vmax = vmin - 1e-3, vmax + 1e-3
    im = None
    for ax in axes.flat:
        ax.set_axis_off()
    for ax, n in zip(axes.flat, nodes):
        C = m.node_channels(n)
        r, cc = grid_for(C, spec)
        img = np.full(r * cc, np.nan)
        for (nn, ch), c in m.channels.items():
            if nn == n and ch < img.size:
                img[ch] = c.remnant
        ax.set_axis_on()
        im = ax.imshow(img.reshape(r, cc), vmin=vmin, vmax=vmax, cmap="viridis", interpolation="nearest")
        ax.set_title(f"node {n}", fontsize=9)
        ax.set_xlabel("column", fontsize=8)
        ax.set_ylabel("row", fontsize=8)
        ax.xaxis.get_major_locator().set_params(integer=True)
        ax.yaxis.get_major_locator().set_params(integer=True)
    if im is not None:
        cb = fig.colorbar(im, ax=axes.ravel().tolist(), label="final remnant y_k [FS]", shrink=0.8)
        cb.formatter.set_useOffset(False)  # absolute values, not "1e-5 + 1e-1"
        cb.update_ticks()
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def layout_map(path: Path, m: Mirror, title: str, cells: dict) -> None:
    """The whole mirror at its layout positions: final remnant y_k and final error e_k [FS]."""
    plt = _plt()
    rows = 1 + max(r for r, _ in cells.values())
    cols = 1 + max(c for _, c in cells.values())
    y = np.full((rows, cols), np.nan)
    e = np.full((rows, cols), np.nan)
    for key, (r, c) in cells.items():
        ch = m.channels.get(key)
        if ch is not None:
            y[r, c], e[r, c] = ch.remnant, ch.error
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.8), constrained_layout=True)
    lim = float(np.nanmax(np.abs(e))) if np.isfinite(e).any() else 1e-3
    for a, img, label, kw in ((ax[0], y, "final remnant y_k [FS]", {"cmap": "viridis"}),
                              (ax[1], e, "final error e_k = y_k - target [FS]",
                               {"cmap": "RdBu_r", "vmin": -lim, "vmax": lim})):
        im = a.imshow(img, interpolation="nearest", **kw)
        cb = fig.colorbar(im, ax=a, label=label, shrink=0.85)
        cb.formatter.set_useOffset(False)
        cb.update_ticks()
        a.set_xlabel("x [actuator pitches]")
        a.set_ylabel("row from the top [actuator pitches]")
        a.xaxis.get_major_locator().set_params(integer=True)
        a.yaxis.get_major_locator().set_params(integer=True)
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
