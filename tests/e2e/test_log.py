"""``remnant log`` over the real vcan: the file parses back with python-can and holds every frame
the bus carried, compared with a second, independent raw-socket reader."""
from __future__ import annotations

import errno
import os
import signal
import subprocess
import socket
import struct
import threading
import time

import can
import numpy as np
import pytest

import helpers as h

CANFD = struct.Struct("=IBBBB64s")


class RawReader(threading.Thread):
    """Independent reader: a plain AF_CAN raw socket with a big buffer, records (id, len, data)."""

    def __init__(self, ifname):
        super().__init__(daemon=True)
        self.s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
        self.s.setsockopt(socket.SOL_CAN_RAW, socket.CAN_RAW_FD_FRAMES, 1)
        self.s.setsockopt(socket.SOL_SOCKET, 33, 16 << 20)  # SO_RCVBUFFORCE
        self.s.setsockopt(socket.SOL_SOCKET, 40, 1)  # SO_RXQ_OVFL
        self.s.bind((ifname,))
        self.s.settimeout(0.2)
        self.frames = []
        self.stop = False

    def run(self):
        while not self.stop:
            try:
                rec = self.s.recv(72)
            except socket.timeout:
                continue
            except OSError as exc:  # the interface went down (test_bus_down_and_up): read on
                if exc.errno != errno.ENETDOWN:
                    raise
                continue
            can_id, length, flags, _, _, data = CANFD.unpack(rec.ljust(72, b"\0"))
            self.frames.append((can_id & 0x1FFFFFFF, length, bytes(data[:length]), bool(flags & 1)))
        self.s.close()


def stop_capture(lg, reader: RawReader) -> int | None:
    """Stop the logger ``lg``, then ``reader`` (so it sees every frame the logger could have
    seen); the logger's exit code."""
    rc = lg.stop()
    reader.stop = True
    reader.join(5)
    return rc


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".log"])
def test_log_holds_every_frame(vcan, tmp_path, suffix):
    out = tmp_path / f"run{suffix}"
    reader = RawReader(vcan)
    reader.start()
    lg = h.start_logger(vcan, out, tmp_path / "log.out")
    try:
        with h.start_plant(vcan, tmp_path / "plant.log", nodes=(0, 1), channels=128,
                           extra=["--unpaced"]):
            em = h.NodeEmulator(vcan, nodes=(0, 1), channels=128)
            try:
                for _ in range(3):
                    em.iteration({0: np.full(128, 200.0), 1: np.full(128, 300.0)})
            finally:
                em.close()
            # plus a burst of mixed traffic: classic frames, FD without BRS, extended IDs
            with can.Bus(interface="socketcan", channel=vcan, fd=True) as b:
                for i in range(3000):  # more than one 1024-frame drain burst
                    b.send(can.Message(arbitration_id=0x7A0 + i % 16, is_extended_id=False,
                                       data=i.to_bytes(2, "little") * 4))
                    b.send(can.Message(arbitration_id=0x1ABCDE00 + i, is_extended_id=True,
                                       is_fd=True, bitrate_switch=False, data=bytes([i % 256]) * 12))
        time.sleep(0.5)
    finally:
        rc = stop_capture(lg, reader)
    assert rc == 0, lg.new_output()
    assert "kernel drops 0" in lg.new_output()
    logged = [(m.arbitration_id, len(m.data), bytes(m.data), m.bitrate_switch) for m in can.LogReader(str(out))]
    seen = reader.frames
    assert len(seen) > 3 * (2 * 128 * 4 // 15) + 1000
    assert len(logged) == len(seen)
    assert logged == seen
    assert any(m[3] for m in logged) and not all(m[3] for m in logged)


def test_rotation(vcan, tmp_path):
    out = tmp_path / "rot.blf"
    lg = h.start_logger(vcan, out, tmp_path / "log.out", extra=["--rotate-mb", "0.05"])
    with can.Bus(interface="socketcan", channel=vcan, fd=True) as b:
        for i in range(3000):
            b.send(can.Message(arbitration_id=0x123, is_extended_id=False, is_fd=True,
                               bitrate_switch=True, data=i.to_bytes(4, "little") * 16))
            if i % 200 == 0:
                time.sleep(0.01)
    time.sleep(0.2)
    assert lg.stop() == 0
    files = sorted(tmp_path.glob("rot*.blf"))
    assert len(files) > 1
    total = sum(1 for f in files for _ in can.BLFReader(str(f)))
    assert total == 3000


def test_stop_writes_every_queued_frame(vcan, tmp_path):
    """Frames queued in the logger's socket when it is told to stop were on the bus: they are
    written too. The logger is frozen (SIGSTOP) while they arrive, then stopped."""
    out = tmp_path / "q.log"
    lg = h.start_logger(vcan, out, tmp_path / "log.out")
    os.kill(lg.pid, signal.SIGSTOP)
    try:
        with can.Bus(interface="socketcan", channel=vcan, fd=True) as b:
            for i in range(3000):  # more than one 1024-frame drain burst
                b.send(can.Message(arbitration_id=0x124, is_extended_id=False, is_fd=True,
                                   bitrate_switch=True, data=i.to_bytes(4, "little") * 16))
        os.kill(lg.pid, signal.SIGTERM)
    finally:
        os.kill(lg.pid, signal.SIGCONT)
    assert lg.p.wait(timeout=20) == 0, lg.new_output()
    frames = list(can.LogReader(str(out)))
    assert [int.from_bytes(m.data[:4], "little") for m in frames] == list(range(3000))


def test_unknown_suffix(tmp_path):
    import subprocess

    r = subprocess.run(h.remnant_cmd() + ["log", "-o", str(tmp_path / "x.bin")], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and "unknown log format" in r.stderr


def send_counting(vcan: str, n: int, first: int = 0, pause: float = 0.002) -> None:
    with can.Bus(interface="socketcan", channel=vcan, fd=True) as b:
        for i in range(first, first + n):
            b.send(can.Message(arbitration_id=0x125, is_extended_id=False, is_fd=True,
                               bitrate_switch=True, data=i.to_bytes(4, "little") * 2))
            time.sleep(pause)


@pytest.mark.parametrize("suffix", [".asc", ".log", ".blf"])
def test_bus_down_and_up(vcan, tmp_path, suffix):
    """The interface down for 1 s while logging: one line each way, no traceback, the gap in the
    file as a CAN_ERR_BUSOFF error frame then a CAN_ERR_RESTARTED one, and every frame before
    and after it (compared with an independent reader)."""
    from remnant.logger import CAN_ERR_BUSOFF, CAN_ERR_RESTARTED

    if os.geteuid() != 0:
        pytest.skip("needs root for ip link (the VM of tests/e2e/vm/run)")
    out = tmp_path / f"gap{suffix}"
    reader = RawReader(vcan)
    reader.start()
    lg = h.start_logger(vcan, out, tmp_path / "log.out")
    try:
        send_counting(vcan, 200)
        subprocess.run(["ip", "link", "set", vcan, "down"], check=True)
        time.sleep(1.0)
        subprocess.run(["ip", "link", "set", vcan, "up"], check=True)
        time.sleep(0.3)
        send_counting(vcan, 200, first=200)
        time.sleep(0.3)
        assert lg.alive(), lg.new_output()
    finally:
        rc = stop_capture(lg, reader)
    text = lg.new_output()
    assert rc == 0 and "Traceback" not in text, text
    assert f"remnant log: bus {vcan} is down" in text and f"bus {vcan} is back up after" in text, text
    assert "bus down 1 time(s)" in text, text
    msgs = list(can.LogReader(str(out)))
    errs = [(i, m.arbitration_id) for i, m in enumerate(msgs) if m.is_error_frame]
    assert len(errs) == 2, errs
    if suffix == ".asc":  # an ASC ErrorFrame has no class: the comment lines name the gap
        body = out.read_text()
        assert body.index(f"remnant log: bus {vcan} down") < body.index(f"remnant log: bus {vcan} back up")
    if suffix == ".blf":  # only BLF keeps the error class (candump .log and .asc write none)
        assert [e[1] for e in errs] == [CAN_ERR_BUSOFF, CAN_ERR_RESTARTED], errs
    counts = [int.from_bytes(m.data[:4], "little") for m in msgs if not m.is_error_frame]
    assert counts == list(range(400))  # nothing lost on either side of the gap
    assert errs[0][0] == 200 and errs[1][0] == 201  # the gap sits between frame 199 and 200
    assert [f[0] for f in reader.frames] == [0x125] * 400
    gap_s = msgs[errs[1][0]].timestamp - msgs[errs[0][0]].timestamp
    assert 0.8 < gap_s < 3.0, gap_s
