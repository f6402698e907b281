"""Frame bit lengths against the kernel's include/linux/can/length.h table."""
import pytest

from remnant.can.bitlen import (can_bitstuffing_len, can_frame_bits, fd_padded_len, frame_bits_split,
                                frame_seconds)


@pytest.mark.parametrize("fd,eff,length,plain,worst", [
    (True, False, 64, 579, 712),
    (True, True, 64, 598, 736),
    (False, False, 8, 111, 135),
    (False, True, 8, 131, 160),
])
def test_kernel_table(fd, eff, length, plain, worst):
    assert can_frame_bits(length, fd=fd, eff=eff, stuffing=False) == plain
    assert can_frame_bits(length, fd=fd, eff=eff, stuffing=True) == worst


def test_bitstuffing_formula():
    assert can_bitstuffing_len(5) == 6
    assert can_bitstuffing_len(534) == 667
    assert can_bitstuffing_len(1) == 1


def test_fd_crc17_below_20_bytes():
    # 16 bytes: CRC17 field (28 bits); 20 bytes: CRC21 field (33 bits)
    assert can_frame_bits(16, fd=True, stuffing=False) == 22 + 128 + 28 + 9 + 3
    assert can_frame_bits(20, fd=True, stuffing=False) == 22 + 160 + 33 + 9 + 3


def test_fd_lengths_padded():
    assert fd_padded_len(9) == 12
    assert fd_padded_len(33) == 48
    assert can_frame_bits(9, fd=True) == can_frame_bits(12, fd=True)
    with pytest.raises(ValueError):
        fd_padded_len(65)


def test_split_adds_up_and_nominal_part():
    for n in (0, 8, 12, 16, 64):
        for stuffing in (False, True):
            fb = frame_bits_split(n, fd=True, brs=True, stuffing=stuffing)
            assert fb.total == can_frame_bits(n, fd=True, stuffing=stuffing)
    worst = frame_bits_split(64, fd=True, brs=True)
    assert (worst.nominal, worst.data) == (34, 678)
    best = frame_bits_split(64, fd=True, brs=True, stuffing=False)
    assert (best.nominal, best.data) == (30, 549)
    # no BRS: everything at the nominal rate
    assert frame_bits_split(64, fd=True, brs=False).data == 0


def test_seconds_at_1_5_mbit():
    assert frame_seconds(64, fd=True, brs=True, bitrate=1e6, data_bitrate=5e6) == pytest.approx(169.6e-6)
    assert frame_seconds(64, fd=True, brs=True, bitrate=1e6, data_bitrate=5e6,
                         stuffing=False) == pytest.approx(139.8e-6)
    assert frame_seconds(8, fd=False, brs=False, bitrate=1e6) == pytest.approx(135e-6)
    assert frame_seconds(64, fd=True, brs=False, bitrate=1e6, data_bitrate=5e6) == pytest.approx(712e-6)
