"""``remnant monitor``: the live dashboard over the LCM telemetry (see :mod:`remnant.monitor.view`)."""
from __future__ import annotations

import os

from remnant.argtypes import float_in, input_file, int_in, lcm_url, output_file
from remnant.monitor.grid import add_grid_option, add_layout_option
from remnant.telemetry.channels import ALL, DEFAULT_URL, ROUTE_FIX

NAME = "monitor"
HELP = "live terminal dashboard of the mirror from the LCM telemetry (or from an lcm-logger file)"
EPILOG = f"""\
Listens to {', '.join(ALL)} (published by `remnant telemetry`, one bridge per
bus; node numbers are unique across the buses, so several bridges merge into one view).
Panels: the state map per node over its actuator grid, convergence over time (median and
max |e_k| [FS] per second), the worst channels (A_k [V], y_k, target, e_k [FS], cause),
node health (uptime [s], counts, frames dropped, bus load [%], A_max [V]; - = not reported),
faults with their cause (enum Error) and the latest run events.

From a recording: `remnant monitor --log FILE` reads an lcm-logger file and prints the
dashboard at its end; or replay it live into a running monitor:
  lcm-logplayer --lcm-url='{DEFAULT_URL}' FILE
Multicast on one host needs a route on the loopback: {ROUTE_FIX}

Recording: lcm-logger drops messages when it gets no CPU during a burst (measured in the test
VM: 31 of 640 in bursts of 16, none lost by the kernel; see docs/telemetry.md); --record
subscribes with a queue of 10^6 messages and writes the same file format.
"""


def add_arguments(p):
    p.add_argument("--lcm-url", type=lcm_url, default=os.environ.get("LCM_DEFAULT_URL", DEFAULT_URL),
                   help=f"LCM provider URL to listen on (default $LCM_DEFAULT_URL or {DEFAULT_URL})")
    p.add_argument("--log", type=input_file, metavar="FILE",
                   help="read this lcm-logger file instead of listening; prints the dashboard at its end")
    p.add_argument("--once", action="store_true",
                   help="print one snapshot and exit (live: after --wait seconds of listening)")
    p.add_argument("--wait", type=float_in(0.0, 3600.0, lo_open=True), default=2.0,
                   help="how long --once listens before the snapshot [s] (default 2)")
    p.add_argument("--refresh", type=float_in(0.05, 60.0), default=0.5,
                   help="redraw period of the live dashboard [s] (default 0.5)")
    p.add_argument("--duration", type=float_in(0.0, 1e9, lo_open=True), default=None,
                   help="stop the live dashboard after this many seconds [s] (default: until Ctrl-C)")
    add_grid_option(p)
    add_layout_option(p)
    p.add_argument("--worst", type=int_in(1, 16384), default=10,
                   help="rows of the worst-channels table and the fault list, 1..16384 (16 nodes x 1024 "
                        "channels; default 10)")
    p.add_argument("--json", type=output_file, metavar="FILE",
                   help="also write the final snapshot as JSON to FILE ('-' = stdout)")
    p.add_argument("--record", type=output_file, metavar="FILE",
                   help="also write every message received to FILE, an LCM log (lcm-logplayer and "
                        "`remnant report` read it); lossless where lcm-logger drops: see below")
    p.add_argument("--width", type=int_in(40, 1000), default=None,
                   help="width of the printed snapshot [characters] (default: the terminal's, 120 in a pipe)")


def _console(width):
    import sys

    from rich.console import Console

    if width is None and not sys.stdout.isatty():
        width = 120
    return Console(width=width, highlight=False)


def run(args):
    import signal
    import sys
    import time

    from remnant.monitor.snapshot import snapshot, write_json
    from remnant.monitor.view import dashboard
    from remnant.telemetry.mirror import Mirror, read_log

    from remnant.cli import CliError

    from remnant.monitor.grid import layout_cells, read_layout

    m = Mirror()
    cells = layout_cells(read_layout(args.layout)) if args.layout else None
    console = _console(args.width)
    if args.log and args.record:
        raise CliError("--record records a live LCM source, not --log (the log is the record)")
    if args.log:
        read_log(args.log, m)
        console.print(dashboard(m, source=args.log, spec=args.grid, cells=cells, worst=args.worst, now_us=m.last_utime))
        if args.json:
            write_json(args.json, snapshot(m, source=args.log, worst=args.worst))
        return 0

    from remnant.telemetry.publisher import open_lcm

    lc = open_lcm(args.lcm_url)
    record = None
    if args.record:
        import lcm

        record = lcm.EventLog(args.record, "w", overwrite=True)

    def on_message(channel: str, data: bytes) -> None:
        if record is not None:
            record.write_event(int(time.time() * 1e6), channel, data)
        m.feed(channel, data)

    stopping = []

    def stop(*_):
        if not stopping:  # SIGTERM like Ctrl-C: the snapshot is still written
            stopping.append(1)
            raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    # one subscription, so messages are handled (and recorded) in arrival order; LCM drops
    # beyond a subscription's queue (default 30): a 2048-channel iteration bursts
    lc.subscribe("(" + "|".join(ALL) + ")", on_message).set_queue_capacity(1_000_000)
    print(f"remnant monitor listening on {args.lcm_url}", file=sys.stderr, flush=True)

    def pump(seconds: float) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            lc.handle_timeout(max(1, int(min(left, 0.05) * 1000)))

    def draw():
        return dashboard(m, source=args.lcm_url, spec=args.grid, cells=cells, worst=args.worst)

    try:
        if args.once:
            pump(args.wait)
            console.print(draw())
        else:
            from rich.live import Live

            end = None if args.duration is None else time.monotonic() + args.duration
            with Live(draw(), console=console, auto_refresh=False, screen=False) as live:
                while end is None or time.monotonic() < end:
                    pump(args.refresh if end is None else min(args.refresh, max(end - time.monotonic(), 0)))
                    live.update(draw(), refresh=True)
    except KeyboardInterrupt:
        stopping.append(1)
        # what was sent before the stop is in the socket: take it (0.2 s of silence ends it)
        while lc.handle_timeout(200) > 0:
            pass
    finally:
        if record is not None:
            record.close()
    if args.json:
        write_json(args.json, snapshot(m, source=args.lcm_url, worst=args.worst))
    return 0
