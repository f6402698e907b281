"""Smoke tests of the SocketCAN environment the e2e tests run in (tests/e2e/vm/run).

They check what every other e2e test relies on: raw CAN FD sockets on vcan0, python-can's
socketcan interface with fd=True, and vcan0's configuration (mtu 72, txqueuelen 1000).
"""

from __future__ import annotations

import socket
import struct
import threading
import time
from pathlib import Path

import can

# struct canfd_frame { canid_t can_id; __u8 len; __u8 flags; __u8 __res0; __u8 __res1; __u8 data[64]; }
CANFD_FRAME = struct.Struct("=IBBBB64s")
CANFD_MTU = CANFD_FRAME.size  # 72
CANFD_BRS = 0x01  # bit rate switch (second bitrate for payload data)


def _raw_fd_socket(ifname: str) -> socket.socket:
    s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    s.setsockopt(socket.SOL_CAN_RAW, socket.CAN_RAW_FD_FRAMES, 1)
    s.bind((ifname,))
    return s


def test_raw_socket_fd_frame_with_brs_roundtrip(vcan: str) -> None:
    assert CANFD_MTU == 72
    tx = _raw_fd_socket(vcan)
    rx = _raw_fd_socket(vcan)
    try:
        payload = bytes(range(64))
        frame = CANFD_FRAME.pack(0x123, 64, CANFD_BRS, 0, 0, payload)
        assert tx.send(frame) == CANFD_MTU

        rx.settimeout(2.0)
        data = rx.recv(CANFD_MTU)
        assert len(data) == CANFD_MTU, "received a classic frame instead of a CAN FD frame"
        can_id, length, flags, _, _, body = CANFD_FRAME.unpack(data)
        assert can_id == 0x123
        assert length == 64
        assert flags & CANFD_BRS, f"BRS flag lost (flags=0x{flags:02x})"
        assert body == payload

        # CAN_RAW_RECV_OWN_MSGS defaults to 0: the sending socket must not see its own frame,
        # although (loopback=1) every other socket on the interface does.
        tx.settimeout(0.2)
        try:
            own = tx.recv(CANFD_MTU)
        except socket.timeout:
            own = None
        assert own is None, "sending socket received its own frame"
    finally:
        tx.close()
        rx.close()


def test_python_can_2000_fd_frames_in_order(vcan: str) -> None:
    count = 2000
    # The sender may run ahead of the receiver by at most WINDOW frames: enough to exercise
    # queueing, yet far below the receive socket's buffer (default rmem ~212 KB, roughly 250 FD
    # frames), so a missing frame means a real loss, not an undersized buffer or a sender that
    # got the GIL for a whole switch interval on a fast host.
    window = 100
    received = [0]  # frames taken by the receiver so far (written by the main thread only)
    errors: list[BaseException] = []

    with can.Bus(interface="socketcan", channel=vcan, fd=True) as rx, \
            can.Bus(interface="socketcan", channel=vcan, fd=True) as tx:

        def send_all() -> None:
            try:
                for i in range(count):
                    deadline = time.monotonic() + 10.0
                    while i - received[0] >= window:
                        if time.monotonic() > deadline:
                            raise TimeoutError(f"receiver stalled at {received[0]} of {count}")
                        time.sleep(0.0005)
                    data = i.to_bytes(4, "little") * 16
                    tx.send(
                        can.Message(arbitration_id=0x200 + (i % 0x100), is_extended_id=False,
                                    is_fd=True, bitrate_switch=True, data=data),
                        timeout=2.0,
                    )
            except BaseException as exc:  # reported by the main thread
                errors.append(exc)

        sender = threading.Thread(target=send_all, name="can-sender", daemon=True)
        t0 = time.monotonic()
        sender.start()
        for i in range(count):
            msg = rx.recv(timeout=5.0)
            assert not errors, f"sender failed: {errors[0]!r}"
            assert msg is not None, f"frame {i} of {count} never arrived (lost or sender stuck)"
            assert msg.is_fd and msg.bitrate_switch, f"frame {i}: is_fd={msg.is_fd} brs={msg.bitrate_switch}"
            assert msg.dlc == 64 and len(msg.data) == 64, f"frame {i}: {len(msg.data)} bytes"
            seq = int.from_bytes(msg.data[:4], "little")
            assert seq == i, f"frame {i}: got sequence {seq} (out of order or lost)"
            assert msg.data == bytes(msg.data[:4]) * 16
            assert msg.arbitration_id == 0x200 + (i % 0x100)
            received[0] = i + 1
        elapsed = time.monotonic() - t0
        sender.join(timeout=10.0)
        assert not sender.is_alive(), "sender thread did not finish"
        assert not errors, f"sender failed: {errors[0]!r}"
        assert rx.recv(timeout=0.2) is None, "more frames than were sent"
    print(f"{count} CAN FD frames in {elapsed:.2f} s")


def test_vcan_mtu_and_txqueuelen(vcan: str) -> None:
    net = Path("/sys/class/net") / vcan
    assert net.is_dir(), f"{vcan} does not exist"
    assert int((net / "type").read_text()) == 280, "not a CAN device (ARPHRD_CAN = 280)"
    assert int((net / "mtu").read_text()) == 72, "not in CAN FD mode (mtu must be 72)"
    assert int((net / "tx_queue_len").read_text()) == 1000
    assert int((net / "flags").read_text(), 16) & 0x1, f"{vcan} is not up"
