"""The actuator layout of a mirror across nodes: (node, channel) -> (x, y).

A layout file is CSV with a header line ``node,channel,x,y`` and one line per actuator (lines
starting with ``#`` are comments; the columns may come in any order, other columns are
ignored). ``node`` is 0..15, ``channel`` local to the node (0..1023), ``x`` and ``y`` the
actuator's position in any one unit (mm, or actuator pitches; y up). Every (node, channel)
appears once.

The pupil (where the unit disk of a Zernike mode lies): its centre is the middle of the
layout's bounding box, its radius half the larger side of the box plus half the actuator pitch
(the median distance to the nearest neighbour), so the pupil of a square grid is the disk
inscribed in it: for one node this is exactly the per-node grid of :mod:`remnant.shapes`.

:func:`grid` makes the demo's layout: each node a 16 x 16 grid (the most square grid of its
channel count; channel = row * cols + col, row 0 at the top), the nodes tiled the same way
(node blocks side by side, row-major), positions in actuator pitches.
"""
from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from remnant.shapes import grid_shape
from remnant.wire import FIELDS, MAX_NODES

CHANNEL_MAX = FIELDS["NodeCommand"]["ChannelFirst"].max_raw
COLUMNS = ("node", "channel", "x", "y")


@dataclass(frozen=True)
class Layout:
    """Actuators in file order: ``node[i]``, ``channel[i]`` at ``(x[i], y[i])``."""

    node: np.ndarray
    channel: np.ndarray
    x: np.ndarray
    y: np.ndarray

    def __len__(self) -> int:
        return len(self.node)

    def nodes(self) -> list[int]:
        return sorted({int(n) for n in self.node})

    def of_node(self, node: int) -> np.ndarray:
        """Indexes of ``node``'s actuators, by channel."""
        idx = np.flatnonzero(self.node == node)
        return idx[np.argsort(self.channel[idx], kind="stable")]

    def pupil(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions in pupil units (the pupil is the unit disk), see the module doc."""
        cx = (self.x.max() + self.x.min()) / 2
        cy = (self.y.max() + self.y.min()) / 2
        half = max(self.x.max() - self.x.min(), self.y.max() - self.y.min()) / 2
        radius = half + pitch(self.x, self.y) / 2
        radius = radius if radius > 0 else 1.0  # one actuator: the pupil's centre
        return (self.x - cx) / radius, (self.y - cy) / radius


def pitch(x: np.ndarray, y: np.ndarray) -> float:
    """The median distance of an actuator to its nearest neighbour (0 for one actuator)."""
    if len(x) < 2:
        return 0.0
    nearest = []
    pts = np.column_stack([x, y])
    for i in range(0, len(pts), 512):  # blocks: 2048 actuators need no 32 MB matrix
        d = np.hypot(*(pts[i:i + 512, None, :] - pts[None, :, :]).transpose(2, 0, 1))
        d[np.arange(d.shape[0]), np.arange(i, i + d.shape[0])] = np.inf
        nearest.append(d.min(axis=1))
    return float(np.median(np.concatenate(nearest)))


def make(node, channel, x, y) -> Layout:
    """A checked layout: node and channel numbers in range, finite positions, no (node, channel)
    twice, at least one actuator; ValueError naming the problem."""
    node, channel = np.asarray(node, dtype=np.int64), np.asarray(channel, dtype=np.int64)
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if len(node) == 0:
        raise ValueError("the layout has no actuator")
    if node.min() < 0 or node.max() >= MAX_NODES:
        raise ValueError(f"node numbers must be 0..{MAX_NODES - 1}")
    if channel.min() < 0 or channel.max() > CHANNEL_MAX:
        raise ValueError(f"channel numbers must be 0..{CHANNEL_MAX}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("positions must be finite numbers")
    keys = node * (CHANNEL_MAX + 1) + channel
    uniq, counts = np.unique(keys, return_counts=True)
    if counts.max() > 1:
        k = int(uniq[counts.argmax()])
        raise ValueError(f"node {k // (CHANNEL_MAX + 1)} channel {k % (CHANNEL_MAX + 1)} appears "
                         f"{counts.max()} times")
    return Layout(node, channel, x, y)


def read(path: str | Path) -> Layout:
    """The layout file ``path`` (format: the module doc); ValueError naming the file and line."""
    path = Path(path)
    rows = [ln for ln in path.read_text().splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    reader = csv.DictReader(io.StringIO("\n".join(rows)))
    missing = [c for c in COLUMNS if c not in (reader.fieldnames or [])]
    if missing:
        raise ValueError(f"{path}: not a layout file (header needs {','.join(COLUMNS)}; "
                         f"missing {','.join(missing)})")
    cols: dict[str, list] = {c: [] for c in COLUMNS}
    for i, r in enumerate(reader, start=2):
        try:
            cols["node"].append(int(r["node"]))
            cols["channel"].append(int(r["channel"]))
            cols["x"].append(float(r["x"]))
            cols["y"].append(float(r["y"]))
        except (TypeError, ValueError):
            raise ValueError(f"{path}: line {i} of the data is not node,channel,x,y numbers") from None
    try:
        return make(**cols)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def write(path: str | Path, lay: Layout) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for n, c, x, y in zip(lay.node, lay.channel, lay.x, lay.y):
            w.writerow([int(n), int(c), f"{x:.10g}", f"{y:.10g}"])


def grid(nodes, channels: int, rows: int | None = None) -> Layout:
    """The demo's layout: every node of ``nodes`` a ``rows x cols`` grid of ``channels``
    (default the most square), the node blocks tiled the same way; positions in pitches."""
    nodes = list(nodes)
    if rows is None:
        rows, cols = grid_shape(channels)
    elif rows < 1 or channels % rows:
        raise ValueError(f"{channels} channels do not fill {rows} rows")
    else:
        cols = channels // rows
    _, bcols = grid_shape(len(nodes))
    ch = np.arange(channels)
    parts = []
    for k, n in enumerate(nodes):
        br, bc = divmod(k, bcols)
        parts.append((np.full(channels, n), ch, bc * cols + ch % cols, -(br * rows + ch // cols)))
    return make(*(np.concatenate(p) for p in zip(*parts)))
