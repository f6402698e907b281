"""Exact CAN / CAN FD frame lengths in bits, as the Linux kernel's ``include/linux/can/length.h``.

The kernel counts (intermission included, SOF to the end of the 3-bit intermission):

* Classic CAN: ``stuff(header + 8*len + CRC15 + CRC delimiter) + footer + intermission`` with
  header 19 (SFF) / 39 (EFF) bits, footer 9 (ACK slot, ACK delimiter, 7 EOF).
* CAN FD: ``stuff(header + 8*len) + CRC field + footer + intermission`` with header 22 (SFF) /
  41 (EFF); the CRC field has its own fixed stuffing: stuff count 4 + CRC17 (len <= 16) or CRC21,
  CRC delimiter 1 and 6 (CRC17) or 7 (CRC21) fixed stuff bits: 28 / 33 bits.
* Worst-case dynamic stuffing: ``n + (n - 1) // 4`` (one stuff bit after the first 5 equal bits,
  then one every 4).

Reference values (kernel table): FD SFF 64 B 579 / 712 bits (no / worst stuffing), FD EFF 64 B
598 / 736, classic SFF 8 B 111 / 135, classic EFF 8 B 131 / 160.

For time on the wire a CAN FD frame with BRS is split into the arbitration phase (nominal rate)
and the data phase (data rate). The switch happens in the BRS bit and back in the CRC delimiter;
here BRS and the CRC delimiter count as nominal-rate bits (the conservative choice):

* nominal: SOF .. BRS (17 bits SFF, 37 EFF) with their worst-case stuff bits, plus CRC delimiter,
  ACK slot, ACK delimiter, EOF and intermission (13 bits);
* data: ESI, DLC, data, their stuff bits, stuff count, CRC and fixed stuff bits.

FD SFF 64 B worst case: 34 nominal + 678 data bits = 169.6 us at 1/5 Mbit/s.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

CAN_FRAME_HEADER_SFF_BITS = 19
CAN_FRAME_HEADER_EFF_BITS = 39
CANFD_FRAME_HEADER_SFF_BITS = 22
CANFD_FRAME_HEADER_EFF_BITS = 41
CAN_FRAME_CRC_FIELD_BITS = 16  # CRC15 + CRC delimiter
CANFD_FRAME_CRC17_FIELD_BITS = 28  # stuff count 4 + CRC17 + delimiter 1 + 6 fixed stuff bits
CANFD_FRAME_CRC21_FIELD_BITS = 33  # stuff count 4 + CRC21 + delimiter 1 + 7 fixed stuff bits
CAN_FRAME_FOOTER_BITS = 9  # ACK slot, ACK delimiter, 7 EOF
CAN_INTERMISSION_BITS = 3

# Arbitration phase of a CAN FD frame up to and including BRS.
CANFD_ARB_SFF_BITS = 17  # SOF, 11 ID, RRS, IDE, FDF, res, BRS
CANFD_ARB_EFF_BITS = 37  # SOF, 11 ID, SRR, IDE, 18 ID, RRS, FDF, res, BRS
# CRC delimiter + footer + intermission: back at the nominal rate.
CANFD_TAIL_NOMINAL_BITS = 1 + CAN_FRAME_FOOTER_BITS + CAN_INTERMISSION_BITS

CANFD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)


def can_bitstuffing_len(n: int) -> int:
    """Worst-case length of ``n`` bits after bit stuffing (kernel ``can_bitstuffing_len``)."""
    return n + (n - 1) // 4 if n > 0 else 0


def fd_padded_len(length: int) -> int:
    """The CAN FD frame length that carries ``length`` bytes (the next valid DLC length)."""
    for n in CANFD_LENGTHS:
        if n >= length:
            return n
    raise ValueError(f"CAN FD frame cannot carry {length} bytes (max 64)")


def can_frame_bits(length: int, *, fd: bool, eff: bool = False, stuffing: bool = True,
                   intermission: bool = True) -> int:
    """Length in bits of a frame with ``length`` data bytes (kernel ``can_frame_bits``).

    For CAN FD ``length`` is rounded up to the next valid FD length (the frame on the wire).
    """
    if fd:
        length = fd_padded_len(length)
        dyn = (CANFD_FRAME_HEADER_EFF_BITS if eff else CANFD_FRAME_HEADER_SFF_BITS) + 8 * length
        crc = CANFD_FRAME_CRC17_FIELD_BITS if length <= 16 else CANFD_FRAME_CRC21_FIELD_BITS
        bits = (can_bitstuffing_len(dyn) if stuffing else dyn) + crc + CAN_FRAME_FOOTER_BITS
    else:
        if not 0 <= length <= 8:
            raise ValueError(f"classic CAN frame cannot carry {length} bytes (max 8)")
        dyn = (CAN_FRAME_HEADER_EFF_BITS if eff else CAN_FRAME_HEADER_SFF_BITS) + 8 * length \
            + CAN_FRAME_CRC_FIELD_BITS
        bits = (can_bitstuffing_len(dyn) if stuffing else dyn) + CAN_FRAME_FOOTER_BITS
    return bits + (CAN_INTERMISSION_BITS if intermission else 0)


@dataclass(frozen=True)
class FrameBits:
    """Bits of one frame split by bit rate: ``nominal`` at the arbitration rate, ``data`` at the
    data rate (0 unless CAN FD with BRS)."""

    nominal: int
    data: int

    @property
    def total(self) -> int:
        return self.nominal + self.data

    def seconds(self, bitrate: float, data_bitrate: float | None = None) -> float:
        """Time on the wire at the given rates (data phase at ``bitrate`` when no data rate)."""
        return self.nominal / bitrate + self.data / (data_bitrate or bitrate)


@lru_cache(maxsize=512)
def frame_bits_split(length: int, *, fd: bool, brs: bool, eff: bool = False,
                     stuffing: bool = True) -> FrameBits:
    """Bits of a frame split into nominal-rate and data-rate bits (see the module docstring).

    The total always equals :func:`can_frame_bits` (intermission included).
    """
    total = can_frame_bits(length, fd=fd, eff=eff, stuffing=stuffing)
    if not (fd and brs):
        return FrameBits(total, 0)
    arb = CANFD_ARB_EFF_BITS if eff else CANFD_ARB_SFF_BITS
    arb_stuffed = can_bitstuffing_len(arb) if stuffing else arb
    nominal = arb_stuffed + CANFD_TAIL_NOMINAL_BITS
    return FrameBits(nominal, total - nominal)


def frame_seconds(length: int, *, fd: bool, brs: bool, bitrate: float,
                  data_bitrate: float | None = None, eff: bool = False,
                  stuffing: bool = True) -> float:
    """Time on the wire of one frame (worst-case stuffing by default), intermission included."""
    return frame_bits_split(length, fd=fd, brs=brs, eff=eff, stuffing=stuffing).seconds(
        bitrate, data_bitrate)


def message_seconds(msg, bitrate: float, data_bitrate: float | None = None,
                    stuffing: bool = True) -> float:
    """Time on the wire of a :class:`can.Message` (worst-case stuffing by default)."""
    return frame_seconds(len(msg.data), fd=msg.is_fd, brs=msg.bitrate_switch, bitrate=bitrate,
                         data_bitrate=data_bitrate, eff=msg.is_extended_id, stuffing=stuffing)
