"""The plant's protocol logic (PlantServer.handle) without a bus: segment batching, measurement
frames (Seq, node in ID, up to 15 per frame), checked with cantools decoding of the same DBC.
The plant here is a recording stand-in (y = last voltage / 1000); the real BatchPlant is used by
the e2e tests."""
import numpy as np
import pytest

from remnant.can.codec import Protocol
from remnant.plant_node import RAW_SENSOR_LOST, PlantServer, records_to_arrays
from remnant.can.bus import pack_fd


class Recorder:
    def __init__(self, n):
        self.v = np.zeros(n)
        self.batches = []

    def apply(self, ch, volts):
        ch = np.asarray(ch)
        assert len(set(ch.tolist())) == len(ch), "duplicate channel in one batch"
        self.batches.append(list(zip(ch.tolist(), np.asarray(volts).tolist())))
        self.v[ch] = volts

    def measure(self, ch):
        return self.v[np.asarray(ch)] / 1000.0


P = Protocol()


def drive_frame(node, seq, segs, slew=100):
    sig = P.slot_signals("DriveSegments",
                         [{"Channel": c, "Measure": m, "Voltage": v} for c, m, v in segs],
                         {"Seq": seq, "Slew": slew})
    return P.encode("DriveSegments", node, sig)


def run(server, msgs):
    recs = [pack_fd(m.arbitration_id, bytes(m.data)) for m in msgs]
    ids, lens, data = records_to_arrays(recs)
    return [(c, d) for c, d, _ramp in server.handle(ids, data)]


def decode_all(out):
    res = []
    for can_id, data in out:
        d = P.decode(can_id, data)
        assert d.name == "Measurements"
        res.append((d.node, d.signals["Seq"], P.slots_of("Measurements", d.signals)))
    return res


@pytest.mark.parametrize("nframes", [1, 3, 8])  # small (int path) and burst (numpy path)
def test_iteration_segments_and_answers(nframes):
    rec = Recorder(512)
    srv = PlantServer(rec, nodes=[0, 1], channels_per_node=256, proto=P)
    msgs = []
    for k in range(nframes):
        ch0 = 4 * k
        segs = []
        for c in range(ch0, ch0 + 3):  # reset, 0, pulse, 0+measure for 3 channels = 12 segs
            segs += [(c, 0, -400.0), (c, 0, 0.0), (c, 0, 100.0 + c), (c, 1, 0.0 + c / 2048)]
        msgs.append(drive_frame(1, 200 + k, segs))
    out = decode_all(run(srv, msgs))
    assert len(out) == nframes
    for k, (node, seq, slots) in enumerate(out):
        assert node == 1 and seq == (200 + k) & 0xFF
        assert [s["Channel"] for s in slots] == [4 * k + i for i in range(3)]
        for s in slots:
            assert s["Remnant"] == pytest.approx(s["Channel"] / 2048 / 1000, abs=2 ** -20)
    # every channel saw its 4 segments in order, never twice in a batch
    seq_of = {}
    for b in rec.batches:
        for ch, v in b:
            seq_of.setdefault(ch, []).append(v)
    assert seq_of[256 + 0] == [-400.0, 0.0, 100.0, 0.0]  # node 1 -> global 256 + ch
    assert srv.stats.segments == 12 * nframes and srv.stats.measurements == 3 * nframes


def test_fifteen_measurements_per_frame_and_bad_channels():
    rec = Recorder(256)
    srv = PlantServer(rec, nodes=[0], channels_per_node=256, proto=P)
    segs = [(c, 1, 10.0) for c in range(15)]
    out = decode_all(run(srv, [drive_frame(0, 7, segs), drive_frame(0, 8, [(300, 1, 1.0)]),
                               drive_frame(3, 9, [(1, 1, 1.0)])]))
    assert len(out) == 1 and len(out[0][2]) == 15
    assert srv.stats.segments_bad == 1  # channel 300 of a 256-channel node
    assert srv.stats.frames_bad == 1  # node 3 is not served


def test_sensor_lost_code():
    rec = Recorder(256)
    srv = PlantServer(rec, nodes=[0], channels_per_node=256, proto=P, sensor_lost={5})
    out = run(srv, [drive_frame(0, 1, [(5, 1, 3.0), (6, 1, 3.0)])])
    d = P.decode(out[0][0], out[0][1], scaling=False)
    assert d.signals["Meas0_Remnant"] == RAW_SENSOR_LOST
    assert d.signals["Meas1_Remnant"] != RAW_SENSOR_LOST


def test_remnant_clipped_below_lost_code():
    rec = Recorder(4)
    rec.measure = lambda ch: np.full(len(ch), -5.0)
    srv = PlantServer(rec, nodes=[0], channels_per_node=4, proto=P)
    out = run(srv, [drive_frame(0, 1, [(0, 1, 0.0)])])
    d = P.decode(out[0][0], out[0][1], scaling=False)
    assert d.signals["Meas0_Remnant"] == RAW_SENSOR_LOST + 1


@pytest.mark.parametrize("nframes", [1, 8])
def test_ramp_time_of_measured_segment(nframes):
    rec = Recorder(256)
    srv = PlantServer(rec, nodes=[0], channels_per_node=256, proto=P)
    msgs = [drive_frame(0, k, [(k, 0, 250.0), (k, 1, 0.0)], slew=100) for k in range(nframes)]
    recs = [pack_fd(m.arbitration_id, bytes(m.data)) for m in msgs]
    out = srv.handle(*records_to_arrays(recs)[::2])
    assert len(out) == nframes
    for _cid, _data, ramp in out:
        assert ramp == pytest.approx(250.0 / 100 / 1000)  # 250 V at 100 V/ms = 2.5 ms


@pytest.mark.parametrize("nframes", [2, 6, 20])
def test_two_nodes_interleaved_same_local_channels(nframes):
    rec = Recorder(512)
    srv = PlantServer(rec, nodes=[0, 1], channels_per_node=256, proto=P)
    msgs = []
    for k in range(nframes):
        node = k % 2
        c = k // 2
        msgs.append(drive_frame(node, k, [(c, 0, -400.0), (c, 0, 0.0), (c, 0, 100.0 * (node + 1)),
                                          (c, 1, 0.0 + node + 1)]))
    out = decode_all(run(srv, msgs))
    assert len(out) == nframes
    for k, (node, seq, slots) in enumerate(out):
        assert node == k % 2 and seq == k
        assert [s["Channel"] for s in slots] == [k // 2]
        assert slots[0]["Remnant"] == pytest.approx((node + 1) / 1000, abs=2 ** -20)
