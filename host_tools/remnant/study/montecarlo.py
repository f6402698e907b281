"""Monte Carlo study of the update laws on the paper's plant (Keulen & Jayawardhana, Sec. V).

Set-up (defaults = the paper): n = 1000 thresholds at cell centres on [-400, 400] (N = 500500
relays, weight 1/N each), a seeded random initial interface, A_max = 400 V, 100 targets
y_d ~ N(0.1, 0.0878) from a fixed seed, tolerance 1e-3, at most 100 measurements per run.
Every law runs on its own copy of the plant (``remnant._sim.run_on_operator``); the model the
laws use (rho', rho^-1, the side and the baseline gains from lambda_max) is the plant itself
(no mismatch) unless ``model`` names other weights. With ``noise > 0`` every law
of a sample sees the same noise sequence (one seed per sample: common random numbers).
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

ITERATION_DEFINITION = (
    "iterations = number of pulses applied and measured (= measurements), up to and including "
    "the first measurement with |e| <= tol; every law's first pulse counts (the paper secant's "
    "A_0 and A_1 both count, the safeguarded secant's model guess rho^-1(y_d) counts). A run "
    "that never reaches |e| <= tol is a failure and is left out of the iteration statistics."
)

#: Fractions of lambda_max = 2 / max rho' for the three baseline gains.
DEFAULT_GAIN_FRACTIONS = (0.1, 0.25, 0.45)

#: Gaussian weights used by ``--weights gaussian`` (volts): w ~ exp(-((a-b)/2 - mu)^2 / (2 s_w^2))
#: * exp(-((a+b)/2)^2 / (2 s_c^2)); a broad hump of half-widths around 100 V.
GAUSSIAN_DEFAULT = {"mu": 100.0, "s_w": 80.0, "s_c": 150.0}


class StudyError(ValueError):
    """A bad option or input for the study (the CLI turns it into a CliError)."""


@dataclass
class StudyConfig:
    n: int = 1000
    a_max: float = 400.0
    samples: int = 100
    seed: int = 1
    target_mean: float = 0.1
    target_std: float = 0.0878
    tol: float = 1e-3
    max_iter: int = 100
    noise: float = 0.0
    weights: str = "uniform"
    model: str = "plant"  # the laws' model: "plant" (exact) or weights as for `weights`
    interface_depth: int = 20
    a0: float = 50.0
    a1: float = 100.0
    gain_fractions: tuple[float, ...] = DEFAULT_GAIN_FRACTIONS
    noise_floor_sigmas: float = 3.0  # safeguarded secant: noise_floor = this * noise

    def validate(self) -> None:
        if self.n < 2:
            raise StudyError(f"--n must be >= 2 (got {self.n})")
        if self.samples < 1:
            raise StudyError(f"--samples must be >= 1 (got {self.samples})")
        if not (self.tol > 0 and math.isfinite(self.tol)):
            raise StudyError(f"--tol must be a positive number (got {self.tol})")
        if self.max_iter < 1:
            raise StudyError(f"--max-iter must be >= 1 (got {self.max_iter})")
        if not (self.noise >= 0 and math.isfinite(self.noise)):
            raise StudyError(f"--noise must be >= 0 (got {self.noise})")
        if self.seed < 0:
            raise StudyError(f"--seed must be >= 0 (got {self.seed})")


@dataclass
class LawSpec:
    key: str            # short id used in the JSON
    label: str          # for the table and the plots
    kind: str           # LawKind name
    lam: float = 0.0    # baseline gain (V per unit)
    fraction: float = 0.0  # baseline gain / lambda_max
    note: str = ""


@dataclass
class StudyResult:
    config: StudyConfig
    laws: list[LawSpec]
    targets: np.ndarray
    distance_to_reachable: np.ndarray
    reset_sign: np.ndarray
    lambda_max: float
    max_slope: float
    slope_range: tuple[float, float]
    weights_info: dict
    model_info: dict
    post_reset_remnant: float = 0.0
    # per law key: arrays over samples
    iterations: dict[str, np.ndarray] = field(default_factory=dict)
    converged: dict[str, np.ndarray] = field(default_factory=dict)
    stop_reason: dict[str, list[str]] = field(default_factory=dict)
    fault: dict[str, list[str]] = field(default_factory=dict)
    final_error: dict[str, np.ndarray] = field(default_factory=dict)
    final_true_error: dict[str, np.ndarray] = field(default_factory=dict)
    max_abs_amplitude: dict[str, np.ndarray] = field(default_factory=dict)
    sample1: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    wall_time_s: float = 0.0


def _sim():
    try:
        from remnant import _sim
    except ImportError as exc:  # pragma: no cover - the package always ships it
        raise StudyError(f"the sim extension remnant._sim is not available ({exc}); reinstall the package") from exc
    return _sim


def load_weights(spec: str, n: int, a_max: float) -> tuple[np.ndarray, dict]:
    """``uniform``, ``gaussian`` or a path to an n x n ``.npy`` / ``.csv`` weight matrix."""
    sim = _sim()
    if spec == "uniform":
        return np.asarray(sim.weights_uniform(n)), {"kind": "uniform", "weight": "1/N"}
    if spec == "gaussian":
        g = GAUSSIAN_DEFAULT
        W = sim.weights_gaussian(n, a_max, g["mu"], g["s_w"], g["s_c"])
        return np.asarray(W), {"kind": "gaussian", **g}
    path = Path(spec)
    if not path.is_file():
        raise StudyError(f"--weights: no such file: {spec} (use uniform, gaussian or a .npy/.csv file)")
    W = _load_weight_file(path, n)
    if not W.sum() > 0:
        raise StudyError(f"--weights {spec}: all weights are zero")
    return W, {"kind": "file", "path": str(path), "sum": float(W.sum())}


def _load_weight_file(path: Path, n: int) -> np.ndarray:
    """The sim's loader (remnant.weights: .npy, else CSV; checked), numpy as a fallback."""
    try:
        from remnant.weights import load_weights as sim_load
    except ImportError:  # pragma: no cover - the package ships remnant.weights
        sim_load = None
    if sim_load is not None:
        try:
            return np.asarray(sim_load(path, n=n), dtype=float)
        except ValueError as exc:  # WeightsError: missing, unreadable or failing a check
            raise StudyError(f"--weights: {exc}") from None
    try:
        if path.suffix.lower() == ".npy":
            W = np.asarray(np.load(path, allow_pickle=False), dtype=float)
        else:
            W = np.loadtxt(path, delimiter=",", dtype=float, ndmin=2)
    except (ValueError, OSError) as exc:
        raise StudyError(f"--weights {path}: cannot read a weight matrix ({exc})") from None
    if W.ndim != 2 or W.shape[0] != W.shape[1]:
        raise StudyError(f"--weights {path}: expected a square (n, n) matrix, got shape {W.shape}")
    if W.shape[0] != n:
        raise StudyError(f"--weights {path}: expected shape ({n}, {n}) (--n), got {W.shape}")
    if not np.all(np.isfinite(W)):
        raise StudyError(f"--weights {path}: the matrix has NaN or infinite entries")
    if np.any(W < 0):
        raise StudyError(f"--weights {path}: negative weights (the remnant curve must be monotone)")
    if np.any(np.triu(W, 1) != 0):
        raise StudyError(f"--weights {path}: entries above the diagonal (beta > alpha) must be 0")
    return W


def build_plant(cfg: StudyConfig):
    """The plant operator and a description of its weights."""
    sim = _sim()
    W, info = load_weights(cfg.weights, cfg.n, cfg.a_max)
    plant = sim.FastPreisach(W, cfg.a_max, thresholds="centres")
    plant.set_random_interface(cfg.seed, cfg.interface_depth)
    return plant, info


def build_model(cfg: StudyConfig, plant):
    """The laws' model: the plant itself, or an operator with the weights named by cfg.model."""
    if cfg.model == "plant":
        return plant, {"kind": "plant"}
    sim = _sim()
    try:
        W, info = load_weights(cfg.model, cfg.n, cfg.a_max)
    except StudyError as exc:
        raise StudyError(str(exc).replace("--weights", "--model")) from None
    model = sim.FastPreisach(W, cfg.a_max, thresholds="centres")
    return model, info


def law_specs(lam_max: float, fractions: tuple[float, ...] = DEFAULT_GAIN_FRACTIONS) -> list[LawSpec]:
    specs = []
    for f in fractions:
        specs.append(
            LawSpec(
                key=f"baseline_{f:g}",
                label=f"baseline {f:g}·λmax",
                kind="BASELINE",
                lam=f * lam_max,
                fraction=f,
                note=(
                    f"A_{{k+1}} = A_k - lambda e_k, lambda = {f:g} * lambda_max = {f * lam_max:.4g} V; "
                    f"linear contraction per step where the slope is s: |1 - lambda s| "
                    f"(worst case at the max slope: {abs(1 - 2 * f):.2f})"
                ),
            )
        )
    specs.append(LawSpec("secant", "secant (paper)", "SECANT", note="A_0 = 50, A_1 = 100, no safeguards"))
    specs.append(LawSpec("newton", "Newton", "NEWTON", note="A_0 = 50, model slope rho'(A_k)"))
    specs.append(
        LawSpec(
            "safe_secant",
            "safeguarded secant",
            "SAFE_SECANT",
            note="A_1 = rho^-1(y_d) from the model, bracket + model-slope/bisection fallback, hold",
        )
    )
    return specs


def _law_config(sim, cfg: StudyConfig, spec: LawSpec):
    return sim.LawConfig(
        kind=getattr(sim.LawKind, spec.kind),
        tol=cfg.tol,
        max_iter=cfg.max_iter,
        a_max=cfg.a_max,
        lambda_=spec.lam,
        a0=cfg.a0,
        a1=cfg.a1,
        noise_floor=cfg.noise_floor_sigmas * cfg.noise,
    )


def run_study(cfg: StudyConfig, progress: Callable[[int, int], None] | None = None) -> StudyResult:
    """Run every law on every target. progress(done, total) is called after each run."""
    cfg.validate()
    sim = _sim()
    t0 = time.perf_counter()
    plant, winfo = build_plant(cfg)
    model, minfo = build_model(cfg, plant)

    rng = np.random.default_rng(cfg.seed)
    targets = rng.normal(cfg.target_mean, cfg.target_std, size=cfg.samples)

    post_reset = model.remnant(0.0, -1)  # the side is the model's decision (as in the laws)
    reset_sign = np.where(targets >= post_reset, -1, 1)
    levels = {s: np.asarray(plant.reachable_levels(s), dtype=float) for s in (-1, 1)}
    dist = np.array([np.min(np.abs(levels[int(s)] - y)) for y, s in zip(targets, reset_sign)])

    lam_max = float(model.lambda_max(-1))
    grid_h = 2 * cfg.a_max / cfg.n
    centres = -cfg.a_max + (np.arange(cfg.n) + 0.5) * grid_h
    slopes = np.array([model.slope(a, -1) for a in centres[centres > 0]])
    specs = law_specs(lam_max, tuple(cfg.gain_fractions))

    res = StudyResult(
        config=cfg,
        laws=specs,
        targets=targets,
        distance_to_reachable=dist,
        reset_sign=reset_sign,
        lambda_max=lam_max,
        max_slope=float(slopes.max()),
        slope_range=(float(slopes.min()), float(slopes.max())),
        weights_info=winfo,
        model_info=minfo,
        post_reset_remnant=float(post_reset),
    )
    total = cfg.samples * len(specs)
    done = 0
    for spec in specs:
        res.iterations[spec.key] = np.zeros(cfg.samples, dtype=int)
        res.converged[spec.key] = np.zeros(cfg.samples, dtype=bool)
        res.stop_reason[spec.key] = []
        res.fault[spec.key] = []
        res.final_error[spec.key] = np.zeros(cfg.samples)
        res.final_true_error[spec.key] = np.zeros(cfg.samples)
        res.max_abs_amplitude[spec.key] = np.zeros(cfg.samples)
    configs = {spec.key: _law_config(sim, cfg, spec) for spec in specs}
    for i, y_d in enumerate(targets):
        noise_seed = (cfg.seed * 1_000_003 + i) & 0xFFFFFFFFFFFF
        for spec in specs:
            r = sim.run_on_operator(configs[spec.key], plant, model, float(y_d), cfg.noise, noise_seed)
            k = spec.key
            res.iterations[k][i] = r.iterations
            res.converged[k][i] = r.converged
            res.stop_reason[k].append(r.stop_reason.name)
            res.fault[k].append(r.fault.name)
            res.final_error[k][i] = r.final_error
            res.final_true_error[k][i] = r.final_true_error
            res.max_abs_amplitude[k][i] = r.max_abs_amplitude
            if i == 0:
                res.sample1[k] = {
                    "A": r.A.tolist(),
                    "y": r.y.tolist(),
                    "e": r.e.tolist(),
                    "y_true": r.y_true.tolist(),
                    "step": [sim.StepKind(int(s)).name for s in r.step],
                }
            done += 1
            if progress is not None:
                progress(done, total)
    res.wall_time_s = time.perf_counter() - t0
    return res


def summary(res: StudyResult) -> dict[str, dict]:
    """Per law: iteration stats over converged runs, failures by reason, final |e|."""
    out = {}
    for spec in res.laws:
        k = spec.key
        conv = res.converged[k]
        its = res.iterations[k][conv]
        reasons: dict[str, int] = {}
        for ok, sr, fl in zip(conv, res.stop_reason[k], res.fault[k]):
            if not ok:
                name = sr if fl == "NONE" else f"{sr}:{fl}"
                reasons[name] = reasons.get(name, 0) + 1
        fe = np.abs(res.final_error[k])
        fte = np.abs(res.final_true_error[k])
        reachable = res.distance_to_reachable <= res.config.tol
        out[k] = {
            "label": spec.label,
            "converged": int(conv.sum()),
            "failures": int((~conv).sum()),
            "failure_reasons": reasons,
            "failures_on_reachable_targets": int((~conv & reachable).sum()),
            "iterations_median": float(np.median(its)) if its.size else None,
            "iterations_mean": float(its.mean()) if its.size else None,
            "iterations_max": int(its.max()) if its.size else None,
            "iterations_min": int(its.min()) if its.size else None,
            "final_abs_error_median": float(np.nanmedian(fe)),
            "final_abs_error_max": float(np.nanmax(fe)),
            "final_true_abs_error_median": float(np.nanmedian(fte)),
            "final_true_abs_error_max": float(np.nanmax(fte)),
            "max_abs_amplitude": float(np.max(res.max_abs_amplitude[k])),
        }
    return out


def to_json(res: StudyResult) -> dict:
    cfg = res.config
    unreachable = [
        {"sample": int(i), "y_d": float(res.targets[i]), "distance": float(res.distance_to_reachable[i])}
        for i in np.flatnonzero(res.distance_to_reachable > cfg.tol)
    ]
    return {
        "config": {**asdict(cfg), "gain_fractions": list(cfg.gain_fractions), "relays": cfg.n * (cfg.n + 1) // 2},
        "weights": res.weights_info,
        "model": res.model_info,
        "iteration_definition": ITERATION_DEFINITION,
        "per_sample_note": (
            "iterations of a run that did not converge = the measurements it made (its stop_reason says "
            "why it stopped); final_error = e of the last measurement (as read, with noise), "
            "final_true_error = the plant's noise-free remnant minus y_d at the last measurement"
        ),
        "plant": {
            "thresholds": "centres",
            "post_reset_remnant": res.post_reset_remnant,
            "lambda_max_V": res.lambda_max,
            "max_slope_per_V": res.max_slope,
            "slope_range_per_V": list(res.slope_range),
            "noise_floor_safe_secant": cfg.noise_floor_sigmas * cfg.noise,
        },
        "gains": {
            "rule": (
                "baseline gains are fractions of lambda_max = 2 / max rho' (the stability bound of "
                "A_{k+1} = A_k - lambda e_k on a monotone curve); 0.5 lambda_max is dead-beat where "
                "rho' is maximal, so 0.1 (slow), 0.25 (medium) and 0.45 (fast, still under the "
                "dead-beat gain so the error keeps its sign) span the useful range"
            ),
            "laws": [asdict(s) for s in res.laws],
        },
        "targets": res.targets.tolist(),
        "reset_sign": res.reset_sign.tolist(),
        "distance_to_reachable": res.distance_to_reachable.tolist(),
        "targets_farther_than_tol_from_every_level": unreachable,
        "summary": summary(res),
        "per_sample": {
            spec.key: {
                "iterations": res.iterations[spec.key].tolist(),
                "converged": res.converged[spec.key].tolist(),
                "stop_reason": res.stop_reason[spec.key],
                "fault": res.fault[spec.key],
                "final_error": res.final_error[spec.key].tolist(),
                "final_true_error": res.final_true_error[spec.key].tolist(),
                "max_abs_amplitude": res.max_abs_amplitude[spec.key].tolist(),
            }
            for spec in res.laws
        },
        "sample1": {"y_d": float(res.targets[0]), "histories": res.sample1},
        "wall_time_s": res.wall_time_s,
    }
