"""Where a node's channels sit on the map: a ROWS x COLS grid, channel c at row c // COLS,
column c % COLS (the demo's 16 x 16 actuator layout per node)."""
from __future__ import annotations

import argparse
import math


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
