"""Opening LCM with one-line errors: a URL LCM refuses, or a host with no multicast route.

liblcm prints a page of advice to stderr when it cannot create a udpm instance; it is captured
and replaced by one line naming the fix (its output is passed on when creation succeeds).
"""
from __future__ import annotations

import os
import sys
import tempfile

from remnant.cli import CliError, CliFailure
from remnant.telemetry.channels import ROUTE_FIX


class LcmSendError(CliFailure):
    """LCM cannot send (typically: no multicast route)."""


def open_lcm(url: str):
    """An ``lcm.LCM`` on ``url``; a bad URL is a usage error, a failing transport a runtime one."""
    try:
        import lcm
    except ImportError:
        raise CliFailure("the Python lcm module is missing (pip install lcm)") from None
    if not url or "://" not in url:
        raise CliError(f"bad LCM URL {url!r} (expected e.g. udpm://239.255.76.67:7667?ttl=0)")
    with tempfile.TemporaryFile() as cap:
        sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(cap.fileno(), 2)
        try:
            lc = lcm.LCM(url)
        except (RuntimeError, OSError) as exc:
            lc, err = None, exc
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        cap.seek(0)
        said = cap.read().decode(errors="replace")
    if lc is None:
        why = "no multicast route" if "multicast route" in said else str(err)
        raise LcmSendError(f"cannot open LCM on {url}: {why} (fix: {ROUTE_FIX}, "
                           "with lo up and multicast on)")
    if said.strip():
        sys.stderr.write(said)
    return lc


class Publisher:
    """``publish(channel, data)`` on an LCM instance, turning send failures into one line."""

    def __init__(self, lc, url: str) -> None:
        self.lc = lc
        self.url = url
        self.sent = 0

    def __call__(self, channel: str, data: bytes) -> None:
        try:
            self.lc.publish(channel, data)
        except (OSError, RuntimeError) as exc:
            raise LcmSendError(f"LCM cannot send on {self.url}: {exc} "
                               f"(no multicast route? {ROUTE_FIX})") from None
        self.sent += 1
