"""Telemetry over LCM at mirror scale: 1024 channels' channel_telemetry_t, one message per
channel per iteration, published on REMNANT_CHANNEL; a subscriber in another process counts
what arrives (zero loss expected); prints the publish cost per message (encode + publish).

    .venv/bin/python bench/host/bench_telemetry.py [--channels 1024] [--iterations 50] [--period 0.02]
    .venv/bin/python bench/host/bench_telemetry.py --bridge   # frames -> Bridge -> LCM, the cost per channel
    tests/e2e/vm/run .venv/bin/python bench/host/bench_telemetry.py      # where lo needs the VM

Needs a multicast route (ip route add 224.0.0.0/4 dev lo) where no interface carries one.
``--period`` is the iteration period [s]: each iteration's 1024 messages go out as one burst,
then the publisher sleeps the rest of the period (0: back to back, the worst case).
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

URL = "udpm://239.255.76.67:7669?ttl=0&recv_buf_size=8388608"  # own port; 8 MiB: bursts of 1024


def subscriber(url: str, expected: int, idle: float) -> int:
    import lcm

    from remnant.telemetry.channels import CHANNEL_TELEMETRY
    from remnant.telemetry.types import lcm_types

    t = lcm_types()
    lc = lcm.LCM(url)
    got = 0
    last: dict[tuple[int, int], int] = {}
    gaps = 0

    def on(_c, data):
        nonlocal got, gaps
        m = t.channel_telemetry_t.decode(data)
        k = (m.node, m.channel)
        if last.get(k, 0) + 1 != m.iteration:
            gaps += 1
        last[k] = m.iteration
        got += 1

    lc.subscribe(CHANNEL_TELEMETRY, on).set_queue_capacity(1 << 20)  # default 30 drops bursts
    print("ready", flush=True)
    t_last = time.monotonic()
    while got < expected and time.monotonic() - t_last < idle:
        if lc.handle_timeout(100) > 0:
            t_last = time.monotonic()
    print(json.dumps({"received": got, "gaps": gaps, "channels": len(last)}), flush=True)
    return 0


def publisher(args) -> dict:
    import lcm

    from remnant.telemetry.channels import CHANNEL_TELEMETRY
    from remnant.telemetry.types import lcm_types

    t = lcm_types()
    lc = lcm.LCM(args.url)
    nodes = max(1, (args.channels + 255) // 256)
    m = t.channel_telemetry_t()
    encode_s = publish_s = 0.0
    sent = 0
    t_start = time.perf_counter()
    for it in range(1, args.iterations + 1):
        t_it = time.perf_counter()
        for g in range(args.channels):
            t0 = time.perf_counter()
            m.utime = int(time.time() * 1e6)
            m.node, m.channel = g // 256 % nodes, g % 256
            m.state, m.law, m.iteration = 4, 3, it
            m.amplitude_v, m.voltage_v = 120.0 + g * 0.01, 0.0
            m.remnant, m.target = 0.1 + 1e-6 * it, 0.1
            m.error = m.remnant - m.target
            m.stop_reason, m.cause = 0, 0
            data = m.encode()
            t1 = time.perf_counter()
            lc.publish(CHANNEL_TELEMETRY, data)
            t2 = time.perf_counter()
            encode_s += t1 - t0
            publish_s += t2 - t1
            sent += 1
        rest = args.period - (time.perf_counter() - t_it)
        if rest > 0:
            time.sleep(rest)
    wall = time.perf_counter() - t_start
    return {"sent": sent, "bytes_per_message": len(data), "wall_s": round(wall, 3),
            "messages_per_s": round(sent / wall), "encode_us": round(1e6 * encode_s / sent, 2),
            "publish_us": round(1e6 * publish_s / sent, 2),
            "cost_per_message_us": round(1e6 * (encode_s + publish_s) / sent, 2)}


def bridge_frames(channels: int, it: int):
    """One iteration's frames as a node + plant put them on the bus: per channel reset, 0,
    pulse, 0 + measure (15 segments per DriveSegments), then the Measurements (15 per frame)."""
    from remnant.can.codec import protocol

    p = protocol()
    drive, meas = p.fast("DriveSegments"), p.fast("Measurements")
    frames = []
    for node in range(max(1, (channels + 255) // 256)):
        chans = range(min(256, channels - 256 * node))
        segs = [(c, m, v) for c in chans for m, v in ((0, -524288), (0, 0), (0, 200000 + c), (1, 0))]
        for i in range(0, len(segs), 15):
            part = segs[i:i + 15]
            frames.append((p.frame_id("DriveSegments", node),
                           drive.pack({"Count": len(part), "Seq": it & 255, "Slew": 100}, part)))
        ms = [(c, 100000 + it) for c in chans]
        for i in range(0, len(ms), 15):
            part = ms[i:i + 15]
            frames.append((p.frame_id("Measurements", node),
                           meas.pack({"Count": len(part), "Seq": it & 255}, part)))
    return frames


def bridge_run(args) -> dict:
    """The whole path: frames -> Bridge -> LCM; the cost is per channel and iteration."""
    import lcm

    from remnant.can.codec import protocol
    from remnant.telemetry.bridge import Bridge
    from remnant.wire import VOLT_SCALE

    lc = lcm.LCM(args.url)
    sent = [0]

    def publish(channel, data):
        lc.publish(channel, data)
        sent[0] += 1

    b = Bridge(publish)
    p = protocol()
    for node in range(max(1, (args.channels + 255) // 256)):
        hb = p.encode_data("Heartbeat", {"Channels": 256, "AMax": round(400 / VOLT_SCALE)}, scaling=False)
        b.feed(p.frame_id("Heartbeat", node), hb)
    sent[0] = 0  # count channel telemetry only (the subscriber listens to REMNANT_CHANNEL)
    frames = [bridge_frames(args.channels, it) for it in range(1, args.iterations + 1)]
    busy = 0.0
    t_start = time.perf_counter()
    for it_frames in frames:
        t_it = time.perf_counter()
        for can_id, data in it_frames:
            b.feed(can_id, data)
        busy += time.perf_counter() - t_it
        rest = args.period - (time.perf_counter() - t_it)
        if rest > 0:
            time.sleep(rest)
    wall = time.perf_counter() - t_start
    n = args.channels * args.iterations
    return {"source": "bridge", "sent": sent[0], "frames_per_iteration": len(frames[0]), "wall_s": round(wall, 3),
            "bridge_us_per_channel_iteration": round(1e6 * busy / n, 2),
            "bridge_ms_per_iteration": round(1e3 * busy / args.iterations, 2)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--channels", type=int, default=1024, help="channels (256 per node)")
    ap.add_argument("--iterations", type=int, default=50)
    ap.add_argument("--period", type=float, default=0.02, help="iteration period [s] (0: back to back)")
    ap.add_argument("--url", default=URL, help="LCM URL")
    ap.add_argument("--bridge", action="store_true",
                    help="publish through the CAN -> LCM bridge from synthetic drive + measurement frames")
    ap.add_argument("--subscribe", type=int, metavar="N", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.subscribe is not None:
        return subscriber(args.url, args.subscribe, idle=3.0)
    if args.channels < 1 or args.iterations < 1 or args.period < 0:
        ap.error("--channels and --iterations must be >= 1, --period >= 0")
    expected = args.channels * args.iterations
    sub = subprocess.Popen([sys.executable, __file__, "--url", args.url, "--subscribe", str(expected)],
                           stdout=subprocess.PIPE, text=True)
    try:
        if sub.stdout.readline().strip() != "ready":
            print("bench_telemetry: the subscriber did not start", file=sys.stderr)
            return 1
        res = bridge_run(args) if args.bridge else publisher(args)
        out, _ = sub.communicate(timeout=60)
    finally:
        if sub.poll() is None:
            sub.kill()
            sub.wait(5)
    res.update(json.loads(out.strip().splitlines()[-1]))
    res.update({"channels": args.channels, "iterations": args.iterations, "period_s": args.period,
                "lost": res["sent"] - res["received"]})
    print(json.dumps(res))
    return 0 if res["lost"] == 0 and res["gaps"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
