// Python bindings of the update laws (sim/include/remnant/sim/laws.hpp), part of remnant._sim.
//
//   LawKind, LawState, StopReason, Fault, Action, StepKind    enums (values as on the wire)
//   LawConfig(kind=..., tol=..., ...)                          keyword-only, all fields rw
//   Law(config, model=None): start(y_d) -> Decision, update(y) -> Decision
//   run(config, measure, y_d, model=None) -> RunResult         measure(A, reset_sign) -> y
//   run_on_operator(config, plant, model, y_d, noise_sigma=0, seed=0) -> RunResult
//   AnalyticModel(a_max, y0, span, shape="linear", curvature=2, levels=0)
//
// A "model" is any RemnantModel known here: FastPreisach, BrutePreisach (bound by the sim's
// own bindings) or AnalyticModel; None where the law needs none (BASELINE, SECANT).
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/function.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <cmath>
#include <string>

#include "remnant/sim/brute_preisach.hpp"
#include "remnant/sim/fast_preisach.hpp"
#include "remnant/sim/laws.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using namespace remnant::sim;

namespace {

const RemnantModel *as_model(nb::handle h) {
    if (h.is_none()) return nullptr;
    AnalyticModel *am = nullptr;
    if (nb::try_cast<AnalyticModel *>(h, am) && am) return am;
    FastPreisach *fp = nullptr;
    if (nb::try_cast<FastPreisach *>(h, fp) && fp) return fp;
    BrutePreisach *bp = nullptr;
    if (nb::try_cast<BrutePreisach *>(h, bp) && bp) return bp;
    throw nb::type_error("model must be None, a FastPreisach, a BrutePreisach or an AnalyticModel");
}

nb::ndarray<nb::numpy, double, nb::ndim<1>> to_numpy(const std::vector<double> &v) {
    auto *data = new double[v.size() ? v.size() : 1];
    std::copy(v.begin(), v.end(), data);
    nb::capsule owner(data, [](void *p) noexcept { delete[] static_cast<double *>(p); });
    return nb::ndarray<nb::numpy, double, nb::ndim<1>>(data, {v.size()}, owner);
}
nb::ndarray<nb::numpy, int, nb::ndim<1>> to_numpy(const std::vector<int> &v) {
    auto *data = new int[v.size() ? v.size() : 1];
    std::copy(v.begin(), v.end(), data);
    nb::capsule owner(data, [](void *p) noexcept { delete[] static_cast<int *>(p); });
    return nb::ndarray<nb::numpy, int, nb::ndim<1>>(data, {v.size()}, owner);
}

AnalyticModel::Shape parse_shape(const std::string &s) {
    if (s == "linear") return AnalyticModel::Shape::LINEAR;
    if (s == "tanh") return AnalyticModel::Shape::TANH;
    throw nb::value_error("shape must be 'linear' or 'tanh'");
}

std::string config_repr(const LawConfig &c) {
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  "LawConfig(kind=%s, tol=%g, reengage=%g, max_iter=%d, a_max=%g, lambda_=%g, a0=%g, "
                  "a1=%g, noise_floor=%g, a_resolution=%g, slope_min=%g, reset_sign=%d, keep_running=%s)",
                  to_string(c.kind), c.tol, c.reengage, c.max_iter, c.a_max, c.lambda, c.a0, c.a1,
                  c.noise_floor, c.a_resolution, c.slope_min, c.reset_sign, c.keep_running ? "True" : "False");
    return buf;
}

}  // namespace

void bind_laws(nb::module_ &m) {
    nb::enum_<LawKind>(m, "LawKind", "Update law (wire numbers)")
        .value("BASELINE", LawKind::BASELINE)
        .value("NEWTON", LawKind::NEWTON)
        .value("SECANT", LawKind::SECANT)
        .value("SAFE_SECANT", LawKind::SAFE_SECANT);
    nb::enum_<LawState>(m, "LawState")
        .value("IDLE", LawState::IDLE)
        .value("ACTIVE", LawState::ACTIVE)
        .value("HOLD", LawState::HOLD)
        .value("FAULT", LawState::FAULT);
    nb::enum_<StopReason>(m, "StopReason")
        .value("NONE", StopReason::NONE)
        .value("CONVERGED", StopReason::CONVERGED)
        .value("ITERATION_CAP", StopReason::ITERATION_CAP)
        .value("UNREACHABLE", StopReason::UNREACHABLE)
        .value("FAULT", StopReason::FAULT)
        .value("STOPPED", StopReason::STOPPED);
    nb::enum_<Fault>(m, "Fault")
        .value("NONE", Fault::NONE)
        .value("BAD_CONFIG", Fault::BAD_CONFIG)
        .value("NO_MODEL", Fault::NO_MODEL)
        .value("SLOPE_NOT_POSITIVE", Fault::SLOPE_NOT_POSITIVE)
        .value("ZERO_DENOMINATOR", Fault::ZERO_DENOMINATOR)
        .value("NOT_FINITE", Fault::NOT_FINITE)
        .value("BAD_MEASUREMENT", Fault::BAD_MEASUREMENT)
        .value("NOT_STARTED", Fault::NOT_STARTED);
    nb::enum_<Action>(m, "Action")
        .value("PULSE", Action::PULSE)
        .value("MEASURE", Action::MEASURE)
        .value("NONE", Action::NONE);
    nb::enum_<StepKind>(m, "StepKind")
        .value("NONE", StepKind::NONE)
        .value("INITIAL", StepKind::INITIAL)
        .value("FORMULA", StepKind::FORMULA)
        .value("SECANT", StepKind::SECANT)
        .value("MODEL_SLOPE", StepKind::MODEL_SLOPE)
        .value("BISECTION", StepKind::BISECTION)
        .value("HOLD", StepKind::HOLD);

    nb::class_<LawConfig>(m, "LawConfig", "Configuration shared by all laws (laws.hpp)")
        .def(
            "__init__",
            [](LawConfig *self, LawKind kind, double tol, double reengage, int max_iter, double a_max,
               double lambda, double a0, double a1, double noise_floor, double a_resolution,
               double slope_min, int reset_sign, bool keep_running, int fallback) {
                new (self) LawConfig();
                self->kind = kind;
                self->tol = tol;
                self->reengage = reengage;
                self->max_iter = max_iter;
                self->a_max = a_max;
                self->lambda = lambda;
                self->a0 = a0;
                self->a1 = a1;
                self->noise_floor = noise_floor;
                self->a_resolution = a_resolution;
                self->slope_min = slope_min;
                self->reset_sign = reset_sign;
                self->keep_running = keep_running;
                self->fallback = fallback;
            },
            nb::kw_only(), "kind"_a = LawKind::SAFE_SECANT, "tol"_a = 1e-3, "reengage"_a = 0.0,
            "max_iter"_a = 100, "a_max"_a = 400.0, "lambda_"_a = 0.0, "a0"_a = 50.0, "a1"_a = 100.0,
            "noise_floor"_a = 0.0, "a_resolution"_a = 1e-3, "slope_min"_a = 1e-12, "reset_sign"_a = 0,
            "keep_running"_a = false, "fallback"_a = 0)
        .def_rw("kind", &LawConfig::kind)
        .def_rw("tol", &LawConfig::tol)
        .def_rw("reengage", &LawConfig::reengage)
        .def_rw("max_iter", &LawConfig::max_iter)
        .def_rw("a_max", &LawConfig::a_max)
        .def_rw("lambda_", &LawConfig::lambda)
        .def_rw("a0", &LawConfig::a0)
        .def_rw("a1", &LawConfig::a1)
        .def_rw("noise_floor", &LawConfig::noise_floor)
        .def_rw("a_resolution", &LawConfig::a_resolution)
        .def_rw("slope_min", &LawConfig::slope_min)
        .def_rw("reset_sign", &LawConfig::reset_sign)
        .def_rw("keep_running", &LawConfig::keep_running)
        .def_rw("fallback", &LawConfig::fallback)
        .def("reengage_band", &LawConfig::reengage_band)
        .def("validate", &LawConfig::validate)
        .def("copy", [](const LawConfig &c) { return LawConfig(c); })
        .def("__repr__", &config_repr);

    nb::class_<Decision>(m, "Decision")
        .def_ro("action", &Decision::action)
        .def_ro("amplitude", &Decision::amplitude)
        .def_ro("reset_sign", &Decision::reset_sign)
        .def_ro("state", &Decision::state)
        .def_ro("stop_reason", &Decision::stop_reason)
        .def_ro("fault", &Decision::fault)
        .def_ro("step", &Decision::step)
        .def_ro("error", &Decision::error)
        .def_ro("measurements", &Decision::measurements)
        .def_ro("clamped", &Decision::clamped)
        .def_ro("iteration", &Decision::iteration)
        .def("__repr__", [](const Decision &d) {
            char buf[256];
            std::snprintf(buf, sizeof buf,
                          "Decision(action=%d, amplitude=%.9g, reset_sign=%d, state=%s, stop_reason=%s, "
                          "fault=%s, step=%s, error=%.6g, measurements=%d)",
                          static_cast<int>(d.action), d.amplitude, d.reset_sign, to_string(d.state),
                          to_string(d.stop_reason), to_string(d.fault), to_string(d.step), d.error,
                          d.measurements);
            return std::string(buf);
        });

    nb::class_<Law>(m, "Law", "One law stepping one channel: start(y_d), then update(y) per measurement")
        .def(
            "__init__",
            [](Law *self, const LawConfig &cfg, nb::handle model) { new (self) Law(cfg, as_model(model)); },
            "config"_a, "model"_a = nb::none(), nb::keep_alive<1, 3>())
        .def("start", &Law::start, "y_d"_a)
        .def("update", &Law::update, "y"_a)
        .def_prop_ro("config", &Law::config)
        .def_prop_ro("state", &Law::state)
        .def_prop_ro("stop_reason", &Law::stop_reason)
        .def_prop_ro("fault", &Law::fault)
        .def_prop_ro("reset_sign", &Law::reset_sign)
        .def_prop_ro("target", &Law::target)
        .def_prop_ro("amplitude", &Law::amplitude)
        .def_prop_ro("measurements", &Law::measurements)
        .def_prop_ro("bracket", [](const Law &l) { return nb::make_tuple(l.bracket_lo(), l.bracket_hi()); })
        .def_prop_ro("best_amplitude", &Law::best_amplitude)
        .def_prop_ro("best_error", &Law::best_error)
        .def_prop_ro("clamps", &Law::clamps)
        .def_prop_ro("learned_gain", &Law::learned_gain);

    nb::class_<RunResult>(m, "RunResult", "History and outcome of one run (one entry per measurement)")
        .def_prop_ro("A", [](const RunResult &r) { return to_numpy(r.A); }, nb::rv_policy::move)
        .def_prop_ro("y", [](const RunResult &r) { return to_numpy(r.y); }, nb::rv_policy::move)
        .def_prop_ro("e", [](const RunResult &r) { return to_numpy(r.e); }, nb::rv_policy::move)
        .def_prop_ro("y_true", [](const RunResult &r) { return to_numpy(r.y_true); }, nb::rv_policy::move)
        .def_prop_ro("step", [](const RunResult &r) { return to_numpy(r.step); }, nb::rv_policy::move)
        .def_prop_ro("pulsed", [](const RunResult &r) { return to_numpy(r.pulsed); }, nb::rv_policy::move)
        .def_ro("iterations", &RunResult::iterations)
        .def_ro("converged", &RunResult::converged)
        .def_ro("measurements", &RunResult::measurements)
        .def_ro("stop_reason", &RunResult::stop_reason)
        .def_ro("fault", &RunResult::fault)
        .def_ro("final_state", &RunResult::final_state)
        .def_ro("reset_sign", &RunResult::reset_sign)
        .def_ro("final_error", &RunResult::final_error)
        .def_ro("final_true_error", &RunResult::final_true_error)
        .def_ro("best_error", &RunResult::best_error)
        .def_ro("final_amplitude", &RunResult::final_amplitude)
        .def_ro("max_abs_amplitude", &RunResult::max_abs_amplitude)
        .def_ro("clamps", &RunResult::clamps)
        .def("__repr__", [](const RunResult &r) {
            char buf[256];
            std::snprintf(buf, sizeof buf,
                          "RunResult(stop_reason=%s, fault=%s, iterations=%d, measurements=%d, "
                          "final_error=%.6g, final_amplitude=%.9g)",
                          to_string(r.stop_reason), to_string(r.fault), r.iterations, r.measurements,
                          r.final_error, r.final_amplitude);
            return std::string(buf);
        });

    m.def(
        "run",
        [](const LawConfig &cfg, nb::callable measure, double y_d, nb::handle model) {
            const RemnantModel *mod = as_model(model);
            MeasureFn fn = [&measure](double A, int s, bool) {
                const double y = nb::cast<double>(measure(A, s));
                return Measurement{y, std::nan("")};
            };
            return run(cfg, mod, fn, y_d);
        },
        "config"_a, "measure"_a, "y_d"_a, "model"_a = nb::none(),
        "Run a law with measure(A, reset_sign) -> y (a reset, the pulse to A and a reading; while\n"
        "holding it is called again with the held amplitude). Returns a RunResult.");

    m.def(
        "run_on_operator",
        [](const LawConfig &cfg, nb::handle plant, nb::handle model, double y_d, double noise_sigma,
           std::uint64_t seed) {
            if (!(noise_sigma >= 0.0) || !std::isfinite(noise_sigma))
                throw nb::value_error("noise_sigma must be finite and >= 0");
            const RemnantModel *mod = as_model(model);
            FastPreisach *fp = nullptr;
            if (nb::try_cast<FastPreisach *>(plant, fp) && fp) {
                nb::gil_scoped_release release;
                return run_on_operator(cfg, *fp, mod, y_d, noise_sigma, seed);
            }
            BrutePreisach *bp = nullptr;
            if (nb::try_cast<BrutePreisach *>(plant, bp) && bp) {
                nb::gil_scoped_release release;
                return run_on_operator(cfg, *bp, mod, y_d, noise_sigma, seed);
            }
            throw nb::type_error("plant must be a FastPreisach or a BrutePreisach");
        },
        "config"_a, "plant"_a, "model"_a, "y_d"_a, "noise_sigma"_a = 0.0, "seed"_a = 0,
        "Run a law on a copy of the plant operator: each pulse applies reset_sign*a_max, A, 0 and\n"
        "reads output() + N(0, noise_sigma^2); holds read again without a pulse. The model (rho',\n"
        "rho^-1, side) may be another operator (mismatch) or None for BASELINE / SECANT.");

    nb::class_<AnalyticModel>(m, "AnalyticModel",
                              "Analytic remnant curve rho(A,-1) = y0 + span*g(A/a_max), g linear or tanh; "
                              "rho(A,+1) = -rho(-A,-1); levels > 0 quantizes it like a discretized plant")
        .def(
            "__init__",
            [](AnalyticModel *self, double a_max, double y0, double span, const std::string &shape,
               double curvature, int levels) {
                new (self) AnalyticModel(a_max, y0, span, parse_shape(shape), curvature, levels);
            },
            "a_max"_a, "y0"_a, "span"_a, "shape"_a = "linear", "curvature"_a = 2.0, "levels"_a = 0)
        .def_prop_ro("a_max", &AnalyticModel::a_max)
        .def("rho", &AnalyticModel::rho, "A"_a, "reset_sign"_a = -1)
        .def("remnant", &AnalyticModel::rho, "A"_a, "reset_sign"_a = -1)
        .def("slope", &AnalyticModel::drho, "A"_a, "reset_sign"_a = -1)
        .def("rho_inv", &AnalyticModel::rho_inv, "y"_a, "reset_sign"_a = -1)
        .def("lambda_max", &AnalyticModel::lambda_max, "reset_sign"_a = -1)
        .def("reachable_levels", &AnalyticModel::reachable_levels, "reset_sign"_a = -1);

    nb::enum_<AnalyticModel::Shape>(m, "AnalyticShape")
        .value("LINEAR", AnalyticModel::Shape::LINEAR)
        .value("TANH", AnalyticModel::Shape::TANH);
}
