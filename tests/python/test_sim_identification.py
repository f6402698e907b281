"""Lawson-Hanson NNLS and the FORC fit of the weights."""

import numpy as np
import pytest

from remnant import _sim


def test_nnls_recovers_a_non_negative_solution():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(60, 25))
    x_true = np.abs(rng.normal(size=25))
    x_true[::4] = 0.0
    x, converged = _sim.nnls(A, A @ x_true)
    assert converged
    np.testing.assert_allclose(x, x_true, atol=1e-10)


def test_nnls_satisfies_kkt_when_the_bound_is_active():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(40, 15))
    b = A @ rng.normal(size=15)  # unconstrained solution has negative entries
    x, converged = _sim.nnls(A, b)
    assert converged and np.all(x >= 0) and np.any(x == 0)
    grad = A.T @ (b - A @ x)  # dual variables
    assert np.all(grad[x == 0] <= 1e-9)
    np.testing.assert_allclose(grad[x > 0], 0.0, atol=1e-9)
    # no feasible perturbation improves the residual
    r = np.linalg.norm(A @ x - b)
    for _ in range(50):
        y = np.clip(x + 1e-3 * rng.normal(size=15), 0, None)
        assert np.linalg.norm(A @ y - b) >= r - 1e-12


def test_nnls_rejects_mismatched_sizes():
    with pytest.raises(ValueError, match="rows"):
        _sim.nnls(np.ones((4, 2)), np.ones(3))


@pytest.mark.parametrize("thresholds", ["centres", "nodes"])
@pytest.mark.parametrize("n", [3, 8, 12])
def test_forc_fit_recovers_random_weights(n, thresholds):
    rng = np.random.default_rng(n)
    W = np.tril(rng.random((n, n)))
    W[rng.random((n, n)) < 0.2] = 0.0  # some relays absent: the bound is active there
    a_max = 250.0
    plant = _sim.FastPreisach(W, a_max, thresholds)
    levels = _sim.forc_levels(n, a_max, thresholds)
    y = _sim.forc_data(plant, levels, levels)
    assert np.isnan(y[0, 1]) and not np.isnan(y[1, 0])  # betas above alpha are not recorded
    W_fit = _sim.fit_weights_nnls(levels, levels, y, n, a_max, thresholds)
    np.testing.assert_allclose(W_fit, W, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(np.triu(W_fit, 1), 0.0)


def test_forc_data_is_the_same_on_brute_force_and_leaves_the_state():
    rng = np.random.default_rng(4)
    W = np.tril(rng.random((6, 6)))
    fast, brute = _sim.FastPreisach(W, 1.0), _sim.BrutePreisach(W, 1.0)
    fast.set_random_interface(1, 3)
    before = fast.relay_states()
    alphas, betas = np.linspace(-1, 1, 9), np.linspace(1, -1, 7)
    np.testing.assert_allclose(_sim.forc_data(fast, alphas, betas), _sim.forc_data(brute, alphas, betas),
                               atol=1e-13, equal_nan=True)
    np.testing.assert_array_equal(fast.relay_states(), before)


def test_noisy_forcs_give_a_close_non_negative_fit():
    n = 10
    rng = np.random.default_rng(9)
    W = np.tril(rng.random((n, n)))
    W /= W.sum()
    levels = _sim.forc_levels(n, 1.0)
    y = _sim.forc_data(_sim.FastPreisach(W, 1.0), levels, levels)
    y_noisy = y + rng.normal(scale=1e-4, size=y.shape)
    W_fit = _sim.fit_weights_nnls(levels, levels, y_noisy, n, 1.0)
    assert np.all(W_fit >= 0)
    assert np.abs(W_fit - W).max() < 2e-3


def test_fit_rejects_bad_shapes():
    levels = _sim.forc_levels(4, 1.0)
    with pytest.raises(ValueError, match="len"):
        _sim.fit_weights_nnls(levels, levels, np.zeros((3, 5)), 4, 1.0)
    with pytest.raises(ValueError, match="no recorded"):
        _sim.fit_weights_nnls(levels, levels, np.full((5, 5), np.nan), 4, 1.0)
