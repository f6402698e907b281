"""The main demo (``remnant run``): a table, one firmware node, the plant, a target shape,
convergence, the truth at the end, a summary, a per-channel CSV and two PNGs; everything stopped
cleanly at the end, on Ctrl-C and on failure.

Steps: build the model table blob (``remnant table build``), start the plant
(``remnant plant``, with ``--truth-out``) and the node (``remnant-node``), optionally the logger
and the telemetry bridge, wait for its heartbeat, select the law, send the targets of the shape
(SetTargets, acked), START, follow the ChannelStatus frames (error per channel and iteration)
until the heartbeat says no channel is active (or the timeout), QUERY the final states, STOP,
SIGTERM the node (it ramps every channel to 0 V), then the plant: at exit it writes the true
remnant of every channel, after the whole mirror stopped. A channel counts as converged only if
its final true |e| <= tol + 3 sigma (sigma = the plant's sensor noise); the node's own view
(stop reason CONVERGED) is printed beside it.

Each run has its own folder ``OUT/<UTC time>_<law>_<shape>/`` (``OUT`` = ``out/run`` by default)
and ``OUT/latest`` links to the newest: ``summary.json`` (the configuration and the totals),
``channels.csv`` (per channel), ``target_vs_achieved.png``, ``error_vs_iteration.png``, the
table, the truth and the children's logs.

Iterations are counted one way everywhere (the paper study's): the pulses applied and measured
up to the first |e| <= tol, the first pulse included (ChannelStatus.Iteration; a channel that
does not converge shows the pulses it got, at most max_iter).
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from remnant.cli import CliError, CliFailure
from remnant.wire import PARAMS, REMNANT_SCALE, VOLT_SCALE, StopReason

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_NODE = Path("build") / "firmware" / "port" / "linux" / "remnant-node"


def find_node_binary(explicit: str | None) -> Path:
    cands = []
    if explicit:
        cands.append(Path(explicit))
    elif os.environ.get("REMNANT_NODE"):
        cands.append(Path(os.environ["REMNANT_NODE"]))
    else:
        cands += [Path.cwd() / DEFAULT_NODE, ROOT / DEFAULT_NODE]
    for c in cands:
        if c.is_file() and os.access(c, os.X_OK):
            return c.resolve()
    chosen = bool(explicit or os.environ.get("REMNANT_NODE"))
    on_path = None if chosen else shutil.which("remnant-node")
    if on_path:
        return Path(on_path).resolve()
    where = ", ".join(map(str, cands)) + ("" if chosen else ", nor remnant-node on PATH")
    raise CliFailure(f"node binary not found ({where}): build it with scripts/setup, or pass "
                     "--node-binary / set $REMNANT_NODE")


def signal_group(p: subprocess.Popen, sig: int) -> None:
    """Send ``sig`` to the process group of ``p`` (started with ``start_new_session``), if any."""
    try:
        os.killpg(p.pid, sig)
    except ProcessLookupError:
        pass


def stop_group(p: subprocess.Popen, grace: float = 5.0) -> int | None:
    """SIGTERM the process group of ``p`` while ``p`` runs, SIGKILL after ``grace`` s; the exit
    code."""
    if p.poll() is None:
        signal_group(p, signal.SIGTERM)
        try:
            p.wait(grace)
        except subprocess.TimeoutExpired:
            signal_group(p, signal.SIGKILL)
            p.wait(5)
    return p.returncode


class Managed:
    """A child process in its own session, output to a log file; ``stop()`` = SIGTERM, then
    SIGKILL after ``grace`` s."""

    def __init__(self, name: str, argv: list[str], log: Path) -> None:
        self.name, self.argv, self.log = name, argv, log
        self._fh = open(log, "wb")
        self.p = subprocess.Popen(argv, stdout=self._fh, stderr=subprocess.STDOUT,
                                  stdin=subprocess.DEVNULL, start_new_session=True)

    def alive(self) -> bool:
        return self.p.poll() is None

    def text(self) -> str:
        self._fh.flush()
        return self.log.read_text(errors="replace")

    def wait_line(self, line: str, timeout: float) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if line in self.text():
                return
            if not self.alive():
                raise CliFailure(f"{self.name} exited ({self.p.returncode}): {self.text()[-1500:]}")
            time.sleep(0.05)
        raise CliFailure(f"{self.name} not ready within {timeout:g} s: {self.text()[-1500:]}")

    def stop(self, grace: float = 5.0) -> int | None:
        stop_group(self.p, grace)
        if not self._fh.closed:
            self._fh.close()
        return self.p.returncode


@dataclass
class DemoConfig:
    bus: str = "vcan0"
    out: Path = Path("out/run")
    node: int = 0
    channels: int = 256
    node_binary: str | None = None
    tick_us: int | None = None
    amplifiers: int | None = None
    law: str = "safe_secant"
    zernike: str = "2,0"
    amplitude: float = 0.1
    offset: float = 0.1
    timeout: float = 120.0
    table_weights: str = "uniform"
    a_max: float = 400.0
    plant_args: list[str] = field(default_factory=list)
    unpaced: bool = False
    log: bool = False
    quiet: bool = False
    measurement_timeout_ms: float | None = None  # the node's measurement timeout; None keeps
    # the node's default (the schema's timeout_us)
    telemetry: str | None = None  # LCM URL: also run `remnant telemetry` into it
    ids: str = "schema"  # CAN identifier layout of node, plant, bridge and client (--ids)


@dataclass
class DemoResult:
    rows: list[dict]  # per channel: the node's final status, target, truth (see channel_rows)
    history: dict  # channel -> [(measurement number, error)]
    targets: np.ndarray
    layout: tuple[int, int]
    elapsed_s: float
    converged: int  # by the truth when the plant gave it, else by the node's view
    files: list[Path]
    summary: dict
    folder: Path


def shape_name(zernike: str) -> str:
    """``Z2_0`` for the mode ``2,0`` (a folder-name part)."""
    return "Z" + zernike.replace(",", "_")


def run_folder(root: Path, cfg: DemoConfig, now: float | None = None) -> Path:
    """A new folder ``root/<UTC time>_<law>_<shape>`` (``-2``, ``-3``, ... if taken) and
    ``root/latest`` pointing at it."""
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(time.time() if now is None else now))
    base = f"{stamp}_{cfg.law}_{shape_name(cfg.zernike)}"
    folder, k = root / base, 1
    while True:
        try:
            folder.mkdir(parents=True)
            break
        except FileExistsError:
            k += 1
            folder = root / f"{base}-{k}"
    latest = root / "latest"
    tmp = root / f".latest-{os.getpid()}"
    tmp.unlink(missing_ok=True)
    tmp.symlink_to(folder.name)
    os.replace(tmp, latest)  # atomic: a reader sees the old or the new run, never none
    return folder


def plant_options(plant_args: list[str]):
    """The plant's parsed options (its defaults where ``plant_args`` does not set them)."""
    from remnant.cli import build_parser

    return build_parser().parse_args(["plant", *plant_args])


def read_truth(path: Path) -> dict[tuple[int, int], float]:
    """The plant's truth file (CSV ``node,channel,true_remnant``, FS): (node, channel) -> remnant."""
    import csv

    with open(path, newline="") as f:
        return {(int(r["node"]), int(r["channel"])): float(r["true_remnant"]) for r in csv.DictReader(f)}


def channel_rows(node: int, status: list[dict], targets: np.ndarray, truth: dict | None,
                 band: float) -> list[dict]:
    """Per channel: node, channel, target, achieved (by the node: target + e), true_remnant
    (the plant's, None without truth), abs_e_true, converged_true (|e_true| <= ``band``),
    iterations, stop_reason (name), plus the node's raw status under ``status``."""
    rows = []
    for r in status:
        ch = r["channel"]
        t = float(targets[ch]) if ch < len(targets) else None
        true = truth.get((node, ch)) if truth is not None else None
        e_true = abs(true - t) if true is not None and t is not None else None
        rows.append({"node": node, "channel": ch, "target": t,
                     "achieved": None if t is None else t + r["error"],
                     "true_remnant": true, "abs_e_true": e_true,
                     "converged_true": None if e_true is None else bool(e_true <= band),
                     "iterations": r["iteration"], "stop_reason": stop_name(r["stop_reason"]),
                     "error": r["error"]})
    return rows


CSV_COLUMNS = ("node", "channel", "target", "achieved", "true_remnant", "abs_e_true",
               "iterations", "stop_reason")


def write_channels_csv(path: Path, rows: list[dict]) -> None:
    """``channels.csv``: one line per channel, :data:`CSV_COLUMNS` (remnants in FS; empty = not known)."""
    import csv

    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for r in rows:
            w.writerow(["" if r[k] is None else (repr(r[k]) if isinstance(r[k], float) else r[k])
                        for k in CSV_COLUMNS])


def remnant_argv(*args: str) -> list[str]:
    return [sys.executable, "-m", "remnant", *args]


def build_table(cfg: DemoConfig, out: Path, say) -> Path | None:
    """The model table blob via ``remnant table build``; None when that command is missing
    (the node then uses its built-in uniform table)."""
    from remnant.cli import command_modules

    if "table" not in command_modules():
        say("no `remnant table` command here: the node uses its built-in uniform table")
        return None
    path = out / "table.bin"
    r = subprocess.run(remnant_argv("table", "build", "--weights", cfg.table_weights, "--a-max",
                                    f"{cfg.a_max:g}", "-o", str(path)),
                       capture_output=True, text=True, timeout=300)
    if r.returncode != 0:
        raise CliFailure(f"remnant table build failed: {r.stderr.strip() or r.stdout.strip()}")
    say(f"table: {path} ({path.stat().st_size} bytes)")
    return path


def run_demo(cfg: DemoConfig) -> DemoResult:
    from remnant import params, shapes
    from remnant.can.bus import check_interface, open_bus
    from remnant.can.client import TARGET_MAX, TARGET_MIN, NodeClient, operator_filters
    from remnant.can.codec import protocol
    from remnant.commands._operator import LAWS

    def say(msg: str) -> None:
        if not cfg.quiet:
            print(f"[run] {msg}", flush=True)

    # everything the command line decides is checked before the bus, the binary and the files
    if cfg.law not in LAWS:
        raise CliError(f"unknown law {cfg.law!r} ({', '.join(sorted(LAWS))})")
    try:
        rows_cols = shapes.grid_shape(cfg.channels)
        n, m = shapes.parse_mode(cfg.zernike)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    targets = shapes.zernike_map(n, m, *rows_cols, amplitude=cfg.amplitude, offset=cfg.offset)
    if not (TARGET_MIN <= targets.min() and targets.max() <= TARGET_MAX):
        raise CliError(f"the shape leaves [-2, 2): min {targets.min():g}, max {targets.max():g} "
                       "(lower --amplitude or --offset)")
    if cfg.measurement_timeout_ms is not None:
        params.to_raw(PARAMS["timeout_us"], round(cfg.measurement_timeout_ms * 1000))
    popts = plant_options(cfg.plant_args)
    truth_file = hasattr(popts, "truth_out")  # a plant that writes the truth at exit
    check_interface(cfg.bus)
    binary = find_node_binary(cfg.node_binary)
    try:
        out = run_folder(cfg.out, cfg)
    except OSError as exc:
        raise CliFailure(f"cannot create a run folder in {cfg.out}: {exc.strerror or exc}") from None
    say(f"run folder: {out}")
    procs: list[Managed] = []
    proto = protocol(cfg.ids)
    t_start = time.monotonic()
    old_term = signal.getsignal(signal.SIGTERM)

    def on_term(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_term)
    bus = None
    tol = PARAMS["tol"].default
    try:
        table = build_table(cfg, out, say)
        if cfg.log:
            lg = Managed("log", remnant_argv("log", "--bus", cfg.bus, "-o", str(out / "run.blf")),
                         out / "log.out")
            procs.append(lg)
            lg.wait_line("remnant log ready", 30)
        if cfg.telemetry:
            tm = Managed("telemetry", remnant_argv("telemetry", "--bus", cfg.bus, "--lcm-url", cfg.telemetry,
                                       "--ids", cfg.ids),
                         out / "telemetry.log")
            procs.append(tm)
            tm.wait_line("remnant telemetry ready", 30)
            say(f"telemetry: {cfg.bus} -> {cfg.telemetry}")
        plant_argv = remnant_argv("plant", "--bus", cfg.bus, "--nodes", str(cfg.node),
                                  "--channels-per-node", str(cfg.channels), "--a-max", f"{cfg.a_max:g}",
                                  "--summary-json", str(out / "plant.json"), "--ids", cfg.ids,
                                  *cfg.plant_args)
        if truth_file:
            plant_argv += ["--truth-out", str(out / "truth.csv")]
        if cfg.unpaced:
            plant_argv.append("--unpaced")
        plant = Managed("plant", plant_argv, out / "plant.log")
        procs.append(plant)
        plant.wait_line("remnant plant ready", 60)
        say(plant.text().strip().splitlines()[-1])
        node_argv = [str(binary), "--bus", cfg.bus, "--node", str(cfg.node), "--channels",
                     str(cfg.channels), "--ids", cfg.ids, "-v"]
        if table is not None:
            node_argv += ["--table", str(table)]
        if cfg.tick_us is not None:
            node_argv += ["--tick-us", str(cfg.tick_us)]
        if cfg.amplifiers is not None:
            node_argv += ["--amplifiers", str(cfg.amplifiers)]
        bus = open_bus(cfg.bus, can_filters=operator_filters(proto, [cfg.node]), rcvbuf=8 << 20)
        client = NodeClient(bus, channel_name=cfg.bus, proto=proto, timeout=1.0)
        node = Managed("remnant-node", node_argv, out / "node.log")
        procs.append(node)
        hb = None
        end = time.monotonic() + 10
        while hb is None:
            if not node.alive():
                raise CliFailure(f"remnant-node exited ({node.p.returncode}): {node.text()[-1500:]}")
            try:
                hb = client.heartbeat(cfg.node, timeout=0.5)
            except CliError:
                if time.monotonic() > end:
                    raise
        say(f"node {cfg.node}: heartbeat, {hb['Channels']} channels, A_max "
            f"{hb['AMax'] * VOLT_SCALE:g} V ({binary})")
        if cfg.measurement_timeout_ms is not None:
            client.set_param(cfg.node, "timeout_us", round(cfg.measurement_timeout_ms * 1000))
        client.command(cfg.node, "SELECT_LAW", law=LAWS[cfg.law])
        client.set_targets(cfg.node, list(enumerate(float(v) for v in targets)))
        say(f"targets: Zernike ({n},{m}) amplitude {cfg.amplitude:g} offset {cfg.offset:g} on "
            f"{rows_cols[0]}x{rows_cols[1]}; law {cfg.law}")
        history: dict[int, list[tuple[int, float]]] = defaultdict(list)
        t_go = time.monotonic()
        client.command(cfg.node, "START")
        say("START")
        done = False
        last_print = t_go
        deadline = t_go + cfg.timeout
        active = None
        while time.monotonic() < deadline:
            for d in client.frames(min(deadline, time.monotonic() + 0.2)):
                if d.node != cfg.node:
                    continue
                if d.name == "ChannelStatus":
                    # ChannelStatus carries the last error e_k; a new value = a new
                    # measurement (before the first one e is 0)
                    for s in proto.slots_of("ChannelStatus", d.signals):
                        h = history[s["Channel"]]
                        e = s["Error"] * REMNANT_SCALE
                        if (h and h[-1][1] != e) or (not h and e != 0.0):
                            h.append((len(h) + 1, e))
                elif d.name == "Heartbeat":
                    active = d.signals["Active"]
                    if time.monotonic() - t_go > 0.3 and active == 0:
                        done = True
                        break
            if done:
                break
            for p in procs:
                if not p.alive():
                    raise CliFailure(f"{p.name} died ({p.p.returncode}): {p.text()[-1500:]}")
            if time.monotonic() - last_print > 2.0:
                say(f"{time.monotonic() - t_go:.1f} s: {active} channels active")
                last_print = time.monotonic()
        elapsed = time.monotonic() - t_go
        status = client.query(cfg.node, 0, 0, timeout=1.0)
        if not done:
            say(f"timeout after {cfg.timeout:g} s: {active} channels still active")
        client.command(cfg.node, "STOP")
        tol = client.get_param(cfg.node, "tol", 0)
        bus.shutdown()
        bus = None
    finally:
        signal.signal(signal.SIGTERM, old_term)
        if bus is not None:
            bus.shutdown()
        codes = {}
        # node first (it ramps to 0 V), then the plant (it writes the truth of the stopped
        # mirror at exit), then the bridge and the logger
        for p in reversed(procs):
            codes[p.name] = p.stop()
    truth = None
    if truth_file:
        try:
            truth = read_truth(out / "truth.csv")
        except (OSError, ValueError, KeyError) as exc:
            say(f"no truth from the plant ({exc}): converged by the node's view only")
    else:
        say("this plant has no --truth-out: converged by the node's view only")
    band = tol + 3 * popts.noise
    rows = channel_rows(cfg.node, status, targets, truth, band)
    summary = summarize(rows, cfg, elapsed, codes, tol, popts.noise, truth is not None)
    summary["timed_out"] = not done
    try:
        summary["plant"] = json.loads((out / "plant.json").read_text())
    except (OSError, ValueError):
        pass
    write_channels_csv(out / "channels.csv", rows)
    files = [out / "channels.csv"]
    files += write_pngs(out, rows, history, targets, rows_cols, run_title(cfg, out))
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    files.append(out / "summary.json")
    converged = summary["converged_true"] if truth is not None else summary["converged_node"]
    return DemoResult(rows, dict(history), targets, rows_cols, elapsed, converged, files, summary, out)


def run_title(cfg: DemoConfig, out: Path) -> str:
    return (f"law {cfg.law}, Zernike ({cfg.zernike}) amplitude {cfg.amplitude:g} FS offset "
            f"{cfg.offset:g} FS\n{cfg.channels} channels, run {out.name}")


def config_dict(cfg: DemoConfig) -> dict:
    from dataclasses import asdict

    return {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(cfg).items()}


def summarize(rows: list[dict], cfg: DemoConfig, elapsed: float, codes: dict, tol: float,
              sigma: float, has_truth: bool) -> dict:
    """summary.json: the configuration, the node's view and the truth."""
    e_true = [r["abs_e_true"] for r in rows if r["abs_e_true"] is not None]
    return {
        "config": config_dict(cfg), "channels": len(rows), "elapsed_s": elapsed,
        "law": cfg.law, "tol": tol, "noise_sigma": sigma, "converged_band": tol + 3 * sigma,
        "converged_node": sum(r["stop_reason"] == "CONVERGED" for r in rows),
        "converged_true": sum(bool(r["converged_true"]) for r in rows) if has_truth else None,
        "converged": (sum(bool(r["converged_true"]) for r in rows) if has_truth
                      else sum(r["stop_reason"] == "CONVERGED" for r in rows)),
        "converged_by": "truth: final true |e| <= tol + 3 sigma" if has_truth else "the node's view",
        "stop_reasons": dict(Counter(r["stop_reason"] for r in rows)),
        "iterations_total": sum(r["iterations"] for r in rows),
        "iterations_counted": ITERATIONS_COUNTED,
        "max_abs_error": max(abs(r["error"]) for r in rows) if rows else None,
        "max_abs_error_true": max(e_true) if e_true else None,
        "exit_codes": codes}


ITERATIONS_COUNTED = "pulses applied and measured up to the first |e| <= tol, the first included"


def stop_name(v: int) -> str:
    return StopReason(v).name if v in StopReason._value2member_map_ else "?"


def print_summary(res: DemoResult) -> None:
    """The node's view (stop reasons, iterations, |e| it measured) and the truth beside it."""
    from rich.table import Table

    from remnant.cli import console

    s = res.summary
    truth = s["converged_true"] is not None
    groups: dict[str, list[dict]] = defaultdict(list)
    for r in res.rows:
        groups[r["stop_reason"]].append(r)
    t = Table(title=f"{len(res.rows)} channels, {res.elapsed_s:.2f} s: the node's view"
              + (" and the truth" if truth else ""), pad_edge=False,
              caption=f"iterations: {ITERATIONS_COUNTED} (as the paper study)")
    cols = ["stop reason (node)", "channels", "iterations min/median/max", "node |e| median", "node |e| max"]
    if truth:
        cols += ["true |e| median", "true |e| max", "within tol + 3 sigma"]
    for c in cols:
        t.add_column(c, justify="left" if c.startswith("stop") else "right")
    for name, rs in sorted(groups.items(), key=lambda kv: -len(kv[1])):
        it = np.array([r["iterations"] for r in rs])
        e = np.abs([r["error"] for r in rs])
        cells = [name, str(len(rs)), f"{it.min()}/{np.median(it):g}/{it.max()}",
                 f"{np.median(e):.2e}", f"{e.max():.2e}"]
        if truth:
            et = np.array([r["abs_e_true"] for r in rs], dtype=float)
            cells += [f"{np.nanmedian(et):.2e}", f"{np.nanmax(et):.2e}",
                      str(sum(bool(r["converged_true"]) for r in rs))]
        t.add_row(*cells)
    con = console()
    con.print(t)
    key = (lambda r: -(r["abs_e_true"] or 0.0)) if truth else (lambda r: -abs(r["error"]))
    worst = sorted(res.rows, key=key)[:5]
    con.print(("worst channels (truth): " if truth else "worst channels: ") + ", ".join(
        f"{r['channel']} (|e| {abs(r['error']):.1e} node"
        + (f", {r['abs_e_true']:.1e} true" if truth else "")
        + f", {r['iterations']} it, {r['stop_reason']})" for r in worst))
    n = len(res.rows)
    con.print(f"node's view: {s['converged_node']}/{n} CONVERGED, max |e| {s['max_abs_error']:.2e}")
    if truth:
        con.print(f"truth: {s['converged_true']}/{n} converged (final true |e| <= tol + 3 sigma = "
                  f"{s['tol']:.3g} + 3 x {s['noise_sigma']:.3g}), max true |e| {s['max_abs_error_true']:.2e}")
    else:
        con.print("truth: not available (the plant has no --truth-out)")
    con.print(f"totals: {res.converged}/{n} converged ({s['converged_by']}), {s['iterations_total']} "
              f"pulses (iterations summed), {res.elapsed_s:.2f} s"
              + (f"; plant bus load {s['plant']['bus_load_percent']:.1f} %, "
                 f"{s['plant']['frames_rx']} + {s['plant']['frames_tx']} frames" if "plant" in s else ""))
    con.print(f"run folder: {res.folder}")
    con.print("files: " + ", ".join(str(f) for f in res.files))


def _map_axes(a, title: str) -> None:
    from matplotlib.ticker import MaxNLocator

    a.set_title(title)
    a.set_xlabel("column")
    a.set_ylabel("row")
    a.xaxis.set_major_locator(MaxNLocator(integer=True))
    a.yaxis.set_major_locator(MaxNLocator(integer=True))


def write_pngs(out: Path, rows, history, targets, layout, title: str = "") -> list[Path]:
    """``target_vs_achieved.png`` (target, achieved by the node, true remnant when known, and the
    error map) and ``error_vs_iteration.png``; titled, integer ticks, labelled colour bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rr, cc = layout
    n = len(targets)
    achieved, true = np.full(n, np.nan), np.full(n, np.nan)
    for r in rows:
        if r["channel"] < n:
            achieved[r["channel"]] = r["achieved"]
            if r["true_remnant"] is not None:
                true[r["channel"]] = r["true_remnant"]
    has_truth = bool(np.isfinite(true).any())
    maps = [(targets, "target remnant"), (achieved, "achieved remnant (node's view)")]
    if has_truth:
        maps.append((true, "true remnant (plant, after the stop)"))
    files = []
    fig, ax = plt.subplots(1, len(maps) + 1, figsize=(4.4 * (len(maps) + 1), 4.4), constrained_layout=True)
    vals = np.concatenate([m[np.isfinite(m)] for m, _ in maps])
    lim = (vals.min(), vals.max()) if vals.size else (0.0, 1.0)
    for a, (data, name) in zip(ax, maps):
        im = a.imshow(data.reshape(rr, cc), vmin=lim[0], vmax=lim[1], cmap="viridis")
        _map_axes(a, name)
    fig.colorbar(im, ax=ax[:len(maps)], label="remnant [FS, normalized full scale]", shrink=0.85)
    err = (true if has_truth else achieved) - targets
    fin = err[np.isfinite(err)]
    vmax = max(float(np.abs(fin).max()) if fin.size else 0.0, 1e-6)
    im2 = ax[-1].imshow(err.reshape(rr, cc), cmap="coolwarm", vmin=-vmax, vmax=vmax)
    _map_axes(ax[-1], ("true" if has_truth else "achieved") + " - target")
    fig.colorbar(im2, ax=ax[-1], label="error [FS]", shrink=0.85)
    if title:
        fig.suptitle(title)
    p = out / "target_vs_achieved.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    files.append(p)

    fig, ax = plt.subplots(figsize=(8, 4.8), constrained_layout=True)
    for ch, h in sorted(history.items()):
        if h:
            it, e = zip(*h)
            ax.semilogy(it, np.maximum(np.abs(e), 1e-7), lw=0.6, alpha=0.5, marker=".", ms=2)
    tol = PARAMS["tol"].default
    ax.axhline(tol, color="k", ls="--", lw=0.8, label=f"tolerance {tol:.3g} (default)")
    ax.set_xlabel("iteration (measured pulse; the first is 1)")
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.set_ylabel("|error| measured by the node [FS]")
    ax.set_title(f"error per channel against iteration ({len(history)} channels)"
                 + (f"\n{title}" if title else ""), fontsize=10)
    ax.legend(loc="upper right")
    p = out / "error_vs_iteration.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    files.append(p)
    return files
