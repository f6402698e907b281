"""Tests of the runner itself (tests/e2e/vm/test_*.py): they run on the host, no CAN needed.

    .venv/bin/python -m pytest -q tests/e2e/vm

They boot their own VMs, so they are left out when the e2e suite runs inside one (VM_GUEST is
set there; UML does not nest), and the e2e suite's SocketCAN requirement does not apply.
"""

from __future__ import annotations

import os

import pytest

collect_ignore_glob = ["test_*.py"] if os.environ.get("VM_GUEST") else []


@pytest.fixture(scope="session", autouse=True)
def require_socketcan() -> None:
    """Overrides tests/e2e/conftest.py: the runner's tests need no SocketCAN on the host."""
