"""Opening LCM with one-line errors: a URL LCM refuses, or a host with no multicast route."""
from __future__ import annotations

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
    try:
        return lcm.LCM(url)
    except (RuntimeError, OSError) as exc:
        raise LcmSendError(f"cannot open LCM on {url}: {exc} "
                           f"(multicast on this host needs a route: {ROUTE_FIX})") from None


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
