"""argparse types of remnant's own quantities, shared by the commands: node and channel numbers
and ranges, targets, A_max, Preisach levels, Zernike modes, weight sources. The generic kinds
(a whole number or a finite number in a range, files, interface names) are in
:mod:`remnant.argtypes`."""
from __future__ import annotations

import argparse

from remnant.argtypes import float_in, input_file, int_in
from remnant.can.client import TARGET_MAX, TARGET_MIN
from remnant.wire import A_MAX_LIMIT_V, FIELDS, MAX_NODES

CHANNEL_MAX = FIELDS["NodeCommand"]["ChannelFirst"].max_raw  # channels are local to the node
CHANNELS_MAX = FIELDS["Heartbeat"]["Channels"].max_raw  # channels of one node
LEVELS_MAX = 8000  # Preisach grid n: n x n weights per table, 8000 is 512 MB of doubles

node_number = int_in(0, MAX_NODES - 1)
channel_number = int_in(0, CHANNEL_MAX)
channels_count = int_in(1, CHANNELS_MAX)
target = float_in(TARGET_MIN, TARGET_MAX)  # remnant, normalized full scale
a_max_volts = float_in(1.0, float(A_MAX_LIMIT_V))
levels = int_in(2, LEVELS_MAX)


def channel_span(text: str) -> tuple[int, int]:
    """``FIRST-LAST`` (inclusive, local channels) as (first, count)."""
    try:
        a, b = (int(v) for v in text.split("-"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not FIRST-LAST, e.g. 0-15") from None
    if not 0 <= a <= b <= CHANNEL_MAX:
        raise argparse.ArgumentTypeError(f"{text} is not a range FIRST <= LAST in 0..{CHANNEL_MAX}")
    return a, b - a + 1


def int_list(lo: int, hi: int, what: str, *, empty: bool = False):
    """A comma list of whole numbers in ``lo..hi`` (sorted, no duplicates)."""

    def parse(text: str) -> list[int]:
        try:
            vals = sorted({int(v) for v in text.split(",") if v.strip() != ""})
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a comma list of {what}") from None
        if (not vals and not empty) or any(not lo <= v <= hi for v in vals):
            raise argparse.ArgumentTypeError(f"{text!r}: {what} must be {lo}..{hi}")
        return vals

    parse.__name__ = "list"
    return parse


node_list = int_list(0, MAX_NODES - 1, "node numbers")


def zernike_mode(text: str) -> tuple[int, int]:
    """An existing Zernike mode as (n, m): ``N,M`` or a Noll index ``J``."""
    from remnant import shapes

    try:
        return shapes.parse_mode(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def weights_source(text: str) -> str:
    """``uniform``, ``gaussian`` or a readable weights file."""
    return text if text in ("uniform", "gaussian") else input_file(text)
