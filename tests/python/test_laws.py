"""Update laws (sim/include/remnant/sim/laws.hpp) through remnant._sim."""
from __future__ import annotations

import numpy as np
import pytest

from remnant import _sim as s

A_MAX = 400.0
SIGMA = 1e-3


@pytest.fixture(scope="module")
def plant():
    """The paper's plant: n = 1000 (500500 relays), weight 1/N, random initial interface."""
    p = s.FastPreisach(s.weights_uniform(1000), A_MAX, thresholds="centres")
    p.set_random_interface(7, 20)
    return p


def cfg(kind, **kw):
    return s.LawConfig(kind=getattr(s.LawKind, kind), **kw)


def baseline_gains(plant):
    lm = plant.lambda_max(-1)
    return {"slow": 0.1 * lm, "medium": 0.25 * lm, "fast": 0.45 * lm}


TARGETS = [-0.3, -0.05, 0.1, 0.2, 0.4]


@pytest.mark.parametrize("y_d", TARGETS)
def test_every_law_converges_on_the_uniform_plant(plant, y_d):
    gains = baseline_gains(plant)
    laws = [cfg("BASELINE", lambda_=g) for g in gains.values()]
    laws += [cfg("NEWTON"), cfg("SECANT"), cfg("SAFE_SECANT")]
    for c in laws:
        r = s.run_on_operator(c, plant, plant, y_d)
        assert r.stop_reason == s.StopReason.CONVERGED, (c, r)
        assert r.converged and r.iterations == r.measurements <= 100
        assert abs(r.final_error) <= 1e-3
        # the reading is the plant's remnant at the final amplitude (noise-free run)
        assert r.final_error == pytest.approx(plant.remnant(r.final_amplitude, -1) - y_d, abs=1e-12)


@pytest.mark.parametrize("y_d", TARGETS)
def test_newton_and_secant_beat_the_slow_baseline(plant, y_d):
    slow = s.run_on_operator(cfg("BASELINE", lambda_=baseline_gains(plant)["slow"]), plant, plant, y_d)
    newton = s.run_on_operator(cfg("NEWTON"), plant, plant, y_d)
    secant = s.run_on_operator(cfg("SECANT"), plant, plant, y_d)
    safe = s.run_on_operator(cfg("SAFE_SECANT"), plant, plant, y_d)
    assert slow.converged and newton.converged and secant.converged and safe.converged
    assert newton.iterations < slow.iterations
    assert secant.iterations < slow.iterations
    assert safe.iterations < slow.iterations
    assert slow.iterations >= 15  # 0.1 lambda_max contracts the error by 0.8 per step


def test_paper_laws_follow_their_formulas(plant):
    y_d = 0.15
    lam = baseline_gains(plant)["medium"]
    r = s.run_on_operator(cfg("BASELINE", lambda_=lam), plant, plant, y_d)
    A, e = r.A, r.e
    assert A[0] == 50.0
    np.testing.assert_allclose(A[1:], A[:-1] - lam * e[:-1], rtol=0, atol=1e-9)
    r = s.run_on_operator(cfg("SECANT"), plant, plant, y_d)
    A, y, e = r.A, r.y, r.e
    assert list(A[:2]) == [50.0, 100.0]
    for k in range(1, len(A) - 1):
        assert A[k + 1] == pytest.approx(A[k] - (A[k] - A[k - 1]) * e[k] / (y[k] - y[k - 1]), abs=1e-9)
    r = s.run_on_operator(cfg("NEWTON"), plant, plant, y_d)
    for k in range(len(r.A) - 1):
        assert r.A[k + 1] == pytest.approx(r.A[k] - r.e[k] / plant.slope(r.A[k], -1), abs=1e-9)
    r = s.run_on_operator(cfg("SAFE_SECANT"), plant, plant, y_d)
    assert r.A[0] == pytest.approx(plant.rho_inv(y_d, -1))


def test_stepper_matches_run(plant):
    c = cfg("SAFE_SECANT")
    law = s.Law(c, plant)
    d = law.start(0.123)
    assert d.action == s.Action.PULSE and d.reset_sign == -1 and d.state == s.LawState.ACTIVE
    amps = []
    while d.action == s.Action.PULSE:
        amps.append(d.amplitude)
        d = law.update(plant.remnant(d.amplitude, -1))
    assert d.stop_reason == s.StopReason.CONVERGED and d.state == s.LawState.HOLD
    assert d.action == s.Action.MEASURE  # holding: measure, no pulse
    r = s.run_on_operator(c, plant, plant, 0.123)
    assert list(r.A) == amps
    # the Python-callable path gives the same history
    r2 = s.run(c, lambda A, sign: plant.remnant(A, sign), 0.123, plant)
    assert list(r2.A) == amps and r2.stop_reason == s.StopReason.CONVERGED
    assert np.all(np.isnan(r2.y_true))


def test_after_convergence(plant):
    # the paper laws stop (no hold monitoring); the safeguarded secant holds and re-engages
    law = s.Law(cfg("NEWTON"), plant)
    d = law.start(0.1)
    while d.action == s.Action.PULSE:
        d = law.update(plant.remnant(d.amplitude, -1))
    assert d.stop_reason == s.StopReason.CONVERGED and d.action == s.Action.NONE
    n = law.measurements
    d = law.update(0.3)
    assert d.action == s.Action.NONE and law.measurements == n and law.stop_reason == s.StopReason.CONVERGED
    # noise floor 3e-3 = 3 sigma: sigma 1e-3 (docs/control-laws.md, holding)
    law = s.Law(cfg("SAFE_SECANT", tol=1e-3, reengage=3e-3, noise_floor=3e-3), plant)
    d = law.start(0.1)
    a_hold = d.amplitude
    while d.action == s.Action.PULSE:
        a_hold = d.amplitude
        d = law.update(plant.remnant(a_hold, -1))
    assert d.state == s.LawState.HOLD and d.action == s.Action.MEASURE
    d = law.update(0.1 + 2.5e-3)  # the mean is within the noise of tol: keep holding
    assert d.state == s.LawState.HOLD and d.action == s.Action.MEASURE and d.amplitude == a_hold
    d = law.update(0.1 + 9e-3)  # beyond reengage + 5 sigma: re-engage at once, a step down
    assert d.state == s.LawState.ACTIVE and d.action == s.Action.PULSE and d.amplitude < a_hold
    assert d.stop_reason == s.StopReason.NONE and d.iteration == 1
    lo, hi = law.bracket  # a local bracket below the held amplitude, not the whole side
    assert hi == a_hold and 0.0 < lo < a_hold and a_hold - d.amplitude <= a_hold - lo


def _reengaged(pulsed: np.ndarray) -> bool:
    return bool(np.any((pulsed[1:] == 1) & (pulsed[:-1] == 0)))


@pytest.mark.parametrize("y_d", [0.02, 0.1, 0.3])
def test_safe_secant_holds_and_reengages_under_noise(plant, y_d):
    """100 measurements with sigma = 1e-3: bounded amplitudes, error at the noise level."""
    held = reengaged = 0
    for seed in range(10):
        c = cfg("SAFE_SECANT", keep_running=True, noise_floor=3 * SIGMA)
        r = s.run_on_operator(c, plant, plant, y_d, SIGMA, seed)
        assert r.measurements == 100
        assert np.all(np.abs(r.A) <= A_MAX) and np.all(r.A >= 0.0)
        assert abs(r.final_true_error) < 5 * SIGMA, (seed, r)
        assert abs(r.final_error) < 5 * SIGMA + 5 * SIGMA
        # the true error over the second half stays at the noise level
        assert np.median(np.abs(r.y_true[50:] - y_d)) < 3 * SIGMA
        pulsed = np.asarray(r.pulsed)
        held += bool(np.any(pulsed == 0))
        reengaged += _reengaged(pulsed)
    assert held == 10  # it converged and held (no pulses) in every run
    assert reengaged >= 1  # and noise outside the re-engage band restarted it


def test_plain_secant_misbehaves_under_noise(plant):
    """The paper's secant, left running under the same noise, divides by noise-level
    differences: near the top of the range its amplitude leaves +-A_max and the error is far
    above the noise; the safeguarded secant, same noise sequences, does not."""
    y_d = 0.49
    out_of_range = []
    far = 0
    for seed in range(40):
        plain = s.run_on_operator(cfg("SECANT", keep_running=True), plant, plant, y_d, SIGMA, seed)
        safe = s.run_on_operator(cfg("SAFE_SECANT", keep_running=True, noise_floor=3 * SIGMA), plant, plant,
                                 y_d, SIGMA, seed)
        assert safe.max_abs_amplitude <= A_MAX and abs(safe.final_true_error) < 5 * SIGMA
        assert safe.clamps == 0
        # it would leave the side: clamped (and counted), never beyond +-A_max nor non-finite
        assert plain.max_abs_amplitude <= A_MAX and np.all(np.isfinite(plain.A))
        if plain.clamps > 0:
            out_of_range.append((seed, plain.clamps))
        far += np.max(np.abs(plain.y_true[20:] - y_d)) > 5 * SIGMA
    print("plain secant clamped (seed, clamps):", out_of_range, "error > 5 sigma after k=20:", far)
    assert len(out_of_range) >= 3
    assert far >= 3


def test_mirrored_reset_for_a_target_below_the_post_reset_remnant():
    # A model (and plant) whose mirrored side reaches lower than rho(0, -1):
    # rho(A, -1) in [-0.2, 0.4] for A in [0, 400], rho(A, +1) = -rho(-A, -1) in [-0.4, 0.2].
    m = s.AnalyticModel(A_MAX, -0.2, 0.6, shape="tanh", curvature=1.5)
    y_d = -0.3
    assert y_d < m.rho(0.0, -1)
    for kind in ("SAFE_SECANT", "NEWTON", "SECANT", "BASELINE"):
        c = cfg(kind, lambda_=0.25 * m.lambda_max(1))
        r = s.run(c, lambda A, sign: m.rho(A, sign), y_d, m)
        assert r.reset_sign == 1, kind
        assert r.stop_reason == s.StopReason.CONVERGED, (kind, r)
        assert np.all(r.A <= 0.0), kind  # negative amplitudes after the +A_max reset
        assert abs(r.final_error) <= 1e-3
    # the paper secant starts at the mirrored -a0, -a1
    r = s.run(cfg("SECANT"), lambda A, sign: m.rho(A, sign), y_d, m)
    assert list(r.A[:2]) == [-50.0, -100.0]
    # the side can be forced
    law = s.Law(cfg("SAFE_SECANT", reset_sign=-1), m)
    assert law.start(y_d).reset_sign == -1


def test_mirrored_side_on_a_preisach_operator(plant):
    """On a Preisach operator the full resets wipe the memory, so rho(-A_max, +1) = rho(0, -1):
    a target below the post-reset remnant takes the mirrored side and is UNREACHABLE there
    too (reported, not a crash or a wrong-signed amplitude)."""
    post = plant.remnant(0.0, -1)
    assert plant.remnant(-A_MAX, 1) == pytest.approx(post, abs=1e-12)
    r = s.run_on_operator(cfg("SAFE_SECANT"), plant, plant, post - 0.01)
    assert r.reset_sign == 1 and r.A[0] == -A_MAX  # rho^-1 clamps to the end of the +1 side
    # collapsed there: the other side once (A >= 0 after the -A_max reset), then UNREACHABLE
    assert r.stop_reason == s.StopReason.UNREACHABLE and r.measurements == 2
    assert np.all(np.abs(r.A) <= A_MAX) and r.A[1] >= 0.0


def test_unreachable_between_two_levels_of_a_coarse_plant():
    p = s.FastPreisach(s.weights_uniform(12), A_MAX, thresholds="centres")
    levels = np.asarray(p.reachable_levels(-1))
    gap = np.diff(levels)
    assert gap.min() > 1e-2
    j = len(levels) // 2
    y_d = 0.5 * (levels[j] + levels[j + 1])  # halfway between two adjacent levels
    c = cfg("SAFE_SECANT", tol=1e-4)
    r = s.run_on_operator(c, p, p, y_d)
    assert r.stop_reason == s.StopReason.UNREACHABLE, r
    assert r.measurements < 100  # long before the cap
    assert r.best_error == pytest.approx(0.5 * gap[j], rel=1e-9)
    assert np.all(np.abs(r.A) <= A_MAX)  # (the other reset side is tried once)
    # the laws without a bracket cannot tell: they run into the cap or a fault
    for kind in ("NEWTON", "SECANT"):
        r = s.run_on_operator(cfg(kind, tol=1e-4), p, p, y_d)
        assert r.stop_reason in (s.StopReason.ITERATION_CAP, s.StopReason.FAULT, s.StopReason.UNREACHABLE)
        assert not r.converged
    # a target above the range is UNREACHABLE, its best amplitude A_max
    r = s.run_on_operator(c, p, p, levels[-1] + 0.05)
    assert r.stop_reason == s.StopReason.UNREACHABLE and r.A[0] == A_MAX
    assert r.best_error == pytest.approx(0.05, rel=1e-9)


def test_secant_zero_denominator_is_a_fault_not_a_crash():
    p = s.FastPreisach(s.weights_uniform(4), A_MAX, thresholds="centres")
    # thresholds at -300, -100, 100, 300: a0 = 50 and a1 = 100 give the same remnant
    assert p.remnant(50.0, -1) == p.remnant(100.0, -1)
    r = s.run_on_operator(cfg("SECANT", tol=1e-6), p, p, 0.3)
    assert r.stop_reason == s.StopReason.FAULT and r.fault == s.Fault.ZERO_DENOMINATOR
    assert r.measurements == 2 and np.all(np.isfinite(r.A))


def test_newton_guards_a_non_positive_slope():
    # weights only near the diagonal: rho' = 0 over most of [0, A_max]
    n = 40
    W = np.zeros((n, n))
    for i in range(n):
        W[i, max(0, i - 1): i + 1] = 1.0
    W /= W.sum()
    p = s.FastPreisach(W, A_MAX, thresholds="centres")
    assert p.slope(50.0, -1) == 0.0
    r = s.run_on_operator(cfg("NEWTON"), p, p, p.remnant(0.0, -1) + 0.01)
    assert r.stop_reason == s.StopReason.FAULT and r.fault == s.Fault.SLOPE_NOT_POSITIVE
    assert r.measurements == 1


def test_configuration_faults(plant):
    bad = [
        cfg("BASELINE"),  # lambda = 0
        cfg("SAFE_SECANT", tol=0.0),
        cfg("SAFE_SECANT", tol=1e-3, reengage=5e-4),  # band narrower than tol
        cfg("SECANT", a0=100.0, a1=100.0),
        cfg("SAFE_SECANT", max_iter=0),
        cfg("SAFE_SECANT", a0=500.0),
        cfg("SAFE_SECANT", reset_sign=2),
    ]
    for c in bad:
        assert c.validate() == s.Fault.BAD_CONFIG, c
        d = s.Law(c, plant).start(0.1)
        assert d.action == s.Action.NONE and d.fault == s.Fault.BAD_CONFIG and d.state == s.LawState.FAULT
    for kind in ("NEWTON", "SAFE_SECANT"):
        d = s.Law(cfg(kind)).start(0.1)
        assert d.fault == s.Fault.NO_MODEL
    d = s.Law(cfg("SAFE_SECANT"), plant).update(0.1)
    assert d.fault == s.Fault.NOT_STARTED
    law = s.Law(cfg("SAFE_SECANT"), plant)
    law.start(0.1)
    assert law.update(float("nan")).fault == s.Fault.BAD_MEASUREMENT
    with pytest.raises(TypeError):
        s.run_on_operator(cfg("SAFE_SECANT"), "not a plant", plant, 0.1)
    with pytest.raises(ValueError):
        s.run_on_operator(cfg("SAFE_SECANT"), plant, plant, 0.1, -1.0)


def test_iteration_cap(plant):
    r = s.run_on_operator(cfg("BASELINE", lambda_=1.0, max_iter=7), plant, plant, 0.1)
    assert r.stop_reason == s.StopReason.ITERATION_CAP and r.measurements == 7 and not r.converged
    assert r.iterations == 7


def test_measure_callback_errors_propagate(plant):
    def broken(A, sign):
        raise RuntimeError("sensor lost")

    with pytest.raises(RuntimeError, match="sensor lost"):
        s.run(cfg("SAFE_SECANT"), broken, 0.1, plant)


def test_safe_secant_with_a_mismatched_model():
    """Plant with Gaussian weights and a 20 % gain error; the model is the uniform operator."""
    n = 300
    plant = s.FastPreisach(s.weights_gaussian(n, A_MAX, 100.0, 80.0, 150.0), A_MAX, thresholds="centres")
    plant.gain = 1.2
    model = s.FastPreisach(s.weights_uniform(n), A_MAX, thresholds="centres")
    lo, hi = plant.remnant(0.0, -1), plant.remnant(A_MAX, -1)
    levels = np.asarray(plant.reachable_levels(-1))
    tested = 0
    for y_d in np.linspace(lo + 0.05, hi - 0.05, 41):
        if np.min(np.abs(levels - y_d)) > 1e-3:
            continue  # between two levels of this plant
        tested += 1
        r = s.run_on_operator(cfg("SAFE_SECANT"), plant, model, float(y_d))
        assert r.stop_reason == s.StopReason.CONVERGED, (y_d, r)
        assert r.iterations <= 15
        assert np.all(np.abs(r.A) <= A_MAX)
    assert tested >= 10


def test_analytic_model():
    m = s.AnalyticModel(A_MAX, -0.5, 1.0)
    assert m.rho(0.0) == -0.5 and m.rho(A_MAX) == 0.5
    assert m.slope(100.0) == pytest.approx(1.0 / A_MAX)
    assert m.rho_inv(0.1) == pytest.approx(240.0)
    assert m.lambda_max() == pytest.approx(800.0)
    q = s.AnalyticModel(A_MAX, -0.5, 1.0, levels=8)
    assert len(q.reachable_levels()) == 9
    with pytest.raises(ValueError):
        s.AnalyticModel(A_MAX, 0.0, 1.0, shape="cubic")


def test_learned_gain_carries_to_the_next_target():
    """A plant 0.8 x the model: the first target teaches the law the gain (learn.h, the
    firmware's), the next targets land with their first pulse; a fresh law starts at gain 1."""
    m = s.AnalyticModel(A_MAX, -1.0, 2.0, shape="tanh", curvature=1.5)
    law = s.Law(cfg("SAFE_SECANT"), m)
    pulses = []
    for y_d in (0.3, -0.2, 0.5):
        d = law.start(y_d)
        n = 0
        while d.action == s.Action.PULSE:
            n += 1
            d = law.update(0.8 * m.rho(d.amplitude, d.reset_sign))
        assert d.stop_reason == s.StopReason.CONVERGED
        pulses.append(n)
    assert pulses[0] >= 2 and pulses[1:] == [1, 1]
    assert law.learned_gain == pytest.approx(0.8, rel=1e-9)
    assert s.Law(cfg("SAFE_SECANT"), m).learned_gain == 1.0
