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
