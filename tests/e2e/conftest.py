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

import helpers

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


# --------------------------------------------------------------------------- node processes


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    """A uniform model table blob for remnant-node (built once per test module)."""
    return helpers.build_table(tmp_path_factory.mktemp("table") / "table.bin")


@pytest.fixture
def procs():
    """Processes a test starts (append them): stopped in reverse order afterwards."""
    started = []
    yield started
    for p in reversed(started):
        p.stop()
