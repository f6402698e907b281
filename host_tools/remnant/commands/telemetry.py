"""``remnant telemetry``: the CAN -> LCM bridge (see :mod:`remnant.telemetry.bridge`)."""
from __future__ import annotations

import os

from remnant.argtypes import float_in, interface_name, lcm_url
from remnant.telemetry.channels import DEFAULT_URL, ROUTE_FIX

NAME = "telemetry"
HELP = "publish what the CAN bus carries as LCM telemetry (channels, node health, run events)"
EPILOG = f"""\
LCM channels (types from protocol/schema.toml [telemetry], package remnant_lcm):
  REMNANT_CHANNEL  channel_telemetry_t  per channel and iteration (from DriveSegments +
                   Measurements) and per ChannelStatus: state, law, iteration,
                   amplitude_v A_k [V], voltage_v applied now [V], remnant y_k [FS],
                   error e_k = y_k - target [FS], target [FS], stop_reason, cause (Error code)
  REMNANT_HEALTH   node_health_t        per Heartbeat (100 ms): uptime [ms], channel counts,
                   frames dropped, bus_load [fraction 0..1, at --bitrate/--data-bitrate],
                   a_max_v [V]; -1 = counter not reported by the node
  REMNANT_EVENT    run_event_t          START / STOP / FAULT / CLEAR (channel -1 = node-wide)

Record with: lcm-logger --lcm-url='{DEFAULT_URL}' FILE
Replay with: lcm-logplayer --lcm-url='{DEFAULT_URL}' FILE
Decode with lcm-spy: CLASSPATH=$(remnant telemetry --types-jar) lcm-spy --lcm-url='{DEFAULT_URL}'
(the jar is built once from the schema with lcm-gen --java and javac; lcm-spy needs a display)
Multicast on one host needs a route on the loopback: {ROUTE_FIX}
Ctrl-C (or SIGTERM) stops the bridge.
"""


def add_arguments(p):
    from remnant.can.codec import add_ids_argument

    add_ids_argument(p)
    p.add_argument("--bus", type=interface_name, default=os.environ.get("REMNANT_BUS", "vcan0"),
                   help="CAN FD interface to listen to (default $REMNANT_BUS or vcan0)")
    p.add_argument("--lcm-url", type=lcm_url, default=os.environ.get("LCM_DEFAULT_URL", DEFAULT_URL),
                   help=f"LCM provider URL (default $LCM_DEFAULT_URL or {DEFAULT_URL}; "
                        "ttl=0: this host only)")
    p.add_argument("--bitrate", type=float_in(1e3, 1e6), default=1e6,
                   help="nominal (arbitration) bit rate for bus_load [bit/s] (default 1e6)")
    p.add_argument("--data-bitrate", type=float_in(1e3, 20e6), default=5e6,
                   help="CAN FD data-phase bit rate for bus_load [bit/s] (default 5e6)")
    p.add_argument("--types-jar", action="store_true",
                   help="build (once) the Java types jar for lcm-spy's CLASSPATH, print its path, exit")
    p.add_argument("--types-dir", action="store_true",
                   help="print the directory of the generated .lcm files and Python types, exit")
    p.add_argument("--duration", type=float_in(0.0, 1e9, lo_open=True), default=None,
                   help="stop after this many seconds [s] (default: run until Ctrl-C)")


def run(args):
    import signal
    import sys
    import time

    from remnant.can.bus import (CAN_EFF_FLAG, CAN_ERR_FLAG, CAN_FRAME, CANFD_BRS, CANFD_FRAME,
                                 CANFD_MTU, BusGap, is_bus_down, open_bus, recv_records)
    from remnant.cli import CliError
    from remnant.telemetry.bridge import Bridge
    from remnant.telemetry.busload import BusLoad
    from remnant.telemetry.publisher import Publisher, open_lcm

    from remnant.telemetry import types

    if args.types_jar or args.types_dir:
        print(types.types_jar() if args.types_jar else types.types_dir())
        return 0
    if args.data_bitrate < args.bitrate:
        raise CliError(f"--data-bitrate {args.data_bitrate:g} below --bitrate {args.bitrate:g}")
    lc = open_lcm(args.lcm_url)
    pub = Publisher(lc, args.lcm_url)
    load = BusLoad(args.bitrate, args.data_bitrate)
    from remnant.can.codec import protocol

    bridge = Bridge(pub, bus_load=load.take, proto=protocol(args.ids))
    bus = open_bus(args.bus, rcvbuf=4 << 20)

    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    frames = 0
    print(f"remnant telemetry ready: {args.bus} -> {args.lcm_url} "
          "(REMNANT_CHANNEL, REMNANT_HEALTH, REMNANT_EVENT)", flush=True)
    end = None if args.duration is None else time.monotonic() + args.duration

    def take(records) -> int:
        nonlocal frames
        for rec in records:
            if len(rec) == CANFD_MTU:
                can_id, n, flags, _, _, data = CANFD_FRAME.unpack(rec)
                fd, brs = True, bool(flags & CANFD_BRS)
            else:
                can_id, n, data = CAN_FRAME.unpack(rec)
                fd = brs = False
            if can_id & (CAN_ERR_FLAG | CAN_EFF_FLAG):
                continue
            frames += 1
            load.add(n, fd, brs)
            bridge.feed(can_id, data[:n])
        return len(records)

    try:
        try:
            gap = BusGap(args.bus, "remnant telemetry")
            while not stop and (end is None or time.monotonic() < end):
                try:
                    take(recv_records(bus.socket, 0.2))
                except OSError as exc:  # the bus went down: say so, wait for it, carry on
                    if not is_bus_down(exc):
                        raise
                    gap.wait(exc.strerror or str(exc), end or float("inf"), lambda: bool(stop),
                             socks=(bus.socket,))
        except KeyboardInterrupt:
            pass
        # frames received before the stop are still published (a loaded host lags behind)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            while take(recv_records(bus.socket, 0.0)):
                pass
        except OSError as exc:
            if not is_bus_down(exc):
                raise
    finally:
        bus.shutdown()
    print(f"remnant telemetry: {frames} frames, {pub.sent} LCM messages", file=sys.stderr)
    return 0
