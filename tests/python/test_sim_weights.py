"""Weight matrices: the built-in families, file loading with its errors, resampling."""

import numpy as np
import pytest

from remnant import _sim
from remnant.weights import WeightsError, check_weights, load_weights, resample, save_weights


def test_uniform_weights():
    W = _sim.weights_uniform(7)
    N = 7 * 8 / 2
    np.testing.assert_allclose(W[np.tril_indices(7)], 1 / N)
    np.testing.assert_array_equal(np.triu(W, 1), 0.0)
    assert W.sum() == pytest.approx(1.0)


def test_gaussian_weights_peak_near_the_diagonal():
    n, a_max, mu = 80, 400.0, 40.0
    W = _sim.weights_gaussian(n, a_max, mu, 30.0, 150.0)
    assert W.sum() == pytest.approx(1.0) and np.all(W >= 0)
    np.testing.assert_array_equal(np.triu(W, 1), 0.0)
    t = _sim.thresholds(n, a_max)
    i, j = np.unravel_index(np.argmax(W), W.shape)
    assert abs((t[i] - t[j]) / 2 - mu) <= 10.0 + 1e-9  # half-width nearest mu (cell width 10 V)
    assert abs((t[i] + t[j]) / 2) <= 10.0
    # symmetric in alpha + beta -> -(alpha + beta): W[i, j] = W[n-1-j, n-1-i]
    np.testing.assert_allclose(W, W[::-1, ::-1].T, rtol=1e-12)
    with pytest.raises(ValueError):
        _sim.weights_gaussian(n, a_max, mu, 0.0, 150.0)


def test_thresholds_placements():
    np.testing.assert_allclose(_sim.thresholds(4, 2.0), [-1.5, -0.5, 0.5, 1.5])
    np.testing.assert_allclose(_sim.thresholds(5, 2.0, "nodes"), [-2, -1, 0, 1, 2])


@pytest.mark.parametrize("suffix", [".npy", ".csv"])
def test_load_round_trip(tmp_path, suffix):
    W = np.tril(np.random.default_rng(0).random((6, 6)))
    path = tmp_path / f"w{suffix}"
    save_weights(path, W)
    np.testing.assert_array_equal(load_weights(path, n=6), W)


def write_csv(tmp_path, W):
    path = tmp_path / "w.csv"
    np.savetxt(path, W, delimiter=",")
    return path


def test_load_errors(tmp_path):
    with pytest.raises(WeightsError, match="not found"):
        load_weights(tmp_path / "missing.npy")
    W = np.tril(np.ones((4, 4)))
    with pytest.raises(WeightsError, match=r"shape \(5, 5\)"):
        load_weights(write_csv(tmp_path, W), n=5)
    with pytest.raises(WeightsError, match="square"):
        load_weights(write_csv(tmp_path, np.ones((3, 4))))
    bad = W.copy()
    bad[2, 1] = -0.5
    with pytest.raises(WeightsError, match=r"\(2, 1\) is negative"):
        load_weights(write_csv(tmp_path, bad))
    bad = W.copy()
    bad[3, 0] = np.nan
    np.save(tmp_path / "nan.npy", bad)
    with pytest.raises(WeightsError, match="NaN"):
        load_weights(tmp_path / "nan.npy")
    bad = W.copy()
    bad[0, 2] = 0.1
    with pytest.raises(WeightsError, match="above the diagonal"):
        load_weights(write_csv(tmp_path, bad))
    (tmp_path / "junk.csv").write_text("1,2\nthree,4\n")
    with pytest.raises(WeightsError, match="cannot read"):
        load_weights(tmp_path / "junk.csv")
    assert issubclass(WeightsError, ValueError)


def test_check_weights_agrees_with_the_sim():
    bad = np.tril(np.ones((3, 3)))
    bad[0, 1] = 1.0
    with pytest.raises(ValueError):
        check_weights(bad)
    with pytest.raises(ValueError):
        _sim.validate_weights(bad)


def test_resample_conserves_mass_and_shape():
    rng = np.random.default_rng(3)
    W = np.tril(rng.random((100, 100)))
    for n_new in (64, 100, 37, 250):
        V = resample(W, n_new)
        assert V.shape == (n_new, n_new)
        assert V.sum() == pytest.approx(W.sum(), rel=1e-12)
        np.testing.assert_array_equal(np.triu(V, 1), 0.0)
        assert np.all(V >= 0)
    np.testing.assert_allclose(resample(W, 100), W, atol=1e-12)
    # nested grids: a 2x coarsening sums 2x2 blocks (diagonal blocks get their 3 relays)
    V = resample(W, 50)
    assert V[10, 3] == pytest.approx(W[20:22, 6:8].sum())
    assert V[10, 10] == pytest.approx(W[20:22, 20:22].sum())
    with pytest.raises(WeightsError):
        resample(W, 0)


def test_resampled_plant_keeps_the_remnant_curve():
    a_max = 400.0
    fine = _sim.weights_gaussian(1000, a_max, 50.0, 90.0, 200.0)
    coarse = resample(fine, 64)
    f, c = _sim.FastPreisach(fine, a_max), _sim.FastPreisach(coarse, a_max)
    As = np.linspace(0, a_max, 41)
    np.testing.assert_allclose(c.remnant_curve(As), f.remnant_curve(As), atol=0.05)
    assert c.remnant(a_max) == pytest.approx(f.remnant(a_max), abs=1e-9)
