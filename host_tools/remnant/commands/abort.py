"""``remnant abort``: ABORT (ramp every selected channel to 0 V now), acked.

What it does per state: an iterating channel stops at once and its voltage ramps to 0 V (IDLE,
stop reason STOPPED); a HOLD channel is already at 0 V between pulses, so nothing moves: it stays
HOLD and keeps its remnant (ABORT removes voltage, not remnant; only a new reset, i.e. START,
changes it); IDLE and FAULT channels are ramped to 0 V if they are not there. The command prints
the count of each.
"""
from collections import Counter

from remnant.commands._operator import channel_view, node_command

NAME = "abort"
HELP = "abort: ramp the selected channels of a node to 0 V now (HOLD channels keep their remnant)"
EPILOG = __doc__.split("\n\n", 1)[1]


def abort(c, args, first: int, count: int) -> int:
    rows, _ = channel_view(c, args.node, first, count, extras=())
    ack = c.command(args.node, "ABORT", channel_first=first, channel_count=count)
    states = Counter(r["state"] for r in rows)
    held, idle, faulted = states.pop("HOLD", 0), states.pop("IDLE", 0), states.pop("FAULT", 0)
    parts = [f"{sum(states.values())} iterating: stopped, ramped to 0 V (IDLE)"]
    if held:
        parts.append(f"{held} HOLD: already at 0 V, unchanged (the remnant stays)")
    if idle or faulted:
        parts.append(f"{idle + faulted} IDLE/FAULT: at 0 V")
    print(f"node {args.node}: ABORT accepted ({ack.detail} channels): {'; '.join(parts)}")
    return 0


add_arguments, run = node_command(abort)
