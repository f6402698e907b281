"""Shared fixtures for the end-to-end tests (tests/e2e).

These tests need real SocketCAN (vcan0, CAN FD). Run them through the runner, which provides
it on any Linux host (a User-Mode Linux VM when the host kernel has no CAN support):

    tests/e2e/vm/run .venv/bin/python -m pytest tests/e2e

Add further fixtures (e.g. one that starts the firmware node binary) below the
"SocketCAN" section; keep each in its own small function.
"""

from __future__ import annotations

import os

import pytest

from remnant.can.bus import socketcan_error

# --------------------------------------------------------------------------- SocketCAN

#: CAN interface the e2e tests use (created by tests/e2e/vm/run with mtu 72, txqueuelen 1000).
VCAN = os.environ.get("REMNANT_VCAN", "vcan0")

NO_SOCKETCAN = "no SocketCAN here: run through tests/e2e/vm/run"


@pytest.fixture(scope="session", autouse=True)
def require_socketcan() -> None:
    """Fail (never skip) every e2e test when the kernel has no SocketCAN."""
    why = socketcan_error()
    if why is not None:
        pytest.fail(f"{NO_SOCKETCAN} ({why})", pytrace=False)


@pytest.fixture(scope="session")
def vcan() -> str:
    """Name of the CAN FD interface to use (default vcan0)."""
    return VCAN
