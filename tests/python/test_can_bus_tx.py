"""ENOBUFS handling of the raw sender (a stand-in socket: the host has no CAN), frame packing,
and the plant built from weight files."""
import errno

import numpy as np
import pytest

from remnant.can.bus import CAN_SFF_MASK, CANFD_FRAME, RawSender, kernel_filters, pack_fd
from remnant.wire import BASE_MASK, Message

MEAS = int(Message.MEASUREMENTS)
DRIVE = int(Message.DRIVE_SEGMENTS)


class FlakySocket:
    def __init__(self, fail_times):
        self.fail = fail_times
        self.sent = []

    def send(self, rec):
        if self.fail > 0:
            self.fail -= 1
            raise OSError(errno.ENOBUFS, "No buffer space available")
        self.sent.append(rec)
        return len(rec)

    def fileno(self):  # for select(): an always-writable descriptor
        return 1


class Bus:
    def __init__(self, sock):
        self.socket = sock


def test_enobufs_is_retried_and_counted():
    s = FlakySocket(3)
    tx = RawSender(Bus(s))
    tx.send(MEAS, bytes(64))
    assert len(s.sent) == 1 and tx.stats.enobufs == 3 and tx.stats.frames == 1


def test_enobufs_gives_up_after_max_wait():
    s = FlakySocket(10 ** 9)
    tx = RawSender(Bus(s), max_wait=0.05)
    with pytest.raises(OSError, match="TX queue full"):
        tx.send(MEAS, bytes(64))
    assert tx.stats.enobufs > 1


def test_other_errors_are_not_retried():
    class Broken(FlakySocket):
        def send(self, rec):
            raise OSError(errno.ENETDOWN, "Network is down")

    with pytest.raises(OSError, match="Network is down"):
        RawSender(Bus(Broken(0))).send(MEAS, bytes(64))


def test_pack_fd_record():
    rec = pack_fd(MEAS + 3, bytes(range(64)))
    can_id, length, flags, _, _, data = CANFD_FRAME.unpack(rec)
    assert (can_id, length, flags, data) == (MEAS + 3, 64, 1, bytes(range(64)))
    assert len(rec) == 72


def test_kernel_filters():
    assert kernel_filters([DRIVE], nodes=[0, 2]) == [
        {"can_id": DRIVE, "can_mask": CAN_SFF_MASK, "extended": False},
        {"can_id": DRIVE + 2, "can_mask": CAN_SFF_MASK, "extended": False}]
    assert kernel_filters([DRIVE]) == [{"can_id": DRIVE, "can_mask": BASE_MASK, "extended": False}]


def test_plant_from_weight_files(tmp_path):
    pytest.importorskip("remnant._sim")
    from remnant import _sim
    from remnant.plant_node import PlantConfig, build_plant

    np.save(tmp_path / "w.npy", np.asarray(_sim.weights_uniform(50)))
    p = build_plant(PlantConfig(nodes=[0], channels_per_node=4, levels=100, gain_spread=0.0,
                                weights_files=[str(tmp_path / "w.npy")]))
    assert p.channels == 4 and p.n == 100
    assert p.remnant(0, 400.0) == pytest.approx(0.5, abs=0.02)
