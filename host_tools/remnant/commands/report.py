"""``remnant report LOG``: PNGs, per-channel CSV/JSON and a summary of a run from its telemetry."""
from __future__ import annotations

import re

from remnant.argtypes import input_file, int_in, output_dir
from remnant.monitor.grid import add_grid_option, add_layout_option
from remnant.report.sources import CAN_SUFFIXES, can_log_file

NAME = "report"
HELP = "write the report of a run (PNGs, per-channel CSV/JSON, summary) from an lcm-logger file"
EPILOG = f"""\
Writes into --out:
  errors.png       |e_k| [FS] against iteration k: median, 10..90th percentile band and
                   min..max envelope over the channels (a stopped channel keeps its last
                   error), the worst channels named
  iterations.png   histogram of the channels' iteration counts, stacked by stop reason
  remnant_map.png  the final remnant y_k [FS] per node over its actuator grid, titled with
                   law, mode and run; with --layout the whole mirror at the actuators'
                   positions, beside the final error e_k [FS]
  channels.csv     one row per channel: state, law, iteration, stop reason, cause,
                   amplitude_v A_k [V], voltage_v [V], remnant/target/error/truth [FS]
  channels.json    the same plus errors_fs, e_k for k = 1.. of the channel's latest run
  summary.json     the summary table (also printed)
LOG is recorded with `lcm-logger --lcm-url=URL FILE` while `remnant telemetry` runs; a CAN log
({' '.join(CAN_SUFFIXES)}, e.g. from `remnant log`) is bridged the same way with --can-log.
"""

MODE_IN_EVENT = re.compile(r"\bmode[ =]+([^;]+)")


def add_arguments(p):
    p.add_argument("log", nargs="?", type=input_file, metavar="LOG",
                   help="lcm-logger file of the run (REMNANT_* channels)")
    p.add_argument("--can-log", type=can_log_file, action="append", default=[], metavar="FILE",
                   help="a CAN log of a bus, decoded through the telemetry bridge (repeatable)")
    p.add_argument("-o", "--out", type=output_dir, default=None, metavar="DIR",
                   help="output directory (default report-RUN in the current directory)")
    p.add_argument("--run", default=None, metavar="NAME",
                   help="the run's name in titles (default: the log's file name without suffix)")
    p.add_argument("--mode", default=None, metavar="TEXT",
                   help="the target shape in titles, e.g. 'Z(2,0) 0.1 FS' (default: from a run event "
                        "text 'mode ...', else 'not recorded')")
    add_grid_option(p)
    add_layout_option(p)
    p.add_argument("--worst", type=int_in(0, 20), default=5,
                   help="worst channels named in errors.png (0..20, default 5)")


def _mode(m, given):
    if given:
        return given
    for e in reversed(m.events):
        hit = MODE_IN_EVENT.search(e.text)
        if hit:
            return hit.group(1).strip()
    return "not recorded"


def run(args):
    from pathlib import Path

    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from remnant.cli import CliError, CliFailure
    from remnant.monitor.snapshot import write_json
    from remnant.report import plots, tables
    from remnant.report.sources import load
    from remnant.telemetry.channels import CHANNEL_TELEMETRY

    if args.log is None and not args.can_log:
        raise CliError("give an lcm-logger file LOG, or --can-log FILE")
    from remnant.monitor.grid import layout_cells, read_layout

    cells = layout_cells(read_layout(args.layout)) if args.layout else None
    first = args.log or args.can_log[0]
    run_name = args.run or Path(first).name.split(".")[0]
    out = args.out or Path(f"report-{run_name}")
    console = Console(stderr=True)
    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
                  TimeElapsedColumn(), console=console, transient=True,
                  disable=not console.is_terminal) as prog:
        task = prog.add_task(f"reading {first}", total=1)
        m, read = load(args.log, args.can_log,
                       progress=lambda done, total: prog.update(task, completed=done, total=total))
        if not m.counts[CHANNEL_TELEMETRY]:
            raise CliFailure(f"{first}: no channel telemetry in it (was `remnant telemetry` running?)")
        mode = _mode(m, args.mode)
        law = tables.law_of(m)
        title = f"law {law}, mode {mode}, run {run_name}"
        out.mkdir(parents=True, exist_ok=True)
        steps = [("errors.png", lambda p: plots.error_plot(p, m, f"error against iteration: {title}", args.worst)),
                 ("iterations.png", lambda p: plots.iterations_plot(p, m, f"iterations per channel: {title}")),
                 ("remnant_map.png", lambda p: plots.layout_map(p, m, f"final remnant: {title}", cells) if cells
                  else plots.remnant_map(p, m, f"final remnant: {title}", args.grid)),
                 ("channels.csv", lambda p: tables.write_csv(p, m)),
                 ("channels.json", lambda p: tables.write_channels_json(p, m))]
        task2 = prog.add_task("writing", total=len(steps))
        for name, write in steps:
            prog.update(task2, description=f"writing {name}")
            write(out / name)
            prog.advance(task2)
    s = tables.summary(m, run=run_name, mode=mode, read=read)
    write_json(str(out / "summary.json"), s)
    Console(highlight=False, width=None if __import__("sys").stdout.isatty() else 120).print(tables.summary_table(s))
    print(f"remnant report: {len(m.channels)} channels -> {out}/ "
          f"({', '.join(n for n, _ in steps)}, summary.json)")
    return 0
