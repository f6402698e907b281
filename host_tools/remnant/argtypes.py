"""argparse types of the ``remnant`` CLI: one per kind of value, so that every command checks its
options the same way and before it opens a bus or a file.

A bad value is a usage error (:class:`argparse.ArgumentTypeError`: one line, exit 2). A path the
system refuses (an input that is missing, an output that cannot be written) is a runtime
failure (:class:`~remnant.cli.CliFailure`, exit 1), found up front without creating anything.
"""
from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from remnant.cli import CliFailure


def _bounds(lo, hi, lo_open: bool = False, hi_open: bool = False) -> str:
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {lo:g}"
    if hi is not None:
        return f"{'<' if hi_open else '<='} {hi:g}"
    return "finite"


def int_in(lo: int | None = None, hi: int | None = None):
    """A whole number in ``[lo, hi]`` (either bound may be None)."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            what = f"in {lo}..{hi}" if lo is not None and hi is not None else _bounds(lo, hi)
            raise argparse.ArgumentTypeError(f"{v} is not {what}")
        return v

    parse.__name__ = "int"
    return parse


def float_in(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
             hi_open: bool = False):
    """A finite number in the range (``lo_open``/``hi_open``: the bound itself excluded)."""

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        bad = (not math.isfinite(v)
               or (lo is not None and (v < lo or (lo_open and v == lo)))
               or (hi is not None and (v > hi or (hi_open and v == hi))))
        if bad:
            raise argparse.ArgumentTypeError(f"{text} is not a finite number "
                                             f"{_bounds(lo, hi, lo_open, hi_open)}")
        return v

    parse.__name__ = "float"
    return parse


positive_int = int_in(1)
count = int_in(0)  # 0 = no limit
seconds = float_in(0.0, 1e9, lo_open=True)  # a timeout: more than 0, finite
duration = float_in(0.0, 1e9)  # 0 = never stop
finite = float_in()


def interface_name(text: str) -> str:
    """A network interface name as Linux allows it (IFNAMSIZ: 1..15 bytes, no '/' or space)."""
    if (not text or len(text.encode()) > 15 or "/" in text or text in (".", "..")
            or any(c.isspace() for c in text)):
        raise argparse.ArgumentTypeError(f"{text!r} is not a network interface name "
                                         "(1..15 characters, no '/' or space)")
    return text


def lcm_url(text: str) -> str:
    """An LCM provider URL, ``PROVIDER://ADDRESS[?options]`` (e.g. ``udpm://239.255.76.67:7667?ttl=0``)."""
    provider, sep, rest = text.partition("://")
    if not sep or not provider.isalpha() or any(c.isspace() for c in text):
        raise argparse.ArgumentTypeError(f"{text!r} is not an LCM URL (PROVIDER://ADDRESS, "
                                         "e.g. udpm://239.255.76.67:7667?ttl=0)")
    return text


def _writable_dir(d: Path, what: str) -> None:
    """``d`` exists (or can be created: its nearest existing ancestor is a writable directory)."""
    probe = d
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise CliFailure(f"cannot write {what}: {probe} is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise CliFailure(f"cannot write {what}: {probe} is not writable")


def output_file(text: str) -> str:
    """A file this command may create or overwrite (``-`` = stdout)."""
    if text == "-":
        return text
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty file name")
    p = Path(text)
    if p.is_dir():
        raise CliFailure(f"cannot write {text}: it is a directory")
    if p.exists() and not os.access(p, os.W_OK):
        raise CliFailure(f"cannot write {text}: permission denied")
    _writable_dir(p.parent if str(p.parent) else Path("."), text)
    return text


def output_dir(text: str) -> Path:
    """A directory this command may create and write into."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty directory name")
    p = Path(text)
    if p.exists() and not p.is_dir():
        raise CliFailure(f"cannot write into {text}: not a directory")
    _writable_dir(p, text)
    return p


def input_file(text: str) -> str:
    """A readable regular file."""
    p = Path(text)
    if not p.exists():
        raise CliFailure(f"{text}: no such file")
    if not p.is_file():
        raise CliFailure(f"{text}: not a regular file")
    if not os.access(p, os.R_OK):
        raise CliFailure(f"{text}: not readable")
    return text
