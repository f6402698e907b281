"""BatchPlant against independent single-channel operators; coupling, noise, bad inputs."""

import numpy as np
import pytest

from remnant import _sim

A_MAX = 400.0


def random_weights(n, rng):
    W = np.tril(rng.random((n, n)))
    return W / W.sum()


def make_plant(channels=48, n=20, seed=0, **kw):
    rng = np.random.default_rng(seed)
    tables = [random_weights(n, rng) for _ in range(3)]
    index = rng.integers(0, 3, channels)
    gain = rng.uniform(0.8, 1.2, channels)
    offset = rng.uniform(-0.05, 0.05, channels)
    plant = _sim.BatchPlant(channels=channels, weights=tables, table_index=index, gain=gain, offset=offset,
                            a_max=A_MAX, **kw)
    return plant, tables, index, gain, offset


def test_batch_equals_independent_operators():
    plant, tables, index, gain, offset = make_plant()
    C = plant.channels
    ops = [_sim.BrutePreisach(tables[index[c]], A_MAX) for c in range(C)]
    rng = np.random.default_rng(1)
    for _ in range(60):
        chans = rng.choice(C, rng.integers(1, C), replace=False)
        volts = rng.uniform(-1.1 * A_MAX, 1.1 * A_MAX, len(chans))
        plant.apply(chans, volts)
        for c, v in zip(chans, volts):
            ops[c].apply(v)
        expected = np.array([gain[c] * ops[c].output + offset[c] for c in range(C)])
        np.testing.assert_allclose(plant.outputs(), expected, rtol=0, atol=1e-13)
        np.testing.assert_allclose(plant.measure(np.arange(C)), expected, rtol=0, atol=1e-13)  # no noise
    voltages = plant.voltages()
    assert voltages[chans[0]] == volts[0]


def test_random_interfaces_are_per_channel_and_seeded():
    plant, *_ = make_plant()
    plant.set_random_interfaces(5, 6)
    stacks = [plant.channel_operator(c).stack.tolist() for c in range(plant.channels)]
    assert len({str(s) for s in stacks}) > plant.channels // 2
    again, *_ = make_plant()
    again.set_random_interfaces(5, 6)
    assert [again.channel_operator(c).stack.tolist() for c in range(again.channels)] == stacks
    np.testing.assert_array_equal(again.outputs(), plant.outputs())
    # the copies evolve exactly like their channels
    ops = [plant.channel_operator(c) for c in range(plant.channels)]
    plant.apply(np.arange(plant.channels), np.full(plant.channels, 123.0))
    np.testing.assert_allclose(plant.outputs(), [op.apply(123.0) for op in ops], atol=1e-14)
    for c in (0, 7):
        assert plant.remnant(c, 250.0, -1) == pytest.approx(ops[c].remnant(250.0, -1))


def test_shared_table_at_paper_resolution():
    C = 1024
    rng = np.random.default_rng(3)
    gain = rng.uniform(0.9, 1.1, C)
    plant = _sim.BatchPlant(channels=C, weights=_sim.weights_uniform(1000), gain=gain, a_max=A_MAX)
    plant.set_random_interfaces(1, 8)
    plant.apply(np.arange(C), np.full(C, -A_MAX))
    plant.apply(np.arange(C), np.zeros(C))
    # after the reset and 0 V the relays of the triangle alpha < 0 are up: 500*501/2 of N
    up = (500 * 501 / 2) / (1000 * 1001 / 2)
    np.testing.assert_allclose(plant.outputs(), gain * (2 * up - 1), rtol=1e-13)
    op = _sim.FastPreisach(_sim.weights_uniform(1000), A_MAX)
    op.apply(-A_MAX)
    op.apply(0.0)
    np.testing.assert_allclose(plant.outputs(), gain * op.output, atol=1e-14)


def test_coupling_reaches_the_four_neighbours_only():
    W = random_weights(16, np.random.default_rng(4))
    c = 0.2
    plant = _sim.BatchPlant(channels=12, weights=W, a_max=A_MAX, coupling=c, rows=3, cols=4)
    before = plant.outputs()
    centre = 1 * 4 + 1  # row 1, column 1
    plant.apply([centre], [300.0])
    after = plant.outputs()
    single = _sim.FastPreisach(W, A_MAX)
    neighbours = [centre - 4, centre + 4, centre - 1, centre + 1]
    assert after[centre] == pytest.approx(single.copy().apply(300.0))
    for nb in neighbours:
        assert after[nb] == pytest.approx(single.copy().apply(c * 300.0))
        assert after[nb] > before[nb]
    others = [k for k in range(12) if k not in neighbours + [centre]]
    np.testing.assert_array_equal(after[others], before[others])
    # simultaneous segments: the effective inputs add up
    plant.apply([centre, centre + 1], [0.0, 100.0])
    ref = single.copy()
    ref.apply(300.0)
    assert plant.outputs()[centre] == pytest.approx(ref.apply(0.0 + c * 100.0))
    np.testing.assert_array_equal(plant.voltages()[[centre, centre + 1]], [0.0, 100.0])


def test_without_coupling_neighbours_do_not_move():
    W = random_weights(16, np.random.default_rng(4))
    plant = _sim.BatchPlant(channels=12, weights=W, a_max=A_MAX, rows=3, cols=4)
    plant.apply([5], [300.0])
    out = plant.outputs()
    assert np.all(out[np.arange(12) != 5] == out[0])


def test_noise_is_reproducible_with_the_seed():
    kw = dict(channels=64, weights=_sim.weights_uniform(10), a_max=A_MAX, noise_sigma=0.01)
    a, b, c = (_sim.BatchPlant(seed=s, **kw) for s in (7, 7, 8))
    ch = np.arange(64)
    ya, yb, yc = a.measure(ch), b.measure(ch), c.measure(ch)
    np.testing.assert_array_equal(ya, yb)
    assert not np.array_equal(ya, yc)
    np.testing.assert_array_equal(a.measure(ch), b.measure(ch))
    samples = np.concatenate([a.measure(ch) for _ in range(100)]) - a.outputs()[0]
    assert abs(samples.mean()) < 0.002 and samples.std() == pytest.approx(0.01, rel=0.1)
    np.testing.assert_array_equal(a.outputs(), np.full(64, -1.0))  # the truth has no noise


def test_bad_inputs_raise_value_error_and_change_nothing():
    plant, *_ = make_plant(channels=8)
    plant.apply([0, 1], [10.0, 20.0])
    state = (plant.outputs(), plant.voltages())
    for chans, volts, match in [([0, 8], [1.0, 2.0], "out of range"), ([-1], [1.0], "out of range"),
                                ([0, 1], [1.0], "voltages"), ([2, 3], [1.0, np.nan], "not finite"),
                                ([2, 2], [1.0, 5.0], "twice")]:
        with pytest.raises(ValueError, match=match):
            plant.apply(chans, volts)
    np.testing.assert_array_equal(plant.outputs(), state[0])
    np.testing.assert_array_equal(plant.voltages(), state[1])
    with pytest.raises(ValueError, match="out of range"):
        plant.measure([9])
    with pytest.raises(ValueError, match="out of range"):
        plant.remnant(8, 10.0, -1)
    W = _sim.weights_uniform(5)
    for kw, match in [(dict(rows=2, cols=3), "rows x cols"), (dict(table_index=[0, 1, 0, 0]), "table_index"),
                      (dict(gain=[1.0]), "gain"), (dict(noise_sigma=-1.0), "noise_sigma")]:
        with pytest.raises(ValueError, match=match):
            _sim.BatchPlant(channels=4, weights=W, a_max=1.0, **kw)
    with pytest.raises(ValueError, match="5 x 5"):
        _sim.BatchPlant(channels=4, weights=[W, _sim.weights_uniform(6)], a_max=1.0)
    with pytest.raises(ValueError, match="channels"):
        _sim.BatchPlant(channels=0, weights=W, a_max=1.0)
    with pytest.raises(ValueError, match="float arrays"):
        _sim.BatchPlant(channels=4, weights=[W, "not weights"], a_max=1.0)
    stacked = _sim.BatchPlant(channels=2, weights=np.stack([W, 2 * W]), table_index=[0, 1], a_max=1.0)
    np.testing.assert_allclose(stacked.outputs(), [-1.0, -2.0])


# ---------------------------------------------------------------- time-true drive (schedule)
def reference_timed(W, rows, cols, c, segments, horizon_us):
    """Brute force on a 1 us grid: each channel's voltage from its own ramp queue (a ramp starts at
    max(receive time, end of the channel's previous ramp)), u_i = v_i + c * sum of 4 neighbours
    applied at every grid time to independent brute-force operators. Every ramp start / end falls
    on the grid (integer us), so the grid holds every extremum of u_i. Returns the outputs at the
    end and the measured values {segment index: output at the end of its ramp}."""
    C = rows * cols
    ramps = [[] for _ in range(C)]
    last_end = [0] * C
    last_v = [0.0] * C
    measured_at = {}
    for k, (ch, volts, slew_v_per_us, t_us, meas) in enumerate(segments):
        t0 = max(t_us, last_end[ch])
        dur = abs(volts - last_v[ch]) / slew_v_per_us
        assert dur == int(dur), "test ramps must last whole microseconds"
        t1 = t0 + int(dur)
        ramps[ch].append((t0, t1, last_v[ch], volts))
        last_end[ch], last_v[ch] = t1, volts
        if meas:
            measured_at[k] = (ch, t1)

    def v(ch, t):
        out = 0.0
        for t0, t1, v0, v1 in ramps[ch]:
            if t >= t1:
                out = v1
            elif t > t0:
                return v0 + (v1 - v0) * (t - t0) / (t1 - t0)
            else:
                return out
        return out

    def neighbours(ch):
        r, q = divmod(ch, cols)
        return [j for j, ok in ((ch - cols, r > 0), (ch + cols, r + 1 < rows), (ch - 1, q > 0),
                                (ch + 1, q + 1 < cols)) if ok]

    ops = [_sim.BrutePreisach(W, A_MAX) for _ in range(C)]
    nbs = [neighbours(ch) for ch in range(C)]
    by_time = {}
    for k, (ch, t1) in measured_at.items():
        by_time.setdefault(t1, []).append((k, ch))
    values = {}
    for t in range(horizon_us + 1):
        vt = [v(ch, t) for ch in range(C)]
        for ch in range(C):
            ops[ch].apply(vt[ch] + c * sum(vt[j] for j in nbs[ch]))
        for k, ch in by_time.get(t, []):
            values[k] = ops[ch].output
    return np.array([op.output for op in ops]), values


def overlapping_segments(rng, C, count):
    """Segments with different slews, overlapping in time, several per channel, voltages in
    steps of 10 V and slews in 10 V per 1, 2, 5 or 10 us so every ramp lasts whole microseconds."""
    segs, t = [], 0
    for _ in range(count):
        ch = int(rng.integers(0, C))
        volts = float(rng.integers(-40, 41) * 10)
        slew = float(rng.choice([10.0, 5.0, 2.0, 1.0]))  # V/us: 1e7 .. 1e6 V/s
        t += int(rng.integers(0, 60))
        segs.append((ch, volts, slew, t, bool(rng.random() < 0.4)))
    return segs


def run_timed(plant, segments):
    plant.apply(np.arange(plant.channels), np.zeros(plant.channels))  # 0 V applied, as the reference starts
    tickets = {}
    for k, (ch, volts, slew, t_us, meas) in enumerate(segments):
        _end, tk = plant.schedule([ch], [volts], [slew * 1e6], [int(meas)], t_us * 1e-6)
        if meas:
            tickets[k] = int(tk[0])
    plant.advance(plant.settled_time)
    return {k: float(plant.take([tk])[0]) for k, tk in tickets.items()}


@pytest.mark.parametrize("c,rows,cols,seed", [(0.0731, 3, 3, 1), (0.15, 2, 4, 2), (0.3, 3, 3, 3), (0.0, 3, 3, 4)])
def test_timed_coupling_equals_time_stepped_reference(c, rows, cols, seed):
    rng = np.random.default_rng(seed)
    W = random_weights(23, rng)  # thresholds at odd multiples of 800/46 V: no test voltage sits on one
    segments = overlapping_segments(rng, rows * cols, 60)
    plant = _sim.BatchPlant(channels=rows * cols, weights=W, a_max=A_MAX, coupling=c, rows=rows, cols=cols)
    measured = run_timed(plant, segments)
    horizon = int(round(plant.settled_time * 1e6)) + 1
    ref_out, ref_meas = reference_timed(W, rows, cols, c, segments, horizon)
    np.testing.assert_allclose(plant.outputs(), ref_out, rtol=0, atol=1e-12)
    assert measured.keys() == ref_meas.keys() and len(measured) > 5
    for k in measured:
        assert measured[k] == pytest.approx(ref_meas[k], abs=1e-12), f"segment {k}"
    assert not plant.pending


def test_timed_coupling_depends_on_the_overlap_not_on_batches():
    """Neighbour 1 pulses to +300 V and back while channel 0 sits at 100 V, or after channel 0
    went back to 0 V: the overlap changes channel 0's extremum (100 + c * 300 against c * 300).
    The reference agrees in both cases; the old batch rule would not see the difference."""
    W = random_weights(23, np.random.default_rng(5))
    c = 0.2
    outs = []
    for t1 in (20, 200):  # neighbour's pulse during / after channel 0's excursion
        segs = [(0, 100.0, 10.0, 0, False), (0, 0.0, 1.0, 100, True),  # up, then back at 100 us
                (1, 300.0, 10.0, t1, False), (1, 0.0, 10.0, t1, True)]
        plant = _sim.BatchPlant(channels=2, weights=W, a_max=A_MAX, coupling=c, rows=1, cols=2)
        measured = run_timed(plant, segs)
        ref_out, ref_meas = reference_timed(W, 1, 2, c, segs, int(plant.settled_time * 1e6) + 2)
        np.testing.assert_allclose(plant.outputs(), ref_out, atol=1e-12)
        assert measured[1] == pytest.approx(ref_meas[1], abs=1e-12)
        outs.append(plant.outputs()[0])
    assert outs[0] > outs[1]  # overlapping: channel 0 saw 100 + 60 V, not only 60 V


def test_timed_without_coupling_equals_end_values():
    plant, *_ = make_plant(channels=16)
    ref, *_ = make_plant(channels=16)
    rng = np.random.default_rng(6)
    t = 0.0
    for _ in range(40):
        ch = rng.choice(16, 5, replace=False)
        v = rng.uniform(-A_MAX, A_MAX, 5)
        end, _tk = plant.schedule(ch, v, np.full(5, 1e5), None, t)
        assert np.all(end > t)
        t += 1e-4
        ref.apply(ch, v)
    plant.advance(plant.settled_time)
    np.testing.assert_allclose(plant.outputs(), ref.outputs(), atol=1e-14)
    np.testing.assert_array_equal(plant.voltages(), ref.voltages())


def test_timed_bad_inputs_and_ticket_rules():
    plant, *_ = make_plant(channels=4, coupling=0.1, rows=2, cols=2)
    state = plant.outputs()
    for args, match in [(([0], [1.0], [0.0]), "slew"), (([0], [1.0], [-5.0]), "slew"),
                        (([0], [np.nan], [1e5]), "not finite"), (([4], [1.0], [1e5]), "out of range"),
                        (([0, 1], [1.0], [1e5, 1e5]), "voltages"), (([0], [1.0], [np.inf]), "slew")]:
        with pytest.raises(ValueError, match=match):
            plant.schedule(*args)
    with pytest.raises(ValueError, match="not finite"):
        plant.schedule([0], [1.0], [1e5], None, np.nan)
    assert not plant.pending
    end, tk = plant.schedule([0, 1], [200.0, 100.0], [1e5, 1e5], [1, 0], 1.0)
    assert tk[1] == -1 and end[0] == pytest.approx(1.0 + 200.0 / 1e5)
    with pytest.raises(ValueError, match="pending"):
        plant.apply([2], [5.0])
    with pytest.raises(ValueError, match="pending"):
        plant.measure([0])
    with pytest.raises(ValueError, match="no measurement"):
        plant.take(tk[:1])  # not reached yet
    plant.advance(end[0])
    assert plant.take(tk[:1])[0] == plant.outputs()[0] != state[0]
    with pytest.raises(ValueError, match="no measurement"):
        plant.take(tk[:1])  # taken once
    # a ramp scheduled in the past starts now
    end2, _ = plant.schedule([2], [50.0], [1e5], None, 0.0)
    assert end2[0] == pytest.approx(plant.now + 50.0 / 1e5)
