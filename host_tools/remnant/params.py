"""Node and channel parameters by name, in physical units (the schema's :data:`remnant.wire.PARAMS`).

An operator writes a value with an optional unit: ``1e-3``, ``50V``, ``500 mV``, ``1.5ms`` (for a
parameter in us), ``bisect`` (an enum parameter). :func:`parse` turns it into the parameter's
unit, :func:`to_raw` into the raw wire value; both raise :class:`~remnant.cli.CliError` with one
line naming the parameter, its range and unit. :func:`help_table` is the list ``--help`` shows.
"""
from __future__ import annotations

import math
import re

from remnant import wire
from remnant._param import round_half_away
from remnant.cli import CliError

# units an operator may write instead of the parameter's own, with their factor to it
_SCALED = {
    "V": {"V": 1.0, "mV": 1e-3, "kV": 1e3},
    "us": {"us": 1.0, "µs": 1.0, "ms": 1e3, "s": 1e6},
}
_NUMBER = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


def names() -> list[str]:
    return list(wire.PARAMS)


def lookup(name: str) -> wire.Param:
    """The parameter ``name``; CliError listing the known names otherwise."""
    p = wire.PARAMS.get(name)
    if p is None:
        raise CliError(f"unknown parameter {name!r} (known: {', '.join(names())})")
    return p


def enum_of(p: wire.Param):
    return getattr(wire, p.enum) if p.enum else None


def units(p: wire.Param) -> dict[str, float]:
    """The units accepted for ``p`` and their factor to its unit."""
    if p.unit in _SCALED:
        return _SCALED[p.unit]
    return {p.unit: 1.0} if p.unit else {}


def number(p: wire.Param, raw: int) -> str:
    """The shortest decimal that is ``raw`` again in ``p``'s format (``1e-06`` for raw 1 of a
    remnant, not 9.53674e-07)."""
    if wire.FORMATS[p.format].frac_bits == 0:
        return str(raw)
    v = p.to_physical(raw)
    if v.is_integer():
        return str(int(v))
    for digits in range(1, 13):
        text = f"{v:.{digits}g}"
        if round_half_away(float(text) / p.scale) == raw:
            return text
    return repr(v)


def _unit(p: wire.Param) -> str:
    return f" {p.unit}" if p.unit and p.unit != "1" else ""


def range_text(p: wire.Param) -> str:
    """``[1e-06, 1] FS`` (and what bounds it at run time)."""
    text = f"[{number(p, p.min_raw)}, {number(p, p.max_raw)}]{_unit(p)}"
    if p.max_is:
        text += f", at most the node's {p.max_is}"
    return text


def parse(p: wire.Param, text: str) -> float:
    """The value ``text`` (number with an optional unit, or an enum name) in ``p``'s unit."""
    enum = enum_of(p)
    if enum is not None and text.strip().upper() in enum.__members__:
        return float(enum[text.strip().upper()])
    m = _NUMBER.match(text)
    if m is None:
        choice = f" or one of {', '.join(e.name.lower() for e in enum)}" if enum else ""
        raise CliError(f"{p.name}: {text!r} is not a number{choice}")
    value, unit = float(m.group(1)), m.group(2)
    if unit:
        accepted = units(p)
        if unit not in accepted:
            raise CliError(f"{p.name}: unit {unit!r} not accepted "
                           f"({', '.join(accepted) if accepted else 'no unit'})")
        value *= accepted[unit]
    return value


def to_raw(p: wire.Param, value: float) -> int:
    """The raw SET_PARAM value of ``value`` (``p``'s unit): writable, finite, whole where the
    format is an integer, inside the range."""
    if p.readonly:
        raise CliError(f"{p.name} is read-only (remnant get --param {p.name})")
    if not math.isfinite(value):
        raise CliError(f"{p.name} {value} outside {range_text(p)}")
    if wire.FORMATS[p.format].frac_bits == 0 and value != round(value):
        raise CliError(f"{p.name} {value:g}: a whole number of {p.unit or 'units'}, in {range_text(p)}")
    try:
        return p.to_raw(value)
    except ValueError:
        raise CliError(f"{p.name} {value:g} outside {range_text(p)}") from None


def show(p: wire.Param, raw: int) -> str:
    """``0.001 FS``, ``bisect``: a raw value for people."""
    enum = enum_of(p)
    if enum is not None and raw in enum._value2member_map_:
        return enum(raw).name.lower()
    return number(p, raw) + _unit(p)


def help_table() -> str:
    """Every parameter: name, scope, unit, range, default, what it is."""
    lines = ["parameters (NAME VALUE, VALUE in the unit shown or with a unit: 50V, 500mV, 2ms):"]
    for p in wire.PARAMS.values():
        enum = enum_of(p)
        rng = ("|".join(e.name.lower() for e in enum) if enum else range_text(p))
        ro = ", read-only" if p.readonly else ""
        lines.append(f"  {p.name:<12} {p.scope:<7} {rng}; default {show(p, p.default_raw)}{ro}")
        lines.append(f"  {'':<12} {p.doc}")
    return "\n".join(lines)
