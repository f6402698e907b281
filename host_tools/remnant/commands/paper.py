"""``remnant paper``: the paper's Monte Carlo study of the update laws (remnant.study)."""
from __future__ import annotations

import argparse
from pathlib import Path

from remnant.argtypes import float_in, int_in, output_dir, positive_int
from remnant.commands._types import levels, weights_source


def model_source(text: str) -> str:
    """``plant`` (the plant's own weights) or a weights source."""
    return text if text == "plant" else weights_source(text)

NAME = "paper"
HELP = "Monte Carlo study of the update laws on the paper's plant (table, histogram, transient, JSON)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--weights", type=weights_source, default="uniform", metavar="uniform|gaussian|PATH",
                   help="plant weights: uniform (the paper, 1/N), gaussian, or an n x n .npy/.csv file "
                        "(default: uniform)")
    p.add_argument("--model", type=model_source, default="plant", metavar="plant|uniform|gaussian|PATH",
                   help="the laws' model (rho', rho^-1, lambda_max): the plant itself (default) or other "
                        "weights, to study model mismatch")
    p.add_argument("--noise", type=float_in(0.0, 1.0), default=0.0, metavar="SIGMA",
                   help="Gaussian sensor noise sigma, normalized units (default: 0)")
    p.add_argument("--seed", type=int_in(0, 2**32 - 1), default=1, help="seed of the targets, the initial interface and the noise (default: 1)")
    p.add_argument("--samples", type=positive_int, default=100, help="number of targets (default: 100)")
    p.add_argument("--tol", type=float_in(0.0, 2.0, lo_open=True), default=1e-3, help="convergence tolerance on |e| (default: 1e-3)")
    p.add_argument("--max-iter", type=positive_int, default=100, help="iteration cap, measurements per run (default: 100)")
    p.add_argument("--n", type=levels, default=1000,
                   help="thresholds per axis: n(n+1)/2 relays (default: 1000, N = 500500 as in the paper)")
    p.add_argument("--out", type=output_dir, default="out/paper", help="output directory (default: out/paper)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from remnant.cli import CliError, CliFailure
    from remnant.study import plots, report
    from remnant.study.montecarlo import StudyConfig, StudyError, run_study

    cfg = StudyConfig(n=args.n, samples=args.samples, seed=args.seed, tol=args.tol, max_iter=args.max_iter,
                      noise=args.noise, weights=args.weights, model=args.model)
    try:
        cfg.validate()
    except StudyError as exc:
        raise CliError(str(exc)) from None
    console = Console()
    if not console.is_terminal:  # piped / captured: do not squeeze the table into 80 columns
        console = Console(width=160)
    try:
        if args.no_progress:
            res = run_study(cfg)
        else:
            with Progress(TextColumn("[bold]remnant paper[/bold]"), BarColumn(), MofNCompleteColumn(),
                          TextColumn("runs"), TimeElapsedColumn(), console=console, transient=True) as bar:
                task = bar.add_task("runs", total=None)

                def progress(done: int, total: int) -> None:
                    bar.update(task, completed=done, total=total)

                res = run_study(cfg, progress)
    except StudyError as exc:
        raise CliError(str(exc)) from None

    # created only now, so that a refused study leaves nothing (--out was checked up front)
    out: Path = args.out
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CliFailure(f"--out {out}: cannot create the directory ({exc.strerror})") from None
    report.print_report(res, console)
    hist = plots.histogram(res, out / "histogram.png")
    trans = plots.transient(res, out / "transient.png")
    js = report.write_json(res, out / "paper.json")
    console.print(f"Wrote {hist}, {trans}, {js}")
    return 0
