"""Where channels sit on the map: per node a ROWS x COLS grid, channel c at row c // COLS,
column c % COLS (the demo's 16 x 16 actuator layout per node); or, with a layout file
(:mod:`remnant.layout`: node,channel,x,y), the whole mirror at its actuators' positions."""
from __future__ import annotations

import argparse
import math

from remnant.argtypes import input_file


def grid_spec(text: str) -> tuple[int, int]:
    """argparse type: ``ROWSxCOLS`` (each 1..64), e.g. 16x16."""
    parts = text.lower().split("x")
    try:
        r, c = (int(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not ROWSxCOLS (e.g. 16x16)") from None
    if not (1 <= r <= 64 and 1 <= c <= 64):
        raise argparse.ArgumentTypeError(f"{text!r}: rows and columns must be in 1..64")
    return r, c


def grid_for(channels: int, spec: tuple[int, int] | None = None) -> tuple[int, int]:
    """The grid of a node with ``channels`` channels: ``spec`` when given (grown by rows when
    too small), else the squarest grid that holds them (16 x 16 for 256)."""
    if spec is not None:
        r, c = spec
        return max(r, math.ceil(channels / c)), c
    c = max(1, math.ceil(math.sqrt(channels)))
    return max(1, math.ceil(channels / c)), c


def add_grid_option(p) -> None:
    """``--grid ROWSxCOLS`` (monitor and report draw the same maps)."""
    p.add_argument("--grid", type=grid_spec, default=None, metavar="ROWSxCOLS",
                   help="actuator grid per node, channel c at row c // COLS (default: squarest, "
                        "16x16 for 256 channels)")


def add_layout_option(p) -> None:
    p.add_argument("--layout", type=input_file, metavar="FILE",
                   help="layout file node,channel,x,y (docs/operator.md): one mirror-wide map at the "
                        "actuators' positions instead of a grid per node")


def read_layout(path: str):
    """The layout of ``path`` (a malformed file is a usage error naming file and line)."""
    from remnant import layout
    from remnant.cli import CliError

    try:
        return layout.read(path)
    except ValueError as exc:
        raise CliError(str(exc)) from None


def layout_cells(lay) -> dict[tuple[int, int], tuple[int, int]]:
    """(node, channel) -> (row, column) of a character map: positions in units of the
    actuator pitch, y up (row 0 at the top)."""
    from remnant.layout import pitch

    p = pitch(lay.x, lay.y) or 1.0
    x0, y1 = lay.x.min(), lay.y.max()
    return {(int(n), int(c)): (int(round((y1 - y) / p)), int(round((x - x0) / p)))
            for n, c, x, y in zip(lay.node, lay.channel, lay.x, lay.y)}
