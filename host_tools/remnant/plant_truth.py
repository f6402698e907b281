"""The plant's truth: every served channel's true (noise-free) remnant, in FS.

As a file: CSV ``node,channel,true_remnant`` (one row per served channel, node and channel as
on the wire, the remnant in normalized full scale with 9 decimals), written atomically (a
temporary file in the same directory, then a rename: a reader never sees half a file), read
back by :func:`read_truth_csv`. On LCM: one ``plant_truth_t`` per node on channel
``REMNANT_TRUTH`` (utime in us, node, n, channel[n], remnant[n]).
"""
from __future__ import annotations

import csv
import os
import tempfile
import time

import numpy as np

HEADER = ("node", "channel", "true_remnant")


def write_truth_csv(path: str, nodes: list[int], truth: np.ndarray) -> None:
    """``truth`` is (len(nodes), channels per node) of true remnants (FS)."""
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)  # the option accepts a file in a directory still to create
    fd, tmp = tempfile.mkstemp(prefix=".truth-", suffix=".csv", dir=d)
    try:
        with os.fdopen(fd, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(HEADER)
            for node, row in zip(nodes, truth):
                for ch, y in enumerate(row.tolist()):
                    w.writerow((node, ch, f"{y:.9f}"))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def read_truth_csv(path: str) -> dict[tuple[int, int], float]:
    """{(node, channel): true remnant (FS)} of a file written by :func:`write_truth_csv`; a file
    that is not one raises ValueError naming the line."""
    out: dict[tuple[int, int], float] = {}
    with open(path, newline="") as f:
        r = csv.reader(f)
        head = next(r, None)
        if tuple(head or ()) != HEADER:
            raise ValueError(f"{path}: not a plant truth file (header {head!r}, expected {','.join(HEADER)})")
        for line, row in enumerate(r, start=2):
            try:
                node, ch, y = int(row[0]), int(row[1]), float(row[2])
            except (ValueError, IndexError):
                raise ValueError(f"{path}:{line}: expected node,channel,true_remnant, got {row!r}") from None
            out[(node, ch)] = y
    return out


class TruthPublisher:
    """``plant_truth_t`` per node on REMNANT_TRUTH through a telemetry publisher."""

    def __init__(self, publish) -> None:
        from remnant.telemetry.channels import PLANT_TRUTH
        from remnant.telemetry.types import lcm_types

        self.publish = publish
        self.channel = PLANT_TRUTH
        self.t = lcm_types()
        self.sent = 0

    def __call__(self, nodes: list[int], truth: np.ndarray) -> None:
        utime = int(time.time() * 1e6)
        for node, row in zip(nodes, truth):
            m = self.t.plant_truth_t()
            m.utime, m.node, m.n = utime, node, len(row)
            m.channel = list(range(len(row)))
            m.remnant = [float(y) for y in row]
            self.publish(self.channel, m.encode())
            self.sent += 1
