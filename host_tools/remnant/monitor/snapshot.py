"""The dashboard's content as JSON (``remnant monitor --json FILE``): what ``--once`` shows,
plus every channel's row, readable back by a program."""
from __future__ import annotations

import json
import math
from pathlib import Path

from remnant.telemetry.mirror import Mirror


def _clean(x):
    """NaN (nothing known) becomes null: JSON has no NaN."""
    if isinstance(x, float) and math.isnan(x):
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    return x


def snapshot(m: Mirror, *, source: str, worst: int = 10) -> dict:
    return _clean({
        "source": source,
        "messages": dict(m.counts),
        "undecodable": m.undecodable,
        "channels": len(m.channels),
        "nodes": m.nodes(),
        "states": m.state_counts(),
        "stopped": m.stop_counts(),
        "health": [m.health[n].row() for n in sorted(m.health)],
        "worst": [c.row() for c in m.worst(worst)],
        "rows": [m.channels[k].row() for k in sorted(m.channels)],  # every channel, by (node, channel)
        "faults": [c.row() for c in m.faults()],
        "events": [e.__dict__ for e in m.events],
        "convergence": [{"utime_us": u, "median_abs_error_fs": med, "max_abs_error_fs": mx, "held": h}
                        for u, med, mx, h in m.convergence],
    })


def write_json(path: str, data: dict) -> None:
    text = json.dumps(data, indent=1)
    if path == "-":
        print(text)
    else:
        Path(path).write_text(text + "\n")
