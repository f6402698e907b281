"""The per-channel table (CSV and JSON) and the run's summary (JSON and a printed table)."""
from __future__ import annotations

import csv
import json
import math
from collections import Counter
from pathlib import Path

import numpy as np

from remnant.monitor.snapshot import _clean
from remnant.telemetry.mirror import Mirror, cause_name, enum_name
from remnant.wire import ChannelState, Law, StopReason

CSV_FIELDS = ["node", "channel", "state", "law", "iteration", "stop_reason", "cause", "amplitude_v",
              "voltage_v", "remnant_fs", "target_fs", "error_fs", "truth_fs", "utime_us"]


def rows(m: Mirror) -> list[dict]:
    return [m.channels[k].row() for k in sorted(m.channels)]


def write_csv(path: Path, m: Mirror) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_FIELDS)
        w.writeheader()
        for r in rows(m):
            w.writerow({k: ("" if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()})


def write_channels_json(path: Path, m: Mirror) -> None:
    out = []
    for k in sorted(m.channels):
        c = m.channels[k]
        r = c.row()
        r["errors_fs"] = [c.errors.get(i) for i in range(1, max(c.errors, default=0) + 1)]  # e_k, k = 1..
        out.append(r)
    path.write_text(json.dumps(_clean(out), indent=0) + "\n")


def law_of(m: Mirror) -> str:
    laws = Counter(enum_name(Law, c.law) for c in m.channels.values())
    return " / ".join(k for k, _ in laws.most_common()) or "unknown"


def _stats(xs) -> dict:
    a = np.asarray([x for x in xs if not math.isnan(x)], dtype=float)
    if a.size == 0:
        return {"n": 0, "median": None, "p90": None, "max": None}
    return {"n": int(a.size), "median": float(np.median(a)), "p90": float(np.percentile(a, 90)),
            "max": float(a.max())}


def summary(m: Mirror, *, run: str, mode: str, read: dict) -> dict:
    ch = list(m.channels.values())
    stops = Counter(enum_name(StopReason, c.stop_reason) for c in ch)
    causes = Counter(cause_name(c.cause) or "not reported" for c in ch if c.stop_reason == StopReason.FAULT
                     or c.state == ChannelState.FAULT)
    truth = [abs(c.truth - c.target) for c in ch if not math.isnan(c.truth) and not math.isnan(c.target)]
    return _clean({
        "run": run, "mode": mode, "law": law_of(m),
        "nodes": m.nodes(), "channels": len(ch),
        "stop_reasons": dict(stops), "converged": stops.get("CONVERGED", 0),
        "faults_by_cause": dict(causes),
        "iterations": _stats([float(c.iteration) for c in ch]),
        "final_abs_error_fs": _stats([abs(c.error) for c in ch]),
        "true_abs_error_fs": _stats(truth) if truth else None,
        "duration_s": (m.last_utime - m.first_utime) / 1e6 if m.first_utime else None,
        "messages": dict(m.counts), "undecodable": m.undecodable,
        "read": read,
    })


def summary_table(s: dict):
    from rich.table import Table

    t = Table(title=f"run {s['run']}: law {s['law']}, mode {s['mode']}", title_justify="left")
    t.add_column("quantity")
    t.add_column("value", justify="right")

    def stat(d, unit, fmt):
        if not d or not d["n"]:
            return "-"
        return f"median {d['median']:{fmt}}, p90 {d['p90']:{fmt}}, max {d['max']:{fmt}} {unit}"

    t.add_row("channels (nodes)", f"{s['channels']} ({', '.join(map(str, s['nodes']))})")
    t.add_row("converged", f"{s['converged']} of {s['channels']}")
    t.add_row("stop reasons", ", ".join(f"{k} {v}" for k, v in sorted(s["stop_reasons"].items())))
    t.add_row("faults by cause", ", ".join(f"{k} {v}" for k, v in sorted(s["faults_by_cause"].items())) or "none")
    t.add_row("iterations", stat(s["iterations"], "", ".0f"))
    t.add_row("final |e_k|", stat(s["final_abs_error_fs"], "FS", ".2e"))
    t.add_row("true |y - target|", stat(s["true_abs_error_fs"], "FS", ".2e"))
    t.add_row("duration", "-" if s["duration_s"] is None else f"{s['duration_s']:.2f} s")
    t.add_row("messages", ", ".join(f"{k} {v}" for k, v in s["messages"].items()))
    return t
