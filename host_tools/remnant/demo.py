"""The main demo (``remnant run``): a table, one firmware node, the plant, a target shape,
convergence, a summary and two PNGs; everything stopped cleanly at the end, on Ctrl-C and on
failure.

Steps: build the model table blob (``remnant table build``), start the plant
(``remnant plant``) and the node (``remnant-node``), wait for its heartbeat, select the law, send
the targets of the shape (SetTargets, acked), START, follow the ChannelStatus frames (error per
channel and iteration) until the heartbeat says no channel is active (or the timeout), QUERY the
final states, print the summary, write ``target_vs_achieved.png`` and ``error_vs_iteration.png``
(``out/run/`` by default), then STOP, SIGTERM the node (it ramps every channel to 0 V) and the
plant.

Iterations are counted one way everywhere (the paper study's): the pulses applied and measured
up to the first |e| <= tol, the first pulse included (ChannelStatus.Iteration; a channel that
does not converge shows the pulses it got, at most max_iter).
"""
from __future__ import annotations

import json
import os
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
    raise CliFailure(f"node binary not found ({', '.join(map(str, cands))}): build it with "
                   "scripts/setup, or pass --node-binary / set $REMNANT_NODE")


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


@dataclass
class DemoResult:
    rows: list[dict]
    history: dict  # channel -> [(measurement number, error)]
    targets: np.ndarray
    layout: tuple[int, int]
    elapsed_s: float
    converged: int
    files: list[Path]
    summary: dict


def remnant_argv(*args: str) -> list[str]:
    return [sys.executable, "-m", "remnant", *args]


def build_table(cfg: DemoConfig, say) -> Path | None:
    """The model table blob via ``remnant table build``; None when that command is missing
    (the node then uses its built-in uniform table)."""
    from remnant.cli import command_modules

    if "table" not in command_modules():
        say("no `remnant table` command here: the node uses its built-in uniform table")
        return None
    path = cfg.out / "table.bin"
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
    check_interface(cfg.bus)
    binary = find_node_binary(cfg.node_binary)
    try:
        cfg.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CliFailure(f"cannot create {cfg.out}: {exc.strerror or exc}") from None
    procs: list[Managed] = []
    proto = protocol()
    t_start = time.monotonic()
    old_term = signal.getsignal(signal.SIGTERM)

    def on_term(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_term)
    bus = None
    try:
        table = build_table(cfg, say)
        if cfg.log:
            lg = Managed("log", remnant_argv("log", "--bus", cfg.bus, "-o", str(cfg.out / "run.blf")),
                         cfg.out / "log.out")
            procs.append(lg)
            lg.wait_line("remnant log ready", 30)
        plant_argv = remnant_argv("plant", "--bus", cfg.bus, "--nodes", str(cfg.node),
                                  "--channels-per-node", str(cfg.channels), "--a-max", f"{cfg.a_max:g}",
                                  "--summary-json", str(cfg.out / "plant.json"), *cfg.plant_args)
        if cfg.unpaced:
            plant_argv.append("--unpaced")
        plant = Managed("plant", plant_argv, cfg.out / "plant.log")
        procs.append(plant)
        plant.wait_line("remnant plant ready", 60)
        say(plant.text().strip().splitlines()[-1])
        node_argv = [str(binary), "--bus", cfg.bus, "--node", str(cfg.node), "--channels",
                     str(cfg.channels), "-v"]
        if table is not None:
            node_argv += ["--table", str(table)]
        if cfg.tick_us is not None:
            node_argv += ["--tick-us", str(cfg.tick_us)]
        if cfg.amplifiers is not None:
            node_argv += ["--amplifiers", str(cfg.amplifiers)]
        bus = open_bus(cfg.bus, can_filters=operator_filters(proto, [cfg.node]), rcvbuf=8 << 20)
        client = NodeClient(bus, channel_name=cfg.bus, proto=proto, timeout=1.0)
        node = Managed("remnant-node", node_argv, cfg.out / "node.log")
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
        rows = client.query(cfg.node, 0, 0, timeout=1.0)
        if not done:
            say(f"timeout after {cfg.timeout:g} s: {active} channels still active")
        client.command(cfg.node, "STOP")
        bus.shutdown()
        bus = None
    finally:
        signal.signal(signal.SIGTERM, old_term)
        if bus is not None:
            bus.shutdown()
        codes = {}
        for p in reversed(procs):  # node first (ramps to 0 V), then plant, then logger
            codes[p.name] = p.stop()
    converged = sum(1 for r in rows if r["stop_reason"] == StopReason.CONVERGED)
    summary = {"channels": len(rows), "converged": converged, "elapsed_s": elapsed,
               "stop_reasons": dict(Counter(stop_name(r["stop_reason"]) for r in rows)),
               "iterations_total": sum(r["iteration"] for r in rows),
               "iterations_counted": ITERATIONS_COUNTED,
               "max_abs_error": max(abs(r["error"]) for r in rows) if rows else None,
               "exit_codes": codes, "law": cfg.law, "timed_out": not done}
    try:
        summary["plant"] = json.loads((cfg.out / "plant.json").read_text())
    except (OSError, ValueError):
        pass
    files = write_pngs(cfg.out, rows, history, targets, rows_cols)
    (cfg.out / "summary.json").write_text(json.dumps(summary, indent=1))
    files.append(cfg.out / "summary.json")
    return DemoResult(rows, dict(history), targets, rows_cols, elapsed, converged, files, summary)


ITERATIONS_COUNTED = "pulses applied and measured up to the first |e| <= tol, the first included"


def stop_name(v: int) -> str:
    return StopReason(v).name if v in StopReason._value2member_map_ else "?"


def print_summary(res: DemoResult) -> None:
    from rich.console import Console
    from rich.table import Table

    groups: dict[str, list[dict]] = defaultdict(list)
    for r in res.rows:
        groups[stop_name(r["stop_reason"])].append(r)
    t = Table(title=f"{len(res.rows)} channels, {res.elapsed_s:.2f} s", pad_edge=False,
              caption=f"iterations: {ITERATIONS_COUNTED} (as the paper study)")
    for c in ("stop reason", "channels", "iterations min/median/max", "|e| median", "|e| max"):
        t.add_column(c, justify="left" if c == "stop reason" else "right")
    for name, rs in sorted(groups.items(), key=lambda kv: -len(kv[1])):
        it = np.array([r["iteration"] for r in rs])
        e = np.abs([r["error"] for r in rs])
        t.add_row(name, str(len(rs)), f"{it.min()}/{np.median(it):g}/{it.max()}",
                  f"{np.median(e):.2e}", f"{e.max():.2e}")
    con = Console()
    con.print(t)
    worst = sorted(res.rows, key=lambda r: -abs(r["error"]))[:5]
    con.print("worst channels: " + ", ".join(
        f"{r['channel']} (|e| {abs(r['error']):.1e}, {r['iteration']} it, "
        f"{stop_name(r['stop_reason'])})" for r in worst))
    s = res.summary
    con.print(f"totals: {res.converged}/{len(res.rows)} converged, {s['iterations_total']} pulses "
              "(iterations summed), "
              f"max |e| {s['max_abs_error']:.2e}, {res.elapsed_s:.2f} s"
              + (f"; plant bus load {s['plant']['bus_load_percent']:.1f} %, "
                 f"{s['plant']['frames_rx']} + {s['plant']['frames_tx']} frames" if "plant" in s else ""))
    con.print("files: " + ", ".join(str(f) for f in res.files))


def write_pngs(out: Path, rows, history, targets, layout) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rr, cc = layout
    n = len(targets)
    achieved = np.full(n, np.nan)
    for r in rows:
        if r["channel"] < n:
            achieved[r["channel"]] = targets[r["channel"]] + r["error"]  # e = y - target
    files = []
    fig, ax = plt.subplots(1, 3, figsize=(13, 4.2), constrained_layout=True)
    lim = (np.nanmin([targets.min(), np.nanmin(achieved)]), np.nanmax([targets.max(), np.nanmax(achieved)]))
    for a, data, title in ((ax[0], targets, "target remnant"), (ax[1], achieved, "achieved remnant")):
        im = a.imshow(data.reshape(rr, cc), vmin=lim[0], vmax=lim[1], cmap="viridis")
        a.set_title(title)
        a.set_xlabel("column")
        a.set_ylabel("row")
    fig.colorbar(im, ax=ax[:2], label="normalized full scale", shrink=0.85)
    err = achieved - targets
    vmax = max(np.nanmax(np.abs(err)), 1e-6)
    im2 = ax[2].imshow(err.reshape(rr, cc), cmap="coolwarm", vmin=-vmax, vmax=vmax)
    ax[2].set_title("achieved - target")
    fig.colorbar(im2, ax=ax[2], shrink=0.85)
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
    ax.set_ylabel("|error| (normalized full scale)")
    ax.set_title(f"error per channel against iteration ({len(history)} channels)")
    ax.legend(loc="upper right")
    p = out / "error_vs_iteration.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    files.append(p)
    return files
