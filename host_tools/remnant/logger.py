"""The bus logger: every frame on the bus to a python-can log file, nothing dropped unnoticed.

The writer is chosen by the file suffix (python-can's ``can.Logger``: ``.blf .asc .log``
(candump) ``.txt``, ``.gz`` of the text ones; `remnant log` refuses the formats that lose CAN FD
frames or flags); ``rotate_mb`` uses
``can.SizedRotatingLogger``. Frames are read with ``recvmsg`` straight from the socket python-can
opened (CAN FD, a large receive buffer) with two ancillary fields: the kernel receive timestamp
(SO_TIMESTAMPNS) and the socket's drop counter (SO_RXQ_OVFL: frames the kernel discarded
because this socket's receive queue was full). python-can's own ``recv`` does not ask for
SO_RXQ_OVFL, so the logger builds the :class:`can.Message` itself. The summary compares the
frames written with the kernel's drop counter and the interface's counters.

The bus going down and up (``ip link set vcan0 down``): the logger says so in one line each
way, keeps its file open and records the gap as two error frames, the one kind of event every
python-can writer keeps and reads back: the first when the interface went down, the second when
it is back, timestamped with the host's clock, so the gap is the span between the two. The
frames carry SocketCAN's error classes (``CAN_ERR_BUSOFF`` 0x040 at the start,
``CAN_ERR_RESTARTED`` 0x100 at the end, 8 data bytes of 0), which only .blf keeps (python-can's
.asc writes a bare ``ErrorFrame``, its candump .log a bus error); .asc and .blf also get a
comment line ("remnant log: bus vcan0 down (...)", "... back up after 1.0 s"). Then it records on.
"""
from __future__ import annotations

import select
import signal
import socket
import struct
import time
from dataclasses import dataclass, field
from pathlib import Path

from remnant.can.bus import (CAN_EFF_FLAG, CAN_ERR_FLAG, CAN_RTR_FLAG, CANFD_BRS, CANFD_ESI, CANFD_MTU,
                             SO_RXQ_OVFL, BusGap, interface_stats, is_bus_down, open_bus)

_TS = struct.Struct("@qq")  # struct timespec on 64-bit Linux
_U32 = struct.Struct("@I")
_ANC = socket.CMSG_SPACE(_TS.size) + socket.CMSG_SPACE(_U32.size)
_SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
CAN_ERR_BUSOFF = 0x040  # include/uapi/linux/can/error.h: the gap's start ...
CAN_ERR_RESTARTED = 0x100  # ... and its end


@dataclass
class LogStats:
    frames: int = 0
    fd_frames: int = 0
    error_frames: int = 0  # received and written (the gap markers are not counted here)
    bus_gaps: int = 0  # times the interface went down while logging
    bus_down_s: float = 0.0
    kernel_drops: int = 0  # SO_RXQ_OVFL (cumulative for this socket)
    drops_reachable: bool = False
    started: float = field(default_factory=time.monotonic)
    iface_before: dict = field(default_factory=dict)
    iface_after: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        d = {k: v for k, v in self.__dict__.items() if k != "started"}
        d["elapsed_s"] = time.monotonic() - self.started
        return d


def make_writer(path: str | Path, rotate_mb: float = 0.0):
    import can

    path = Path(path)
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    if rotate_mb and rotate_mb > 0:
        return can.SizedRotatingLogger(str(path), max_bytes=int(rotate_mb * 1024 * 1024))
    return can.Logger(str(path))


class BusLogger:
    def __init__(self, channel: str, path: str | Path, *, rotate_mb: float = 0.0,
                 rcvbuf: int = 32 << 20, can_filters=None) -> None:
        self.channel = channel
        self.path = Path(path)
        self.stats = LogStats()
        self.stop = False
        self.bus = open_bus(channel, can_filters=can_filters, rcvbuf=rcvbuf)
        self.sock: socket.socket = self.bus.socket
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, SO_RXQ_OVFL, 1)
            self.stats.drops_reachable = True
        except OSError:
            self.stats.drops_reachable = False
        self.stats.iface_before = interface_stats(channel)
        self.writer = make_writer(path, rotate_mb)
        self.gap = BusGap(channel, "remnant log")

    def install_signal_handlers(self) -> None:
        def handler(signum, frame):
            self.stop = True

        signal.signal(signal.SIGTERM, handler)
        signal.signal(signal.SIGINT, handler)

    def _message(self, cf: bytes, anc):
        import can

        ts = None
        for level, typ, data in anc:
            if level == socket.SOL_SOCKET and typ == _SO_TIMESTAMPNS:
                s, ns = _TS.unpack_from(data)
                ts = s + ns * 1e-9
            elif level == socket.SOL_SOCKET and typ == SO_RXQ_OVFL:
                self.stats.kernel_drops = _U32.unpack_from(data)[0]
        can_id, length, flags = struct.unpack_from("=IBB", cf)
        is_fd = len(cf) == CANFD_MTU
        eff = bool(can_id & CAN_EFF_FLAG)
        err = bool(can_id & CAN_ERR_FLAG)
        return can.Message(
            timestamp=ts if ts is not None else time.time(), channel=self.channel,
            arbitration_id=can_id & (0x1FFFFFFF if eff else 0x7FF), is_extended_id=eff,
            is_remote_frame=bool(can_id & CAN_RTR_FLAG), is_error_frame=err, is_fd=is_fd,
            bitrate_switch=bool(flags & CANFD_BRS) if is_fd else False,
            error_state_indicator=bool(flags & CANFD_ESI) if is_fd else False,
            dlc=length, data=cf[8:8 + length], is_rx=True)

    def run(self, duration: float = 0.0, count: int = 0, on_ready=None) -> dict:
        sock, st = self.sock, self.stats
        t_end = time.monotonic() + duration if duration > 0 else float("inf")
        if on_ready:
            on_ready()
        try:
            while not self.stop and (count <= 0 or st.frames < count):
                left = t_end - time.monotonic()
                if left <= 0:
                    break
                r, _, _ = select.select([sock], [], [], min(left, 0.1))
                if r:
                    try:
                        self._drain(count, limit=1024)
                    except OSError as exc:
                        if not is_bus_down(exc):
                            raise
                        self._bus_gap(exc, t_end)
            if self.stop:
                # Frames the kernel already queued were on the bus before the stop request:
                # log them too, so a stop never loses what was received.
                try:
                    self._drain(count)
                except OSError as exc:
                    if not is_bus_down(exc):
                        raise
        finally:
            self.close()
        return st.as_dict()

    def _bus_gap(self, exc: OSError, t_end: float) -> None:
        """The interface went down: the gap's start marker, wait for it (or the stop / the
        duration), the end marker."""
        self._mark(CAN_ERR_BUSOFF, f"bus {self.channel} down ({exc.strerror or exc})")
        before = self.gap.down_seconds
        back = self.gap.wait(exc.strerror or str(exc), t_end, lambda: self.stop, socks=(self.sock,))
        self.stats.bus_gaps = self.gap.gaps
        self.stats.bus_down_s = round(self.gap.down_seconds, 3)
        if back:
            self._mark(CAN_ERR_RESTARTED, f"bus {self.channel} back up after "
                                          f"{self.gap.down_seconds - before:.1f} s")

    def _mark(self, err_class: int, text: str) -> None:
        import can

        now = time.time()
        log_event = getattr(self.writer, "log_event", None)
        if log_event is not None:  # .asc, .blf: a comment line as well
            log_event(f"remnant log: {text}", now)
        self.writer(can.Message(timestamp=now, channel=self.channel, arbitration_id=err_class,
                                is_error_frame=True, dlc=8, data=bytes(8), is_rx=True))

    def _drain(self, count: int, limit: int = 0) -> None:
        """Write the queued frames without blocking: up to ``limit`` (0 = until the queue is
        empty) or until ``count`` frames in all."""
        recvmsg, writer, st = self.sock.recvmsg, self.writer, self.stats
        n = 0
        while limit <= 0 or n < limit:
            try:
                cf, anc, _flags, _addr = recvmsg(CANFD_MTU, _ANC, socket.MSG_DONTWAIT)
            except (BlockingIOError, InterruptedError):
                return
            msg = self._message(cf, anc)
            writer(msg)
            n += 1
            st.frames += 1
            st.fd_frames += msg.is_fd
            st.error_frames += msg.is_error_frame
            if 0 < count <= st.frames:
                return

    def close(self) -> None:
        if self.writer is not None:
            self.writer.stop()
            self.writer = None
            self.stats.iface_after = interface_stats(self.channel)
            self.bus.shutdown()
