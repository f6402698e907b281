"""Opening a SocketCAN bus (CAN FD) with clear errors, and a lean raw send/receive path.

python-can's ``Bus`` is used to open the socket (FD frames, kernel filters, timestamps); the hot
paths of the plant and the logger then use the socket directly (``recv`` of whole 72-byte
``struct canfd_frame`` records, ``send`` of packed records) because python-can spends ~70-110 us
of CPU per frame building :class:`can.Message` objects.

ENOBUFS (the interface's TX queue is full: txqueuelen too small or a burst) is retried with an
exponential back-off and counted; it is never silently dropped.

The interface going down (``ip link set vcan0 down``) makes a socket report ENETDOWN once; the
socket stays bound and receives again when the interface is back up. :class:`BusGap` turns that
into one line when it goes down, one when it is back, and a wait in between (bounded by the
caller's deadline and stop request), so the host tools carry on instead of dying.
"""
from __future__ import annotations

import errno

import select
import socket
import struct
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from remnant.cli import CliFailure
from remnant.wire import BASE_MASK

# struct canfd_frame { canid_t can_id; __u8 len; __u8 flags; __u8 __res0; __u8 __res1; __u8 data[64]; }
CANFD_FRAME = struct.Struct("=IBBBB64s")
CAN_FRAME = struct.Struct("=IB3x8s")
CANFD_MTU = 72
CAN_MTU = 16
CANFD_BRS = 0x01
CANFD_ESI = 0x02
CANFD_FDF = 0x04
CAN_EFF_FLAG = 0x80000000
CAN_RTR_FLAG = 0x40000000
CAN_ERR_FLAG = 0x20000000
CAN_SFF_MASK = 0x7FF
SO_RXQ_OVFL = 40  # include/uapi/asm-generic/socket.h


BUS_DOWN_ERRNOS = (errno.ENETDOWN,)


class BusOpenError(CliFailure):
    """The CAN interface cannot be opened (no SocketCAN, no such interface, not CAN FD)."""


def socketcan_error() -> str | None:
    """Why a raw AF_CAN socket cannot be created here, or None."""
    if not hasattr(socket, "AF_CAN"):
        return "this Python has no socket.AF_CAN"
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
    except OSError as exc:
        return f"{exc.strerror or exc}"
    return None


def check_interface(channel: str, *, fd: bool = True) -> None:
    """Raise :class:`BusOpenError` with a clear message unless ``channel`` is a usable CAN bus."""
    why = socketcan_error()
    if why is not None:
        raise BusOpenError(f"cannot open {channel}: this kernel has no SocketCAN ({why}); "
                           "run inside tests/e2e/vm/run")
    net = Path("/sys/class/net") / channel
    if not net.exists():
        raise BusOpenError(f"CAN interface {channel} does not exist "
                           f"(create it: ip link add dev {channel} type vcan && "
                           f"ip link set {channel} mtu 72 up)")
    try:
        if int((net / "type").read_text()) != 280:
            raise BusOpenError(f"{channel} is not a CAN interface")
        if fd and int((net / "mtu").read_text()) != CANFD_MTU:
            raise BusOpenError(f"{channel} is not in CAN FD mode (mtu must be 72: "
                               f"ip link set {channel} mtu 72)")
        if not int((net / "flags").read_text(), 16) & 0x1:
            raise BusOpenError(f"{channel} is down (ip link set {channel} up)")
    except OSError:  # sysfs not readable: let the bind tell
        pass


def interface_up(channel: str) -> bool:
    """IFF_UP of the interface (sysfs); False when it is gone or unreadable."""
    try:
        return bool(int((Path("/sys/class/net") / channel / "flags").read_text(), 16) & 0x1)
    except (OSError, ValueError):
        return False


def is_bus_down(exc: BaseException) -> bool:
    """True for the error a socket reports when its interface went down (an OSError, or
    python-can's CanOperationError carrying the errno)."""
    code = getattr(exc, "errno", None)
    if code is None:
        code = getattr(exc, "error_code", None)
    return code in BUS_DOWN_ERRNOS


class BusGap:
    """The bus going down and coming back for one tool: says so on ``out`` in one line each way
    (``{who}: bus vcan0 is down (...): waiting for it`` / ``... is back up after 1.0 s``), waits in
    between and counts the gaps."""

    def __init__(self, channel: str, who: str = "remnant", out=None) -> None:
        self.channel = channel
        self.who = who
        self.out = out
        self.gaps = 0
        self.down_seconds = 0.0  # of the gaps that ended
        self._since: float | None = None  # monotonic start of the open gap

    def say(self, text: str) -> None:
        print(f"{self.who}: {text}", file=self.out or sys.stderr, flush=True)

    @property
    def down(self) -> bool:
        """True from the bus going down until it was seen back up."""
        return self._since is not None

    def wait(self, why: str, deadline: float = float("inf"), stop=lambda: False,
             socks=()) -> bool:
        """The bus went down (``why``) or is still down: wait until it is up again, ``deadline``
        (monotonic) or ``stop()``. True when it is back; then the pending error of each of
        ``socks`` is cleared. A wait cut short leaves the gap open: the next call says when it
        is back."""
        now = time.monotonic()
        if self._since is None:
            self._since = now
            self.gaps += 1
            self.say(f"bus {self.channel} is down ({why}): waiting for it to come back up")
        while not interface_up(self.channel):
            if stop() or time.monotonic() >= deadline:
                return False
            time.sleep(0.05)
        for s in socks:
            s.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)  # the ENETDOWN not yet reported
        dt = time.monotonic() - self._since
        self.down_seconds += dt
        self._since = None
        self.say(f"bus {self.channel} is back up after {dt:.1f} s: carrying on")
        return True


def open_bus(channel: str, *, fd: bool = True, can_filters: list[dict] | None = None,
             receive_own_messages: bool = False, rcvbuf: int | None = None,
             sndbuf: int | None = None):
    """Open ``channel`` with python-can's socketcan interface (CAN FD by default).

    ``can_filters`` are kernel filters (``[{"can_id": .., "can_mask": ..}]``). ``rcvbuf``
    enlarges the socket's receive buffer (SO_RCVBUFFORCE when root, else SO_RCVBUF).
    """
    import can

    check_interface(channel, fd=fd)
    try:
        bus = can.Bus(interface="socketcan", channel=channel, fd=fd, can_filters=can_filters,
                      receive_own_messages=receive_own_messages)
    except (OSError, can.CanError) as exc:
        raise BusOpenError(f"cannot open CAN interface {channel}: {exc}") from exc
    sock = bus.socket
    if rcvbuf:
        _setbuf(sock, socket.SO_RCVBUF, 33, rcvbuf)  # SO_RCVBUFFORCE = 33
    if sndbuf:
        _setbuf(sock, socket.SO_SNDBUF, 32, sndbuf)  # SO_SNDBUFFORCE = 32
    return bus


def _setbuf(sock: socket.socket, opt: int, force_opt: int, size: int) -> None:
    try:
        sock.setsockopt(socket.SOL_SOCKET, force_opt, size)
    except OSError:
        sock.setsockopt(socket.SOL_SOCKET, opt, size)


def kernel_filters(base_ids: list[int], mask: int = BASE_MASK, nodes: list[int] | None = None) -> list[dict]:
    """Kernel filters for messages ``base + node``: one filter per base (any node) or one per
    (base, node) when ``nodes`` is given."""
    if nodes is None:
        return [{"can_id": b, "can_mask": mask, "extended": False} for b in base_ids]
    return [{"can_id": b + n, "can_mask": CAN_SFF_MASK, "extended": False}
            for b in base_ids for n in nodes]


def pack_fd(can_id: int, data: bytes, *, brs: bool = True, eff: bool = False) -> bytes:
    """A 72-byte ``struct canfd_frame`` (``data`` padded to a valid FD length by the caller)."""
    cid = (can_id | CAN_EFF_FLAG) if eff else can_id
    return CANFD_FRAME.pack(cid, len(data), CANFD_BRS if brs else 0, 0, 0, bytes(data))


@dataclass
class TxStats:
    frames: int = 0
    enobufs: int = 0  # ENOBUFS/EAGAIN answers that were retried
    retry_seconds: float = 0.0


class RawSender:
    """Send packed frames on a python-can socketcan bus's socket, retrying ENOBUFS."""

    def __init__(self, bus, *, max_wait: float = 2.0) -> None:
        self.sock: socket.socket = bus.socket
        self.max_wait = max_wait
        self.stats = TxStats()

    def send_raw(self, record: bytes) -> None:
        delay = 50e-6
        t0 = None
        while True:
            try:
                self.sock.send(record)
                self.stats.frames += 1
                return
            except OSError as exc:
                if exc.errno not in (errno.ENOBUFS, errno.EAGAIN):
                    raise
                self.stats.enobufs += 1
                now = time.monotonic()
                if t0 is None:
                    t0 = now
                elif now - t0 > self.max_wait:
                    raise OSError(exc.errno, f"TX queue full for {self.max_wait} s "
                                  f"({self.stats.enobufs} ENOBUFS retries)") from exc
                # wait for room (POLLOUT) or the back-off, whichever first
                select.select([], [self.sock], [], delay)
                time.sleep(delay)
                self.stats.retry_seconds += delay
                delay = min(delay * 2, 5e-3)

    def send(self, can_id: int, data: bytes, *, brs: bool = True) -> None:
        self.send_raw(pack_fd(can_id, data, brs=brs))


def send_message(bus, msg, stats: TxStats | None = None, *, max_wait: float = 2.0,
                 gap: BusGap | None = None, bus_wait: float = 10.0) -> None:
    """``bus.send(msg)`` with ENOBUFS retried (exponential back-off) and counted. With ``gap``,
    a bus that is down is waited for (up to ``bus_wait`` s, said in one line by ``gap``), then
    the frame is sent; still down after that: :class:`BusOpenError`."""
    import can

    delay = 50e-6
    t0 = time.monotonic()
    while True:
        try:
            bus.send(msg, timeout=max_wait)
            if stats is not None:
                stats.frames += 1
            return
        except can.CanOperationError as exc:
            if gap is not None and is_bus_down(exc):
                if not gap.wait(f"send: {exc}", time.monotonic() + bus_wait, socks=(bus.socket,)):
                    raise BusOpenError(f"bus {gap.channel} is down (no way to send for "
                                       f"{bus_wait:g} s)") from None
                t0 = time.monotonic()
                continue
            if getattr(exc, "error_code", None) not in (errno.ENOBUFS, errno.EAGAIN):
                raise
            if stats is not None:
                stats.enobufs += 1
                stats.retry_seconds += delay
            if time.monotonic() - t0 > max_wait:
                raise
            time.sleep(delay)
            delay = min(delay * 2, 5e-3)


def recv_records(sock: socket.socket, timeout: float | None, max_frames: int = 256) -> list[bytes]:
    """Wait up to ``timeout`` for frames, then drain without blocking: raw 72/16-byte records."""
    r, _, _ = select.select([sock], [], [], timeout)
    if not r:
        return []
    out = []
    recv = sock.recv
    flags = socket.MSG_DONTWAIT
    for _ in range(max_frames):
        try:
            out.append(recv(CANFD_MTU, flags))
        except BlockingIOError:
            break
        except InterruptedError:
            break
    return out


def interface_stats(channel: str) -> dict[str, int]:
    """The interface's counters from sysfs (rx_packets, rx_dropped, tx_dropped, ...)."""
    d = Path("/sys/class/net") / channel / "statistics"
    out = {}
    for name in ("rx_packets", "tx_packets", "rx_dropped", "tx_dropped", "rx_errors", "tx_errors"):
        try:
            out[name] = int((d / name).read_text())
        except OSError:
            pass
    return out


