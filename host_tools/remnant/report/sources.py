"""Inputs of a report: an lcm-logger file (fed as recorded) and CAN logs (python-can's
LogReader by suffix), whose frames go through the telemetry bridge so a bus whose telemetry
was not recorded gives the same messages."""
from __future__ import annotations

from remnant.cli import CliError, CliFailure
from remnant.telemetry.mirror import Mirror, read_log

CAN_SUFFIXES = (".asc", ".blf", ".log", ".txt", ".asc.gz", ".log.gz", ".txt.gz")


def can_log_file(text: str) -> str:
    """argparse type: an existing CAN log in a format python-can reads."""
    from remnant.argtypes import input_file

    if not text.lower().endswith(CAN_SUFFIXES):
        import argparse
        raise argparse.ArgumentTypeError(f"{text!r}: a CAN log ends in {', '.join(CAN_SUFFIXES)}")
    return input_file(text)


def read_can_log(path: str, mirror: Mirror) -> int:
    """Bridge every CAN FD frame of ``path`` into ``mirror`` (time = the frame's timestamp);
    returns the frames read."""
    import can

    from remnant.telemetry.bridge import Bridge

    now = [0.0]
    bridge = Bridge(mirror.feed, clock=lambda: now[0])
    n = 0
    try:
        for msg in can.LogReader(path):
            if msg.is_error_frame or msg.is_extended_id or msg.is_remote_frame:
                continue
            now[0] = msg.timestamp
            bridge.feed(msg.arbitration_id, bytes(msg.data))
            n += 1
    except (ValueError, OSError, EOFError, can.CanError) as exc:
        raise CliFailure(f"{path}: cannot read as a CAN log ({exc})") from None
    if n == 0:
        raise CliFailure(f"{path}: no CAN frames in it")
    return n


def load(lcm_log: str | None, can_logs: list[str], progress=None) -> tuple[Mirror, dict]:
    """A Mirror with history from the logs; the counts read from each."""
    if lcm_log is None and not can_logs:
        raise CliError("nothing to read: give an lcm-logger file or --can-log")
    m = Mirror(history=True)
    read = {}
    if lcm_log is not None:
        read[lcm_log] = read_log(lcm_log, m, progress=progress)
    for p in can_logs:
        read[p] = read_can_log(p, m)
    return m, read
