"""A frame relay between two CAN FD buses that drops, duplicates, reorders or corrupts a share of
the frames passing: the fault suite's faulty link between a node (on one bus) and the plant (on
the other).

    python -m remnant.relay --node-bus vcan0 --plant-bus vcan1 --drop 0.1 --summary-json r.json

Every frame of one bus is sent on the other (both ways; a socket never receives its own frames,
so nothing loops). Faults hit only the node <-> plant traffic, DriveSegments (node -> plant) and
Measurements (plant -> node), in the directions chosen by ``--faults-to`` (commands, acks, status
and heartbeats pass untouched, so the plant's watchdog and the host still see the node). Each
faulted frame gets one fault, drawn with the given shares (their sum <= 1):

* drop: not sent;
* duplicate: sent twice;
* reorder: held back and sent after the next frame of the same direction (or after 20 ms);
* corrupt: one random bit of the payload flipped (the CAN CRC would catch it on a real bus; this
  is a faulty gateway, the worst case for the receiver's decoder).

SIGUSR1 clears the faults (shares 0: the link is sound again, so recovery can be checked);
SIGTERM / Ctrl-C stops and prints the counters (and writes them with ``--summary-json``):
frames received and sent per direction, per fault and per message.
"""
from __future__ import annotations

import argparse
import json
import random
import select
import signal
import sys
import time
from collections import Counter

from remnant.argtypes import float_in, interface_name, output_file
from remnant.can.bus import (CAN_EFF_FLAG, CAN_ERR_FLAG, CANFD_MTU, BusGap, RawSender, is_bus_down,
                             open_bus, recv_records)
from remnant.can.codec import add_ids_argument
from remnant.cli import CliError, Parser, one_line
from remnant.wire import BASE_MASK

FAULTS = ("drop", "duplicate", "reorder", "corrupt")
HOLD_S = 0.02  # a reordered frame waits at most this long for a successor


class Link:
    """One direction: frames from ``src`` to ``dst``, faulted when ``faulty`` and the base is in
    ``bases``."""

    def __init__(self, name: str, src, dst: RawSender, bases: set[int], faulty: bool) -> None:
        self.name = name
        self.src = src
        self.dst = dst
        self.bases = bases
        self.faulty = faulty
        self.held: tuple[float, bytes] | None = None  # (since, record) of a reordered frame
        self.count = Counter()


class Relay:
    def __init__(self, node_bus: str, plant_bus: str, shares: dict[str, float], *, faults_to: str = "both",
                 seed: int = 1, ids: str | None = None, out=sys.stderr) -> None:
        from remnant.can.codec import protocol

        if sum(shares.values()) > 1.0 + 1e-12:
            raise CliError(f"the fault shares add up to {sum(shares.values()):g} (at most 1)")
        p = protocol(ids)
        self.shares = dict(shares)
        self.rng = random.Random(seed)
        self.out = out
        self.stop = False
        self.buses = [open_bus(node_bus, rcvbuf=8 << 20), open_bus(plant_bus, rcvbuf=8 << 20)]
        tx = [RawSender(b) for b in self.buses]
        drive, meas = p.base("DriveSegments"), p.base("Measurements")
        self.links = [Link("to_plant", self.buses[0].socket, tx[1], {drive}, faults_to in ("both", "plant")),
                      Link("to_node", self.buses[1].socket, tx[0], {meas}, faults_to in ("both", "node"))]
        self.gaps = [BusGap(node_bus, "remnant relay", out), BusGap(plant_bus, "remnant relay", out)]
        self.names = {p.base(n): n for n in ("DriveSegments", "Measurements")}

    def install_signal_handlers(self) -> None:
        def halt(signum, frame):
            self.stop = True

        def clear(signum, frame):
            self.shares = {k: 0.0 for k in self.shares}

        signal.signal(signal.SIGTERM, halt)
        signal.signal(signal.SIGINT, halt)
        signal.signal(signal.SIGUSR1, clear)

    def _fault(self) -> str | None:
        x = self.rng.random()
        for name in FAULTS:
            x -= self.shares.get(name, 0.0)
            if x < 0:
                return name
        return None

    def _send(self, link: Link, rec: bytes) -> None:
        link.dst.send_raw(rec)
        link.count["sent"] += 1

    def _pass(self, link: Link, rec: bytes) -> None:
        link.count["received"] += 1
        can_id = int.from_bytes(rec[:4], "little")
        base = can_id & BASE_MASK
        fault = None
        if not can_id & (CAN_ERR_FLAG | CAN_EFF_FLAG) and base in link.bases:
            link.count[self.names[base]] += 1
            if link.faulty:
                fault = self._fault()
        if fault is not None:
            link.count[fault] += 1
        if fault == "drop":
            pass
        elif fault == "duplicate":
            self._send(link, rec)
            self._send(link, rec)
        elif fault == "reorder" and link.held is None:
            link.held = (time.monotonic(), rec)
            return  # sent after the next frame
        elif fault == "corrupt" and len(rec) == CANFD_MTU and rec[4] > 0:
            bit = self.rng.randrange(rec[4] * 8)
            b = bytearray(rec)
            b[8 + bit // 8] ^= 1 << (bit % 8)
            self._send(link, bytes(b))
        else:
            self._send(link, rec)
        if link.held is not None and link.held[1] is not rec:
            self._send(link, link.held[1])
            link.held = None

    def run(self, on_ready=None) -> dict:
        socks = {link.src: link for link in self.links}
        if on_ready:
            on_ready()
        try:
            while not self.stop:
                r, _, _ = select.select(list(socks), [], [], HOLD_S / 2)
                for s in r:
                    link = socks[s]
                    try:
                        recs = recv_records(s, 0.0, max_frames=512)
                    except OSError as exc:
                        if not is_bus_down(exc):
                            raise
                        gap = self.gaps[self.links.index(link)]
                        gap.wait(exc.strerror or str(exc), stop=lambda: self.stop, socks=(s,))
                        continue
                    for rec in recs:
                        self._pass(link, rec)
                now = time.monotonic()
                for link in self.links:
                    if link.held is not None and now - link.held[0] > HOLD_S:
                        self._send(link, link.held[1])
                        link.held = None
        finally:
            for b in self.buses:
                b.shutdown()
        return self.summary()

    def summary(self) -> dict:
        return {link.name: dict(link.count) for link in self.links} | {"shares": self.shares}


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="python -m remnant.relay", description=__doc__.splitlines()[0])
    p.add_argument("--node-bus", type=interface_name, default="vcan0", help="the node's CAN FD interface (vcan0)")
    p.add_argument("--plant-bus", type=interface_name, default="vcan1", help="the plant's CAN FD interface (vcan1)")
    for name in FAULTS:
        p.add_argument(f"--{name}", type=float_in(0.0, 1.0), default=0.0, metavar="SHARE",
                       help=f"share of the node <-> plant frames to {name}, 0..1 (0)")
    p.add_argument("--faults-to", choices=("both", "plant", "node"), default="both",
                   help="which direction is faulted: DriveSegments to the plant, Measurements to the node, or both")
    p.add_argument("--seed", type=int, default=1, help="random seed of the faults (1)")
    add_ids_argument(p)
    p.add_argument("--summary-json", type=output_file, help="write the counters as JSON to this file at exit")
    return p


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        relay = Relay(args.node_bus, args.plant_bus, {f: getattr(args, f) for f in FAULTS},
                      faults_to=args.faults_to, seed=args.seed, ids=args.ids)
        relay.install_signal_handlers()
        summary = relay.run(on_ready=lambda: print(
            f"remnant relay ready: {args.node_bus} <-> {args.plant_bus}", flush=True))
    except CliError as exc:
        print(f"remnant: error: {one_line(exc)}", file=sys.stderr)
        return exc.exit_code
    except OSError as exc:
        print(f"remnant: error: {one_line(exc.strerror or exc)}", file=sys.stderr)
        return 1
    print(f"relay summary: {json.dumps(summary)}", flush=True)
    if args.summary_json:
        with open(args.summary_json, "w") as f:
            json.dump(summary, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
