"""The dashboard: rich renderables drawn from a :class:`~remnant.telemetry.mirror.Mirror`.

Panels: a summary line, the per-node state map over the actuator grid, convergence over time
(median and max |e| per second of telemetry time), the worst channels, node health, faults with
their cause and the latest events. The map's glyphs tell the states apart without colour (a log
or a pipe has none): ``.`` idle, ``o`` iterating, ``#`` converged, ``c`` held at the iteration
cap, ``u`` unreachable, ``s`` stopped, ``X`` fault, blank: nothing heard.
"""
from __future__ import annotations

import math
import time

from rich.columns import Columns
from rich.console import Group
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from remnant.monitor.grid import grid_for
from remnant.telemetry.mirror import Channel, Mirror, cause_name, enum_name
from remnant.wire import ChannelState, NodeState, StopReason

ACTIVE = {ChannelState.RESET, ChannelState.PULSE, ChannelState.AWAIT_MEASUREMENT, ChannelState.UPDATE}
HELD = {StopReason.CONVERGED: ("#", "green"), StopReason.ITERATION_CAP: ("c", "magenta"),
        StopReason.UNREACHABLE: ("u", "magenta"), StopReason.STOPPED: ("s", "cyan"),
        StopReason.FAULT: ("X", "bold red")}
LEGEND = ". idle  o iterating  # converged  c iteration cap  u unreachable  s stopped  X fault  (blank: not heard)"
SPARK = "▁▂▃▄▅▆▇█"


def glyph(c: Channel | None) -> tuple[str, str]:
    if c is None:
        return " ", ""
    if c.state == ChannelState.FAULT:
        return "X", "bold red"
    if c.state in ACTIVE:
        return "o", "yellow"
    if c.state == ChannelState.HOLD or c.stop_reason != StopReason.NONE:
        return HELD.get(c.stop_reason, ("#", "green"))
    return ".", "dim"


def _fmt(x: float, spec: str = ".2e") -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def _counter(v: int) -> str:
    return "-" if v < 0 else str(v)  # -1: the node does not report it


def node_map(m: Mirror, node: int, spec) -> Panel:
    n = m.node_channels(node)
    rows, cols = grid_for(n, spec)
    t = Text(no_wrap=True)
    for r in range(rows):
        for col in range(cols):
            ch = r * cols + col
            g, style = glyph(m.channels.get((node, ch))) if ch < n else (" ", "")
            t.append(g, style=style)
        if r < rows - 1:
            t.append("\n")
    held = sum(1 for (nn, _), c in m.channels.items() if nn == node and c.stop_reason == StopReason.CONVERGED)
    return Panel(t, title=f"node {node}", subtitle=f"{held}/{n} conv", expand=False, padding=(0, 0))


def layout_map(m: Mirror, cells: dict) -> Text:
    """The whole mirror at its layout positions, one character per actuator."""
    rows = 1 + max(r for r, _ in cells.values())
    cols = 1 + max(c for _, c in cells.values())
    grid = [[(" ", "")] * cols for _ in range(rows)]
    for key, (r, c) in cells.items():
        g = glyph(m.channels.get(key))
        grid[r][c] = g if g[0] != " " else ("?", "dim")  # in the layout, not heard
    t = Text(no_wrap=True)
    for r, line in enumerate(grid):
        for g, style in line:
            t.append(g, style=style)
        if r < rows - 1:
            t.append("\n")
    return t


def state_map(m: Mirror, spec, cells: dict | None = None) -> Panel:
    if cells:
        return Panel(Group(layout_map(m, cells), Text(LEGEND.replace("(blank: not heard)", "? not heard"), style="dim")),
                     title="state map over the layout (one character per actuator pitch, y up)")
    maps = [node_map(m, n, spec) for n in m.nodes()]
    body = Columns(maps) if maps else Text("no channel heard yet")
    return Panel(Group(body, Text(LEGEND, style="dim")), title="state map (channel c at row c // cols, column c % cols)")


def summary(m: Mirror, source: str) -> Text:
    states = ", ".join(f"{k} {v}" for k, v in sorted(m.state_counts().items())) or "none"
    stops = ", ".join(f"{k} {v}" for k, v in sorted(m.stop_counts().items())) or "none"
    msgs = sum(m.counts.values())
    return Text(f"remnant monitor: {source} | {msgs} messages | {len(m.channels)} channels on "
                f"{len(m.nodes())} nodes | states: {states} | stopped: {stops}"
                + (f" | {m.undecodable} undecodable" if m.undecodable else "")
                + (" | nothing heard: is `remnant telemetry` publishing on this URL?" if not msgs else ""))


def convergence(m: Mirror, width: int = 60) -> Panel:
    samples = list(m.convergence)[-width:]
    if not samples:
        return Panel(Text("no errors yet"), title="convergence")
    logs = [math.log10(max(s[1], 1e-9)) for s in samples]
    lo, hi = min(logs), max(logs)
    span = (hi - lo) or 1.0
    spark = "".join(SPARK[min(len(SPARK) - 1, int((v - lo) / span * (len(SPARK) - 1) + 0.5))] for v in logs)
    med, mx, held = m.error_stats()
    secs = (samples[-1][0] - samples[0][0]) / 1e6
    t = Text()
    t.append(f"median |e| over {secs:.0f} s (log scale {10 ** lo:.1e} .. {10 ** hi:.1e} FS): ")
    t.append(spark, style="cyan")
    t.append(f"\nnow: median |e| {med:.2e} FS, max |e| {mx:.2e} FS, {held} of {len(m.channels)} channels held")
    return Panel(t, title="convergence")


def worst_table(m: Mirror, n: int) -> Table:
    t = Table(title=f"worst {n} channels (by |e_k|)", title_justify="left")
    for col in ("node", "ch", "state", "stop", "it", "A_k [V]", "now [V]", "y_k [FS]", "target [FS]",
                "e_k [FS]", "cause"):
        t.add_column(col, justify="right" if col not in ("state", "stop", "cause") else "left", no_wrap=True)
    for c in m.worst(n):
        t.add_row(str(c.node), str(c.channel), enum_name(ChannelState, c.state),
                  enum_name(StopReason, c.stop_reason), str(c.iteration), _fmt(c.amplitude_v, ".1f"),
                  _fmt(c.voltage_v, ".1f"), _fmt(c.remnant, "+.4f"), _fmt(c.target, "+.4f"),
                  _fmt(c.error, "+.2e"), cause_name(c.cause))
    return t


def health_table(m: Mirror, now_us: int) -> Table:
    t = Table(title="node health (drop: frames dropped by the node; age: since its last heartbeat; - = not reported)", title_justify="left")
    for col in ("node", "state", "up [s]", "ch", "hold", "act", "fault", "drop", "overrun",
                "CAN err tx/rx", "load [%]", "A_max [V]", "age [s]"):
        t.add_column(col, justify="left" if col == "state" else "right", no_wrap=True)
    for n in sorted(m.health):
        h = m.health[n]
        t.add_row(str(n), enum_name(NodeState, h.state), f"{h.uptime_ms / 1e3:.1f}", str(h.channels),
                  str(h.holding), str(h.active), str(h.faulted), str(h.frames_dropped),
                  _counter(h.tick_overruns), f"{_counter(h.can_tx_errors)}/{_counter(h.can_rx_errors)}",
                  _fmt(100 * h.bus_load, ".1f"), _fmt(h.a_max_v, ".0f"), f"{max(now_us - h.utime, 0) / 1e6:.1f}")
    return t


def faults_panel(m: Mirror, n: int) -> Panel:
    faults = m.faults()
    by_cause: dict[str, int] = {}
    for c in faults:
        k = cause_name(c.cause) or "cause not reported"
        by_cause[k] = by_cause.get(k, 0) + 1
    t = Text()
    if faults:
        t.append(f"{len(faults)} channels in FAULT: " + ", ".join(f"{k} x{v}" for k, v in sorted(by_cause.items())),
                 style="bold red")
        for c in faults[:n]:
            t.append(f"\n  node {c.node} channel {c.channel}: {cause_name(c.cause) or 'cause not reported'}")
        if len(faults) > n:
            t.append(f"\n  ... {len(faults) - n} more")
    else:
        t.append("no channel in FAULT")
    node_faults = [h for h in m.health.values() if h.state == NodeState.FAULT]
    for h in node_faults:
        t.append(f"\n  node {h.node} is in FAULT", style="bold red")
    events = list(m.events)[-n:]
    if events:
        t.append("\nlatest events:")
        for e in events:
            where = "node-wide" if e.channel < 0 else f"channel {e.channel}"
            t.append(f"\n  node {e.node} {where}: {e.event} {e.text}")
    return Panel(t, title="faults and events")


def dashboard(m: Mirror, *, source: str, spec=None, cells=None, worst: int = 10, now_us: int | None = None) -> Group:
    """``spec``: the per-node grid; ``cells``: (node, channel) -> (row, col) of a layout map."""
    now = now_us if now_us is not None else int(time.time() * 1e6)
    return Group(summary(m, source), state_map(m, spec, cells), convergence(m), worst_table(m, worst),
                 health_table(m, now), faults_panel(m, worst))
