"""Bus-time accounting and pacing arithmetic (fake clock, no sleeping)."""
import pytest

from remnant.can.pacing import BusClock, frames_per_second


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_back_to_back_frames_queue_up():
    clk = FakeClock()
    bus = BusClock(1e6, 5e6, clock=clk)
    d = bus.duration(64)
    assert d == pytest.approx(169.6e-6)
    end1 = bus.seen(64)
    end2 = bus.seen(64)
    assert end1 == pytest.approx(100.0 + d)
    assert end2 == pytest.approx(100.0 + 2 * d)
    # own frame waits behind both
    assert bus.reserve(64) == pytest.approx(100.0 + 3 * d)
    assert bus.backlog() == pytest.approx(3 * d)
    assert bus.frames == 3 and bus.bits == 3 * 712


def test_idle_gap_is_not_counted():
    clk = FakeClock()
    bus = BusClock(1e6, 5e6, clock=clk)
    bus.seen(64)
    clk.t += 1.0
    end = bus.seen(8)
    assert end == pytest.approx(101.0 + bus.duration(8))
    clk.t = 102.0
    assert bus.load_percent() == pytest.approx(100 * (bus.duration(64) + bus.duration(8)) / 2.0)


def test_seen_many_equals_repeated():
    a = BusClock(1e6, 5e6, clock=FakeClock())
    b = BusClock(1e6, 5e6, clock=FakeClock())
    for _ in range(10):
        a.seen(64)
    b.seen_many(10, 64)
    assert a.free_at == pytest.approx(b.free_at) and a.busy == pytest.approx(b.busy)
    assert a.bits == b.bits


def test_saturated_rates():
    assert frames_per_second(64) == pytest.approx(5896, abs=1)
    assert frames_per_second(64, data_bitrate=8e6) == pytest.approx(8421, abs=1)
    assert frames_per_second(8, fd=False, brs=False) == pytest.approx(7407, abs=1)


def test_full_mirror_iteration_budget():
    # architecture.md: 1024 channels, 4 segments + 1 measurement each: 273 + 69 frames of 64 B
    drive = -(-1024 * 4 // 15)
    meas = -(-1024 // 15)
    assert (drive, meas) == (274, 69)
    t = (drive + meas) * BusClock(1e6, 5e6).duration(64)
    assert t < 0.100


def test_unpaced_never_waits():
    bus = BusClock(0, 0, paced=False)
    bus.seen(64)
    assert bus.wait_until(bus.free_at + 10) == 0.0
