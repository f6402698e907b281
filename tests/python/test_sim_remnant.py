"""Remnant curve, its slope, inverse, gain bound and reachable levels, against the brute force."""

import numpy as np
import pytest

from remnant import _sim

A_MAX = 400.0
SIDES = {-1: (0.0, A_MAX), 1: (-A_MAX, 0.0), 0: (-A_MAX, A_MAX)}


def random_weights(n, rng):
    return np.tril(rng.random((n, n))) / (n * (n + 1) / 2)


def pair(W, thresholds, seed=None, depth=7):
    fast = _sim.FastPreisach(W, A_MAX, thresholds)
    brute = _sim.BrutePreisach(W, A_MAX, thresholds)
    if seed is not None:
        fast.set_random_interface(seed, depth)
        brute.set_random_interface(seed, depth)
    return fast, brute


def cells_in(op, lo, hi):
    """(left boundary, right boundary) of every cell lying inside [lo, hi]."""
    b = _sim.forc_levels(op.n, A_MAX, op.thresholds)
    return [(b[k], b[k + 1]) for k in range(op.n) if b[k] >= lo - 1e-9 and b[k + 1] <= hi + 1e-9]


@pytest.mark.parametrize("thresholds", ["centres", "nodes"])
@pytest.mark.parametrize("reset_sign", [-1, 1, 0])
def test_remnant_monotone_and_fast_equals_brute(thresholds, reset_sign):
    rng = np.random.default_rng(21 + reset_sign)
    fast, brute = pair(random_weights(24, rng), thresholds, seed=4)
    lo, hi = SIDES[reset_sign]
    As = np.linspace(lo, hi, 701)
    y = fast.remnant_curve(As, reset_sign)
    np.testing.assert_allclose(y, brute.remnant_curve(As, reset_sign), rtol=0, atol=1e-13)
    assert np.all(np.diff(y) >= -1e-15)
    assert y[-1] > y[0]
    state = fast.relay_states()
    fast.remnant(123.0, reset_sign)
    np.testing.assert_array_equal(fast.relay_states(), state)  # the state is not changed


@pytest.mark.parametrize("thresholds", ["centres", "nodes"])
@pytest.mark.parametrize("reset_sign", [-1, 1, 0])
def test_slope_integrates_to_brute_force_differences(thresholds, reset_sign):
    """rho(b_{k+m}) - rho(b_k) = h * sum of the slopes of the m cells in between (spans of 1..5)."""
    rng = np.random.default_rng(5 - reset_sign)
    fast, brute = pair(random_weights(30, rng), thresholds, seed=9)
    lo, hi = SIDES[reset_sign]
    for side_lo, side_hi in ([(lo, 0.0), (0.0, hi)] if reset_sign == 0 else [(lo, hi)]):
        cells = cells_in(fast, side_lo, side_hi)
        assert len(cells) >= 10
        mids = [0.5 * (a + b) for a, b in cells]
        slopes = np.array([fast.slope(A, reset_sign) for A in mids])
        np.testing.assert_allclose(slopes, [brute.slope(A, reset_sign) for A in mids], rtol=1e-9, atol=1e-15)
        for m in (1, 2, 5):
            for k in range(0, len(cells) - m, 3):
                rise = brute.remnant(cells[k + m - 1][1], reset_sign) - brute.remnant(cells[k][0], reset_sign)
                assert rise == pytest.approx(fast.h * slopes[k:k + m].sum(), rel=1e-9, abs=1e-14)


def test_slope_jumps_exactly_at_interface_vertices():
    """Uniform weights: the positive-side slope is flat except where the interface has a vertex."""
    n = 60
    fast = _sim.FastPreisach(_sim.weights_uniform(n), A_MAX)
    brute = _sim.BrutePreisach(_sim.weights_uniform(n), A_MAX)
    fast.set_random_interface(17, 10), brute.set_random_interface(17, 10)
    cells = cells_in(fast, 0.0, A_MAX)
    slopes = np.array([fast.slope(0.5 * (a + b), 0) for a, b in cells])
    jumps = {round(cells[k][0], 6) for k in range(1, len(cells)) if abs(slopes[k] - slopes[k - 1]) > 1e-12}
    at_zero = fast.copy()
    at_zero.apply(0.0)
    a0 = int(np.sum(fast.threshold_values < 0))
    b = _sim.forc_levels(n, A_MAX)
    vertices = {round(b[p], 6) for p, q in at_zero.stack if a0 < p < n}
    assert len(vertices) >= 2 and jumps == vertices
    for k in range(1, len(cells)):
        if round(cells[k][0], 6) in vertices:
            edge = cells[k][0]
            # upper-right derivative at the vertex: the cell on the right
            assert fast.slope(edge, 0) == pytest.approx(slopes[k], rel=1e-12)
            for j in (k - 1, k):
                one_cell = brute.remnant(cells[j][1], 0) - brute.remnant(cells[j][0], 0)
                assert one_cell == pytest.approx(fast.h * slopes[j], rel=1e-9)


@pytest.mark.parametrize("thresholds, n", [("centres", 30), ("centres", 31), ("nodes", 30), ("nodes", 31)])
def test_slope_at_zero_is_taken_on_the_pulse_side(thresholds, n):
    rng = np.random.default_rng(n)
    fast, brute = pair(random_weights(n, rng), thresholds, seed=3)
    t, d = fast.threshold_values, fast.h / 4
    t_up, t_down = t[t >= 0].min(), t[t <= 0].max()  # the first thresholds each pulse crosses
    for s in (-1, 1):
        assert fast.slope(0.0, s) == pytest.approx(brute.slope(0.0, s), rel=1e-9, abs=1e-15)
    jump_up = brute.remnant(t_up + d, -1) - brute.remnant(max(t_up - d, 0.0), -1)
    jump_down = brute.remnant(min(t_down + d, 0.0), 1) - brute.remnant(t_down - d, 1)
    assert fast.slope(0.0, -1) * fast.h == pytest.approx(jump_up, rel=1e-9)
    assert fast.slope(0.0, 1) * fast.h == pytest.approx(jump_down, rel=1e-9)
    assert fast.slope(0.0, 1) > 0 and fast.slope(0.0, -1) > 0


def test_nodes_reset_leaves_a_vertex_at_the_bottom_column():
    """With nodes the -a_max reset keeps column 0: its relays no longer switch (slope drops by 2 W[k,0]/h)."""
    rng = np.random.default_rng(2)
    W = random_weights(21, rng)
    low, high = pair(W, "nodes")
    high.set_positive_saturation()
    for A in np.linspace(10.0, 390.0, 12):
        k = int(np.argmin(np.abs(low.threshold_values - A)))
        assert low.slope(A) - high.slope(A) == pytest.approx(2 * W[k, 0] / low.h, rel=1e-9)
    c_low, c_high = pair(W, "centres")
    c_high.set_positive_saturation()
    assert c_low.slope(200.0) == pytest.approx(c_high.slope(200.0), rel=1e-12)


def test_factor_two_in_the_remnant_and_its_slope():
    """rho(A) - rho(0) = 2 * (weight of the relays the pulse switched), not 1 * as in the paper."""
    rng = np.random.default_rng(12)
    W = random_weights(16, rng)
    brute = _sim.BrutePreisach(W, A_MAX)
    brute.set_random_interface(3, 5)
    brute.apply(-A_MAX), brute.apply(0.0)
    before = brute.relay_states()
    y0 = brute.output
    A = 190.0
    brute.apply(A), brute.apply(0.0)
    switched = (before == -1) & (brute.relay_states() == 1)
    assert brute.output - y0 == pytest.approx(2 * W[switched].sum(), rel=1e-12)
    # uniform weights: density w = 1/(N h^2); the paper's integral_{-a_max}^0 w(A, beta) d beta = a_max/(N h^2)
    n = 100
    N = n * (n + 1) / 2
    uni = _sim.FastPreisach(_sim.weights_uniform(n), A_MAX)
    paper = A_MAX / (N * uni.h ** 2)
    assert uni.slope(150.0) == pytest.approx(2 * paper, rel=1e-12)


@pytest.mark.parametrize("reset_sign", [-1, 1])
@pytest.mark.parametrize("n", [20, 1000])
def test_rho_inv_inverts_rho(n, reset_sign):
    rng = np.random.default_rng(n)
    W = _sim.weights_gaussian(n, A_MAX, 60.0, 80.0, 200.0) if n > 100 else random_weights(n, rng)
    op = _sim.FastPreisach(W, A_MAX)
    op.set_random_interface(5, 6)
    lo, hi = SIDES[reset_sign]
    for A in rng.uniform(lo, hi, 25):
        y = op.remnant(A, reset_sign)
        A_inv = op.rho_inv(y, reset_sign)
        assert op.remnant(A_inv, reset_sign) == pytest.approx(y, abs=1e-14)
        assert abs(A_inv - A) <= op.h + 1e-9  # the step containing A
        assert abs(A_inv) <= abs(A) + 1e-9    # the smallest |A| of the flat piece
    top, bottom = op.remnant(hi, reset_sign), op.remnant(lo, reset_sign)
    assert op.rho_inv(top + 1.0, reset_sign) == hi
    assert op.rho_inv(bottom - 1.0, reset_sign) == lo


def test_rho_inv_without_reset_uses_both_sides():
    op = _sim.FastPreisach(_sim.weights_uniform(50), A_MAX)
    op.set_random_interface(8, 6)
    y0 = op.remnant(0.0, 0)
    assert op.rho_inv(y0 + 0.1, 0) > 0 and op.rho_inv(y0 - 0.1, 0) < 0
    for A in (-300.0, -50.0, 75.0, 320.0):
        assert op.remnant(op.rho_inv(op.remnant(A, 0), 0), 0) == pytest.approx(op.remnant(A, 0), abs=1e-14)


@pytest.mark.parametrize("thresholds", ["centres", "nodes"])
@pytest.mark.parametrize("reset_sign", [-1, 1])
def test_lambda_max_is_two_over_the_steepest_step(thresholds, reset_sign):
    rng = np.random.default_rng(40)
    fast, brute = pair(random_weights(26, rng), thresholds, seed=1)
    lo, hi = SIDES[reset_sign]
    # the steps at the thresholds a pulse in range crosses (nodes: not the one at +-a_max)
    t = fast.threshold_values
    crossed = t[(t >= 0) & (t < hi)] if reset_sign < 0 else t[(t > lo) & (t <= 0)]
    d = fast.h / 4
    steepest = max((brute.remnant(x + d, reset_sign) - brute.remnant(x - d, reset_sign)) / fast.h for x in crossed)
    assert fast.max_slope(reset_sign) == pytest.approx(steepest, rel=1e-9)
    assert fast.lambda_max(reset_sign) == pytest.approx(2 / steepest, rel=1e-9)
    assert brute.lambda_max(reset_sign) == pytest.approx(fast.lambda_max(reset_sign), rel=1e-9)


def test_lambda_max_of_the_paper_plant():
    # uniform, n = 1000, a_max = 400: slope = 2 * 500 / (N h) on [0, a_max]
    n = 1000
    op = _sim.FastPreisach(_sim.weights_uniform(n), A_MAX)
    slope = 2 * (n / 2) / (n * (n + 1) / 2) / op.h
    assert op.lambda_max(-1) == pytest.approx(2 / slope, rel=1e-9)
    assert op.remnant(A_MAX) - op.remnant(0.0) == pytest.approx(slope * A_MAX, rel=1e-9)


def test_reachable_levels():
    n = 40
    rng = np.random.default_rng(6)
    op = _sim.FastPreisach(random_weights(n, rng), A_MAX)
    op.set_random_interface(2, 5)
    levels = op.reachable_levels(-1)
    assert np.all(np.diff(levels) > 0)
    assert len(levels) == n // 2 + 1  # a(A) runs over n/2 .. n on [0, a_max]
    ys = op.remnant_curve(rng.uniform(0, A_MAX, 200), -1)
    gaps = np.min(np.abs(ys[:, None] - levels[None, :]), axis=1)
    assert np.all(gaps == 0.0)
    assert op.distance_to_reachable(levels[3], -1) == 0.0
    mid = 0.5 * (levels[3] + levels[4])
    assert op.distance_to_reachable(mid, -1) == pytest.approx(0.5 * (levels[4] - levels[3]))
    assert op.distance_to_reachable(levels[-1] + 0.2, -1) == pytest.approx(0.2)
    neg = op.reachable_levels(1)
    assert neg[-1] == pytest.approx(op.remnant(0.0, 1)) and neg[0] == pytest.approx(op.remnant(-A_MAX, 1))


def test_gain_and_offset_scale_the_curve():
    op = _sim.FastPreisach(_sim.weights_uniform(30), A_MAX)
    ref = op.copy()
    op.gain, op.offset = 1.2, 0.05
    assert op.remnant(200.0) == pytest.approx(1.2 * ref.remnant(200.0) + 0.05)
    assert op.slope(200.0) == pytest.approx(1.2 * ref.slope(200.0))
    assert op.lambda_max() == pytest.approx(ref.lambda_max() / 1.2)
