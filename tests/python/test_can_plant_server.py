"""The plant's protocol logic (PlantServer.handle) without a bus: segment batching, measurement
frames (Seq, node in ID, up to 15 per frame), checked with cantools decoding of the same DBC.
The plant here is a recording stand-in (y = last voltage / 1000); the real BatchPlant is used by
the e2e tests. Drive voltages travel as fractions of A_max; the plant applies them in volts of its
own A_max."""
import numpy as np
import pytest

import io

from remnant.can.bus import pack_fd
from remnant.can.codec import Protocol
from remnant.plant_node import PlantServer, records_to_arrays
from remnant.wire import AFRAC_SCALE, REMNANT_SCALE, REMNANT_SENSOR_LOST, VOLT_SCALE

A_MAX = 400.0  # the plant's A_max in these tests (V)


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


def drive_frame(node, seq, segs, slew=100, a_max=A_MAX):
    """A DriveSegments frame from (channel, measure, volts) segments, encoded by cantools: the
    voltage as the fraction of ``a_max`` the wire carries."""
    sig = P.slot_signals("DriveSegments",
                         [{"Channel": c, "Measure": m, "Voltage": v / a_max} for c, m, v in segs],
                         {"Seq": seq, "Slew": slew})
    return P.encode("DriveSegments", node, sig)


def server(n, nodes=(0,), a_max=A_MAX, **kw):
    rec = Recorder(n * len(nodes))
    return rec, PlantServer(rec, nodes=list(nodes), channels_per_node=n, a_max=a_max, proto=P, **kw)


def arrays(msgs):
    """(ids, data) of encoded messages, as the node loop hands them to handle()."""
    ids, _lens, data = records_to_arrays([pack_fd(m.arbitration_id, bytes(m.data)) for m in msgs])
    return ids, data


def run(server, msgs):
    return [(c, d) for c, d, _ramp in server.handle(*arrays(msgs))]


def decode_all(out):
    res = []
    for can_id, data in out:
        d = P.decode(can_id, data)
        assert d.name == "Measurements"
        res.append((d.node, d.signals["Seq"], P.slots_of("Measurements", d.signals)))
    return res


@pytest.mark.parametrize("nframes", [1, 3, 8])  # small (int path) and burst (numpy path)
def test_iteration_segments_and_answers(nframes):
    rec, srv = server(256, nodes=(0, 1))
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
            assert s["Remnant"] == pytest.approx(s["Channel"] / 2048 / 1000, abs=REMNANT_SCALE)
    # every channel saw its 4 segments in order, never twice in a batch
    seq_of = {}
    for b in rec.batches:
        for ch, v in b:
            seq_of.setdefault(ch, []).append(v)
    assert seq_of[256 + 0] == [-400.0, 0.0, 100.0, 0.0]  # node 1 -> global 256 + ch
    assert srv.stats.segments == 12 * nframes and srv.stats.measurements == 3 * nframes


def test_fifteen_measurements_per_frame_and_bad_channels():
    rec, srv = server(256)
    segs = [(c, 1, 10.0) for c in range(15)]
    out = decode_all(run(srv, [drive_frame(0, 7, segs), drive_frame(0, 8, [(300, 1, 1.0)]),
                               drive_frame(3, 9, [(1, 1, 1.0)])]))
    assert len(out) == 1 and len(out[0][2]) == 15
    assert srv.stats.segments_bad == 1  # channel 300 of a 256-channel node
    assert srv.stats.frames_bad == 1  # node 3 is not served


def test_sensor_lost_code():
    rec, srv = server(256, sensor_lost={5})
    out = run(srv, [drive_frame(0, 1, [(5, 1, 3.0), (6, 1, 3.0)])])
    d = P.decode(out[0][0], out[0][1], scaling=False)
    assert d.signals["Meas0_Remnant"] == REMNANT_SENSOR_LOST
    assert d.signals["Meas1_Remnant"] != REMNANT_SENSOR_LOST


def test_remnant_clipped_below_lost_code():
    rec, srv = server(4)
    rec.measure = lambda ch: np.full(len(ch), -5.0)
    out = run(srv, [drive_frame(0, 1, [(0, 1, 0.0)])])
    d = P.decode(out[0][0], out[0][1], scaling=False)
    assert d.signals["Meas0_Remnant"] == REMNANT_SENSOR_LOST + 1


@pytest.mark.parametrize("nframes", [1, 8])
def test_ramp_time_of_measured_segment(nframes):
    rec, srv = server(256)
    msgs = [drive_frame(0, k, [(k, 0, 250.0), (k, 1, 0.0)], slew=100) for k in range(nframes)]
    recs = [pack_fd(m.arbitration_id, bytes(m.data)) for m in msgs]
    out = srv.handle(*records_to_arrays(recs)[::2])
    assert len(out) == nframes
    for _cid, _data, ramp in out:
        assert ramp == pytest.approx(250.0 / 100 / 1000)  # 250 V at 100 V/ms = 2.5 ms


@pytest.mark.parametrize("nframes", [2, 6, 20])
def test_two_nodes_interleaved_same_local_channels(nframes):
    rec, srv = server(256, nodes=(0, 1))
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
        assert slots[0]["Remnant"] == pytest.approx((node + 1) / 1000, abs=REMNANT_SCALE)


# ------------------------------------------------------------------ voltages as fractions of A_max
@pytest.mark.parametrize("a_max", [200.0, 1200.0, 2000.0])
@pytest.mark.parametrize("nframes", [1, 8])  # int path and numpy path
def test_fractions_applied_in_volts_of_the_plant_a_max(a_max, nframes):
    rec, srv = server(16, a_max=a_max)
    fractions = [-1.0, -0.5, 0.25, 1.0]
    msgs = [drive_frame(0, k, [(k, 0, f * a_max) for f in fractions], a_max=a_max)
            for k in range(nframes)]
    run(srv, msgs)
    applied = {}
    for b in rec.batches:
        for ch, v in b:
            applied.setdefault(ch, []).append(v)
    for k in range(nframes):
        assert applied[k] == [f * a_max for f in fractions]
    # the raw wire value is the fraction x 2^19: the same as cantools' physical value x A_max
    raw = P.decode(msgs[0], scaling=False).signals["Seg1_Voltage"]
    assert raw == round(-0.5 / AFRAC_SCALE) and raw * AFRAC_SCALE * a_max == -0.5 * a_max


@pytest.mark.parametrize("nframes", [1, 8])
def test_voltages_beyond_a_max_are_clipped_and_counted(nframes):
    rec, srv = server(16)
    lay = P.fast("DriveSegments")
    over = round(1 / AFRAC_SCALE) + 1000  # fits the 21-bit field, beyond +-1 (A_max)
    recs = [pack_fd(P.frame_id("DriveSegments", 0),
                    lay.pack({"Count": 2, "Seq": k, "Slew": 100}, [(k, 0, over), (k, 1, -over)]))
            for k in range(nframes)]
    srv.handle(*records_to_arrays(recs)[::2])
    volts = [v for b in rec.batches for _ch, v in b]
    assert max(volts) == A_MAX and min(volts) == -A_MAX
    assert srv.stats.voltages_clipped == 2 * nframes


def heartbeat(node, a_max_v=None, a_max_raw=None):
    raw = a_max_raw if a_max_raw is not None else round(a_max_v / VOLT_SCALE)
    return P.fast("Heartbeat").pack({"ProtocolVersion": 2, "Channels": 16, "AMax": raw})


def test_heartbeat_a_max_mismatch_warns_once_per_node():
    out = io.StringIO()
    rec, srv = server(16, nodes=(0, 1), out=out)
    lsb = round(A_MAX / VOLT_SCALE)
    assert srv.check_heartbeat(0, heartbeat(0, a_max_raw=lsb + 1)) is None  # within 1 LSB
    assert srv.check_heartbeat(0, heartbeat(0, a_max_raw=lsb - 1)) is None
    msg = srv.check_heartbeat(1, heartbeat(1, 200.0))
    assert msg is not None and "node 1 has A_max 200 V, the plant 400 V" in msg
    assert srv.check_heartbeat(1, heartbeat(1, 200.0)) is None  # once
    assert srv.check_heartbeat(0, heartbeat(0, 1200.0)) is not None  # per node
    assert srv.check_heartbeat(5, heartbeat(5, 200.0)) is None  # a node the plant does not serve
    lines = out.getvalue().splitlines()
    assert len(lines) == 2 and all(ln.startswith("plant: warning: node") for ln in lines)


@pytest.mark.parametrize("a_max", ["0.5", "2000.5", "nan"])
def test_plant_a_max_outside_the_schema_limit_is_a_clear_error(a_max, capsys):
    from remnant.cli import main
    from remnant.wire import A_MAX_LIMIT_V

    assert main(["plant", "--a-max", a_max, "--bus", "nosuchcan9"]) == 2
    assert f"--a-max: {a_max} is not a finite number in [1, {A_MAX_LIMIT_V}]" in capsys.readouterr().err


# ------------------------------------------------------------------ segment limits (issue 10)
@pytest.mark.parametrize("nframes", [1, 8])  # int path and numpy path
def test_unsafe_segments_counted_and_limited(nframes):
    rec, srv = server(16, max_slew=1000.0)
    lay = P.fast("DriveSegments")
    over = round(1 / AFRAC_SCALE) + 10
    recs = []
    for k in range(nframes):
        recs.append(pack_fd(P.frame_id("DriveSegments", 0),  # safe
                            lay.pack({"Count": 2, "Seq": k, "Slew": 1000}, [(k, 0, 1000), (k, 1, 0)])))
        recs.append(pack_fd(P.frame_id("DriveSegments", 0),  # voltage beyond A_max + a bad channel
                            lay.pack({"Count": 3, "Seq": k, "Slew": 100}, [(k, 0, over), (20, 0, 5), (k, 1, 0)])))
        recs.append(pack_fd(P.frame_id("DriveSegments", 0),  # slew 0 and beyond the limit
                            lay.pack({"Count": 1, "Seq": k, "Slew": 0 if k % 2 else 5000}, [(k, 1, 1000)])))
    out = srv.handle(*records_to_arrays(recs)[::2])
    st = srv.stats
    assert st.unsafe_segments == 3 * nframes
    assert st.voltages_clipped == nframes and st.segments_bad == nframes and st.slews_clipped == nframes
    assert max(v for b in rec.batches for _c, v in b) <= A_MAX
    # the unsafe slews ramp at the limit: 1000 raw of 2^19 of 400 V at 1000 V/ms
    ramps = [r for _c, _d, r in out]
    assert ramps[-1] == pytest.approx(abs(1000 * AFRAC_SCALE * A_MAX) / 1000 / 1000)


def test_max_slew_must_be_positive():
    with pytest.raises(ValueError, match="max_slew"):
        server(4, max_slew=0.0)


# ------------------------------------------------------------------ the timed (coupled) plant
def real_plant(channels, coupling, rows, cols, noise=0.0):
    from remnant import _sim

    return _sim.BatchPlant(channels=channels, weights=_sim.weights_uniform(200), a_max=A_MAX,
                           coupling=coupling, rows=rows, cols=cols, noise_sigma=noise)


def timed_server(coupling=0.1, channels=16, rows=4, cols=4, **kw):
    plant = real_plant(channels, coupling, rows, cols)
    return plant, PlantServer(plant, nodes=[0], channels_per_node=channels, a_max=A_MAX, proto=P,
                              timed=True, **kw)


def test_timed_answers_after_the_ramp_with_the_plant_at_that_time():
    from remnant import _sim

    plant, srv = timed_server()
    out = srv.handle(*arrays([drive_frame(0, 3, [(5, 0, -400.0), (5, 0, 0.0), (5, 0, 200.0), (5, 1, 0.0)])]),
                     t=10.0)
    assert len(out) == 1
    can_id, pending, ramp = out[0]
    assert ramp == pytest.approx((400 + 400 + 200 + 200) / 100 / 1000)  # the 4 ramps in sequence
    assert plant.pending  # nothing measured before its time
    d = P.decode(can_id, srv.answer(pending))
    assert d.signals["Seq"] == 3 and not plant.pending
    slot = P.slots_of("Measurements", d.signals)[0]
    ref = _sim.FastPreisach(_sim.weights_uniform(200), A_MAX)
    for v in (-400.0, 0.0, 200.0, 0.0):
        ref.apply(v)
    assert slot["Channel"] == 5 and slot["Remnant"] == pytest.approx(ref.output, abs=REMNANT_SCALE)
    # the neighbours saw c x the drive: their truth moved, the far channel's did not
    truth = srv.truth()[0]
    assert truth[4] != truth[0] and truth[15] == truth[0]


def test_timed_overlap_of_frames_counts():
    """Channel 5 pulses to 300 V; its neighbour 6 pulses to 300 V at the same time (u_5 peaks at
    300 + c 300) or once 5 is back at 0 V (a minor loop 0 -> c 300 -> 0 that wiping-out erases):
    the truth of channel 5 differs. Batches of frames would not tell the two apart."""
    truths = []
    for gap in (0.0, 1.0):
        plant, srv = timed_server(coupling=0.2)
        srv.handle(*arrays([drive_frame(0, 1, [(5, 0, 300.0), (5, 1, 0.0)])]), t=0.0)
        srv.handle(*arrays([drive_frame(0, 2, [(6, 0, 300.0), (6, 1, 0.0)])]), t=gap)
        truths.append(srv.truth(settled=True)[0][5])
    assert truths[0] > truths[1]


def test_park_ramps_a_node_to_zero_volts():
    plant, srv = timed_server()
    srv.handle(*arrays([drive_frame(0, 1, [(c, 0, 200.0) for c in range(4)])]), t=0.0)
    assert srv.park(0, 100.0, t=1.0) == 4 and srv.park(0, 100.0, t=1.0) == 0
    srv.truth(settled=True)
    np.testing.assert_array_equal(plant.voltages()[:4], 0.0)
    assert srv.stats.watchdog_channels == 4


def test_watchdog_trips_once_per_silence_and_only_for_heard_nodes():
    from remnant.plant_watchdog import Watchdog

    wd = Watchdog([0, 1], 0.5)
    assert wd.silent(100.0) == []  # nobody heard yet
    wd.heard(0, 1.0)
    wd.heard(7, 1.0)  # not served
    assert wd.next_check(1.0) == pytest.approx(1.5)
    assert wd.silent(1.4) == []
    assert [n for n, _ in wd.silent(1.6)] == [0] and wd.silent(2.0) == [] and wd.trips == 1
    wd.heard(0, 3.0)
    assert [n for n, _ in wd.silent(3.5)] == [0] and wd.trips == 2
    assert not Watchdog([0], 0.0).enabled and Watchdog([0], 0.0).silent(1e9) == []


def test_truth_csv_round_trip_and_atomic(tmp_path):
    from remnant.plant_truth import read_truth_csv, write_truth_csv

    path = tmp_path / "truth.csv"
    truth = np.array([[0.1, -0.25, 1e-9], [0.5, 0.0, -1.0]])
    write_truth_csv(str(tmp_path / "new" / "dir" / "t.csv"), [0], truth[:1])  # directories created
    assert read_truth_csv(str(tmp_path / "new" / "dir" / "t.csv"))[(0, 1)] == -0.25
    (tmp_path / "new" / "dir" / "t.csv").unlink()
    write_truth_csv(str(path), [2, 5], truth)
    back = read_truth_csv(str(path))
    assert back[(5, 2)] == -1.0 and back[(2, 1)] == -0.25 and len(back) == 6
    assert sorted(p.name for p in tmp_path.iterdir()) == ["new", "truth.csv"]  # no temporary left
    path.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="not a plant truth file"):
        read_truth_csv(str(path))
    path.write_text("node,channel,true_remnant\n0,x,0.1\n")
    with pytest.raises(ValueError, match=":2: expected"):
        read_truth_csv(str(path))


@pytest.mark.parametrize("argv,msg", [
    (["--watchdog-ms", "-1"], "--watchdog-ms"), (["--watchdog-ms", "nan"], "--watchdog-ms"),
    (["--max-slew", "0"], "--max-slew"), (["--watchdog-slew", "1e9"], "--watchdog-slew"),
    (["--truth-out", "-"], "not stdout"), (["--lcm-url", "nope"], "not an LCM URL"),
])
def test_plant_bad_options_are_usage_errors(argv, msg, capsys):
    from remnant.cli import main

    assert main(["plant", "--bus", "nosuchcan9", *argv]) == 2
    err = capsys.readouterr().err
    assert msg in err and err.count("\n") == 1


def test_truth_publisher_sends_one_plant_truth_per_node():
    from remnant.plant_truth import TruthPublisher
    from remnant.telemetry.types import lcm_types

    sent = []
    pub = TruthPublisher(lambda channel, data: sent.append((channel, data)))
    pub([0, 3], np.array([[0.25, -0.5], [0.125, 1.0]]))
    assert [c for c, _ in sent] == ["REMNANT_TRUTH"] * 2 and pub.sent == 2
    m = lcm_types().plant_truth_t.decode(sent[1][1])
    assert m.node == 3 and m.n == 2 and list(m.channel) == [0, 1] and list(m.remnant) == [0.125, 1.0]
