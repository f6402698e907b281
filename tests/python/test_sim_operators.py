"""FastPreisach against the brute-force relay grid, relay by relay, on random input sequences."""

import numpy as np
import pytest

from remnant import _sim

A_MAX = 400.0


def random_weights(n, rng):
    return np.tril(rng.random((n, n)))


def random_inputs(rng, grid_t, count):
    """Inputs that hit the edge cases: exact thresholds, +-a_max, beyond, and random values."""
    pool = np.concatenate([grid_t, [A_MAX, -A_MAX, 0.0, 2 * A_MAX, -2 * A_MAX]])
    u = rng.uniform(-1.1 * A_MAX, 1.1 * A_MAX, count)
    pick = rng.random(count) < 0.3
    u[pick] = rng.choice(pool, pick.sum())
    return u


def assert_same(fast, brute):
    np.testing.assert_array_equal(fast.relay_states(), brute.relay_states())
    assert fast.output == pytest.approx(brute.output, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("n, thresholds", [(n, t) for n in (1, 2, 3, 8, 17, 40) for t in ("centres", "nodes")
                                            if not (t == "nodes" and n < 2)])  # nodes need n >= 2
def test_fast_equals_brute_on_random_sequences(n, thresholds):
    rng = np.random.default_rng(1000 * n + len(thresholds))
    W = random_weights(n, rng)
    fast = _sim.FastPreisach(W, A_MAX, thresholds)
    brute = _sim.BrutePreisach(W, A_MAX, thresholds)
    assert_same(fast, brute)
    for u in random_inputs(rng, fast.threshold_values, 300):
        y_fast, y_brute = fast.apply(u), brute.apply(u)
        assert y_fast == pytest.approx(y_brute, rel=1e-12, abs=1e-12)
        assert_same(fast, brute)
    stack = fast.stack
    assert np.all(np.diff(stack[:, 0]) < 0) and np.all(np.diff(stack[:, 1]) > 0)
    assert np.all((stack[:, 1] >= 1) & (stack[:, 1] <= stack[:, 0]) & (stack[:, 0] <= n))


def test_fast_equals_brute_at_paper_resolution():
    n = 1000
    W = _sim.weights_uniform(n)
    rng = np.random.default_rng(7)
    fast = _sim.FastPreisach(W, A_MAX)
    brute = _sim.BrutePreisach(W, A_MAX)
    for u in random_inputs(rng, fast.threshold_values, 8):
        assert fast.apply(u) == pytest.approx(brute.apply(u), abs=1e-12)
        assert_same(fast, brute)


@pytest.mark.parametrize("thresholds", ["centres", "nodes"])
def test_interfaces_agree(thresholds):
    rng = np.random.default_rng(3)
    W = random_weights(12, rng)
    fast = _sim.FastPreisach(W, A_MAX, thresholds)
    brute = _sim.BrutePreisach(W, A_MAX, thresholds)
    fast.set_positive_saturation(), brute.set_positive_saturation()
    assert_same(fast, brute)
    assert fast.output == pytest.approx(W.sum())
    for seed in range(5):
        fast.set_random_interface(seed, 6), brute.set_random_interface(seed, 6)
        assert_same(fast, brute)
    corners = np.array([[12, 2], [9, 5], [7, 6]])
    fast.set_interface(corners), brute.set_interface(corners)
    assert_same(fast, brute)
    np.testing.assert_array_equal(fast.stack, corners)


def test_random_interface_is_seeded():
    W = _sim.weights_uniform(50)
    a, b = _sim.FastPreisach(W, A_MAX), _sim.FastPreisach(W, A_MAX)
    a.set_random_interface(11, 8), b.set_random_interface(11, 8)
    np.testing.assert_array_equal(a.stack, b.stack)
    b.set_random_interface(12, 8)
    assert not np.array_equal(a.stack, b.stack)
    assert len(a.stack) >= 4  # several extrema survive (the history is decreasing)


def test_rate_independence_monotone_ramp_equals_end_value():
    rng = np.random.default_rng(5)
    W = random_weights(30, rng)
    ramp, jump = _sim.FastPreisach(W, A_MAX), _sim.FastPreisach(W, A_MAX)
    ramp.set_random_interface(2, 7), jump.set_random_interface(2, 7)
    for start, end in [(0.0, 310.0), (310.0, -120.0), (-120.0, 45.0)]:
        ramp.apply_many(np.linspace(start, end, 97))
        jump.apply(end)
        np.testing.assert_array_equal(ramp.relay_states(), jump.relay_states())


@pytest.mark.parametrize("op_type", [_sim.FastPreisach, _sim.BrutePreisach])
def test_reset_wipes_memory_with_centres(op_type):
    W = random_weights(20, np.random.default_rng(8))
    a, b = op_type(W, A_MAX, "centres"), op_type(W, A_MAX, "centres")
    a.set_random_interface(1, 9)
    b.set_positive_saturation()
    b.apply_many([250.0, -30.0, 12.0])
    assert not np.array_equal(a.relay_states(), b.relay_states())
    a.apply(-A_MAX), b.apply(-A_MAX)
    np.testing.assert_array_equal(a.relay_states(), b.relay_states())
    assert np.all(a.relay_states()[np.tril_indices(20)] == -1)


@pytest.mark.parametrize("op_type", [_sim.FastPreisach, _sim.BrutePreisach])
def test_reset_keeps_beta_min_column_with_nodes(op_type):
    W = random_weights(20, np.random.default_rng(9))
    a, b = op_type(W, A_MAX, "nodes"), op_type(W, A_MAX, "nodes")
    a.set_negative_saturation()
    b.set_positive_saturation()
    a.apply(-A_MAX), b.apply(-A_MAX)
    assert not np.array_equal(a.relay_states(), b.relay_states())
    # exactly the relays with beta = t_0 = -a_max (column 0) survive
    np.testing.assert_array_equal(b.relay_states()[:, 0], np.ones(20))
    np.testing.assert_array_equal(b.relay_states()[:, 1:], a.relay_states()[:, 1:])


def test_copy_is_independent():
    W = _sim.weights_uniform(10)
    a = _sim.FastPreisach(W, 1.0)
    b = a.copy()
    a.apply(0.7)
    assert b.output == pytest.approx(-1.0)
    assert a.output > -1.0


def test_bad_arguments_raise_value_error():
    W = _sim.weights_uniform(5)
    op = _sim.FastPreisach(W, 1.0)
    with pytest.raises(ValueError, match="NaN"):
        op.apply(float("nan"))
    with pytest.raises(ValueError, match="thresholds"):
        _sim.FastPreisach(W, 1.0, "edges")
    with pytest.raises(ValueError, match="a_max"):
        _sim.BrutePreisach(W, 0.0)
    bad = W.copy()
    bad[2, 1] = -1e-3
    with pytest.raises(ValueError, match="negative"):
        _sim.FastPreisach(bad, 1.0)
    bad = W.copy()
    bad[1, 3] = 0.1
    with pytest.raises(ValueError, match="above the diagonal"):
        _sim.BrutePreisach(bad, 1.0)
    with pytest.raises(ValueError, match="square"):
        _sim.FastPreisach(np.zeros((3, 4)), 1.0)
    with pytest.raises(ValueError, match="staircase"):
        op.set_interface(np.array([[3, 2], [4, 3]]))
    with pytest.raises(ValueError, match="reset_sign"):
        op.remnant(0.5, 2)
    with pytest.raises(ValueError):
        op.set_random_interface(1, -1)
