"""The study's table (rich) and JSON."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from remnant.study.montecarlo import ITERATION_DEFINITION, StudyResult, summary, to_json


def _fmt(x, spec="{:g}"):
    return "—" if x is None else spec.format(x)


def table(res: StudyResult) -> Table:
    cfg = res.config
    t = Table(
        title=(
            f"remnant paper: {cfg.samples} targets, n = {cfg.n} ({cfg.n * (cfg.n + 1) // 2} relays), "
            f"{res.weights_info.get('kind')} weights, model {res.model_info.get('kind')}, tol {cfg.tol:g}, "
            f"cap {cfg.max_iter}, noise σ {cfg.noise:g}"
        )
    )
    t.add_column("law", no_wrap=True)
    t.add_column("λ (V)", justify="right")
    t.add_column("med it", justify="right")
    t.add_column("mean it", justify="right")
    t.add_column("max it", justify="right")
    t.add_column("failures (why)", justify="right")
    t.add_column("fails, reachable y_d", justify="right")
    t.add_column("med |e| final", justify="right")
    t.add_column("max |e| final", justify="right")
    noisy = cfg.noise > 0
    if noisy:
        t.add_column("max |e| true", justify="right")
    t.add_column("max |A| (V)", justify="right")
    s = summary(res)
    for spec in res.laws:
        row = s[spec.key]
        fails = str(row["failures"])
        if row["failure_reasons"]:
            fails += " (" + ", ".join(f"{k} {v}" for k, v in sorted(row["failure_reasons"].items())) + ")"
        cells = [
            spec.label,
            f"{spec.lam:.1f}" if spec.kind == "BASELINE" else "",
            _fmt(row["iterations_median"]),
            _fmt(row["iterations_mean"], "{:.2f}"),
            _fmt(row["iterations_max"]),
            fails,
            str(row["failures_on_reachable_targets"]),
            f"{row['final_abs_error_median']:.2e}",
            f"{row['final_abs_error_max']:.2e}",
        ]
        if noisy:
            cells.append(f"{row['final_true_abs_error_max']:.2e}")
        cells.append(f"{row['max_abs_amplitude']:.1f}")
        t.add_row(*cells)
    return t


def print_report(res: StudyResult, console: Console) -> None:
    cfg = res.config
    console.print(table(res))
    console.print(f"[bold]Iterations:[/bold] {ITERATION_DEFINITION}")
    console.print(
        "Columns: 'fails, reachable y_d' counts failures on targets within tol of a reachable level; "
        "'|e| final' is the last measured error |y_k - y_d| (with noise: as the sensor read it"
        + ("; 'true' is the plant's noise-free remnant error" if cfg.noise > 0 else "")
        + "); 'max |A|' is the largest amplitude any run commanded."
    )
    console.print(
        f"Gains: λmax = 2 / max ρ' = {res.lambda_max:.1f} V (max ρ' = {res.max_slope:.4g} /V); baseline gains "
        f"{', '.join(f'{s.fraction:g}' for s in res.laws if s.kind == 'BASELINE')} × λmax "
        "(slow / medium / fast: 0.5 λmax is dead-beat at the steepest slope, λmax the stability bound)."
    )
    far = np.flatnonzero(res.distance_to_reachable > cfg.tol)
    if far.size:
        console.print(
            f"[yellow]{far.size} of {cfg.samples} targets lie farther than tol = {cfg.tol:g} from every level the "
            "discretized plant can reach (no law can converge on them):[/yellow]"
        )
        for i in far:
            console.print(
                f"  target #{i + 1}: y_d = {res.targets[i]:.6f}, nearest reachable level "
                f"{res.distance_to_reachable[i]:.3e} away"
            )
    else:
        console.print(
            f"Every target lies within tol = {cfg.tol:g} of a reachable level (largest distance "
            f"{res.distance_to_reachable.max():.3e})."
        )
    mirrored = int((res.reset_sign > 0).sum())
    if mirrored:
        console.print(f"{mirrored} targets lie below the post-reset remnant {res.post_reset_remnant:.4f}: mirrored reset (+A_max).")
    console.print(f"Wall time of the study: {res.wall_time_s:.1f} s")


def _strict(x):
    """NaN / inf -> None, so the file is strict JSON."""
    if isinstance(x, float):
        return x if np.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _strict(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_strict(v) for v in x]
    return x


def write_json(res: StudyResult, path: Path) -> Path:
    data = _strict(to_json(res))
    path.write_text(json.dumps(data, indent=1, allow_nan=False) + "\n")
    return path
