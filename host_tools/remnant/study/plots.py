"""Figures of the study (matplotlib, Agg): the iteration histogram and the transient of sample 1."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from remnant.study.montecarlo import StudyResult  # noqa: E402

COLORS = ["#9ecae1", "#4292c6", "#08519c", "#e6550d", "#31a354", "#756bb1", "#636363"]
MARKERS = ["v", "^", "s", "o", "D", "*", "x"]


def histogram(res: StudyResult, path: Path) -> Path:
    """One panel per law: how many targets needed k iterations (measurements)."""
    cfg = res.config
    laws = res.laws
    ncols = 3
    nrows = int(np.ceil(len(laws) / ncols))
    all_its = np.concatenate([res.iterations[s.key][res.converged[s.key]] for s in laws] + [np.array([1])])
    kmax = int(max(all_its.max(), 1))
    bins = np.arange(0.5, kmax + 1.5, 1.0) if kmax <= 40 else np.linspace(0.5, kmax + 0.5, 41)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 3.2 * nrows), sharex=True, sharey=True,
                             squeeze=False)
    for ax, spec, color in zip(axes.flat, laws, COLORS):
        k = spec.key
        conv = res.converged[k]
        its = res.iterations[k][conv]
        ax.hist(its, bins=bins, color=color, edgecolor="black", linewidth=0.5)
        fails = int((~conv).sum())
        med = f"median {np.median(its):g}" if its.size else "none converged"
        ax.set_title(f"{spec.label}\n{med}, failures {fails}/{cfg.samples}", fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    for ax in axes.flat[len(laws):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("iterations to |e| ≤ tol (measurements)")
    for ax in axes[:, 0]:
        ax.set_ylabel("targets")
    fig.suptitle(
        f"Iterations per law, {cfg.samples} targets y_d ~ N({cfg.target_mean:g}, {cfg.target_std:g}), "
        f"tol {cfg.tol:g}, n = {cfg.n} ({cfg.n * (cfg.n + 1) // 2} relays), {res.weights_info.get('kind')} weights, "
        f"model {res.model_info.get('kind')}, noise σ = {cfg.noise:g}"
        + (f"\n{far} of {cfg.samples} targets lie farther than tol from every reachable level (no law can converge on them)"
           if (far := int((res.distance_to_reachable > cfg.tol).sum())) else ""),
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def transient(res: StudyResult, path: Path) -> Path:
    """Sample 1: remnant y_k and |e_k| (log) against the measurement number k, every law."""
    cfg = res.config
    y_d = float(res.targets[0])
    fig, (ax_a, ax_y, ax_e) = plt.subplots(3, 1, figsize=(8.5, 10.0), sharex=True,
                                           gridspec_kw={"height_ratios": [0.8, 1, 1]})
    kmax = 1
    for spec, color, marker in zip(res.laws, COLORS, MARKERS):
        h = res.sample1.get(spec.key)
        if not h or not h["y"]:
            continue
        y = np.asarray(h["y"])
        e = np.abs(np.asarray(h["e"]))
        k = np.arange(1, len(y) + 1)
        kmax = max(kmax, len(y))
        ax_a.plot(k, np.asarray(h["A"]), marker=marker, color=color, label=spec.label, markersize=4, linewidth=1.2)
        ax_y.plot(k, y, marker=marker, color=color, label=spec.label, markersize=4, linewidth=1.2)
        # |e| = 0 (exact hit) would vanish on a log axis: draw it at the floor
        floor = 1e-7
        ax_e.semilogy(k, np.maximum(e, floor), marker=marker, color=color, label=spec.label, markersize=4,
                      linewidth=1.2)
    ax_a.set_ylabel("amplitude A_k (V)")
    ax_a.set_title(f"Transient of sample 1 (y_d = {y_d:.4f}, tol {cfg.tol:g}, noise σ = {cfg.noise:g}, "
                   f"A_max = {cfg.a_max:g} V, model {res.model_info.get('kind')})")
    ax_a.grid(alpha=0.3)
    lo, hi = ax_a.get_ylim()
    if hi > cfg.a_max * 0.9 or lo < -cfg.a_max * 0.9:
        for a in (-cfg.a_max, cfg.a_max):
            ax_a.axhline(a, color="red", linestyle=":", linewidth=1)
    ax_y.axhline(y_d, color="black", linestyle="--", linewidth=1, label=f"target y_d = {y_d:.4f}")
    ax_y.set_ylabel("remnant y_k (normalized)")
    ax_y.grid(alpha=0.3)
    ax_y.legend(fontsize=8, loc="lower right")
    ax_e.axhline(cfg.tol, color="black", linestyle=":", linewidth=1, label=f"tol = {cfg.tol:g}")
    ax_e.set_ylabel("|e_k| = |y_k − y_d| (normalized, log)")
    ax_e.set_xlabel("measurement k (pulses applied; k = 1 is each law's first pulse)")
    ax_e.grid(alpha=0.3, which="both")
    ax_e.legend(fontsize=8, loc="upper right")
    ax_e.set_xlim(0.5, kmax + 0.5)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
