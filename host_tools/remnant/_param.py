"""The class of the schema's parameters (:data:`remnant.wire.PARAMS` holds one per parameter).

Hand-written, so that ``protocol/gen.py`` emits only data; ``remnant.wire`` re-exports it as
``wire.Param``. :mod:`remnant.params` builds the operator's text (units, ranges) on top.
"""
from __future__ import annotations

import math
from dataclasses import dataclass


def round_half_away(q: float) -> int:
    """``q`` rounded half away from zero (the schema's and the firmware's rounding)."""
    return int(math.floor(abs(q) + 0.5)) * (1 if q >= 0 else -1)


@dataclass(frozen=True)
class Param:
    """A SET_PARAM / GET_PARAM parameter: raw = physical / scale (round half away from zero)."""

    id: int
    name: str
    scope: str  # "channel" | "node"
    format: str
    unit: str
    scale: float
    min_raw: int
    max_raw: int
    default_raw: int
    readonly: bool
    enum: str | None
    max_is: str | None  # a bound known only at run time (the node checks it too)
    doc: str

    def to_raw(self, physical: float) -> int:
        """The raw wire value; ValueError naming the range and unit when outside it."""
        x = float(physical)
        if not math.isfinite(x):
            raise ValueError(f"{self.name}: {physical!r} is not a finite number")
        raw = round_half_away(x / self.scale)
        if not self.min_raw <= raw <= self.max_raw:
            unit = f" {self.unit}" if self.unit else ""
            bound = f" (and at most the node's {self.max_is})" if self.max_is else ""
            raise ValueError(f"{self.name} = {physical:g}{unit} is outside "
                             f"[{self.min:g}, {self.max:g}]{unit}{bound}")
        return raw

    def to_physical(self, raw: int) -> float:
        return raw * self.scale

    @property
    def min(self) -> float:
        return self.to_physical(self.min_raw)

    @property
    def max(self) -> float:
        return self.to_physical(self.max_raw)

    @property
    def default(self) -> float:
        return self.to_physical(self.default_raw)
