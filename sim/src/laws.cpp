// Update laws: see remnant/sim/laws.hpp for the contract.
#include "remnant/sim/laws.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace remnant::sim {

namespace {
bool finite(double x) { return std::isfinite(x); }
}  // namespace

// ---- LawConfig ------------------------------------------------------------------------------

Fault LawConfig::validate() const {
    const bool ok =
        finite(tol) && tol > 0.0 && finite(reengage) && reengage_band() >= tol && max_iter >= 1 &&
        finite(a_max) && a_max > 0.0 && finite(a0) && std::fabs(a0) <= a_max && finite(a1) &&
        std::fabs(a1) <= a_max && finite(noise_floor) && noise_floor >= 0.0 &&
        finite(a_resolution) && a_resolution > 0.0 && finite(slope_min) && slope_min >= 0.0 &&
        (reset_sign == -1 || reset_sign == 0 || reset_sign == 1) &&
        (kind != LawKind::BASELINE || (finite(lambda) && lambda > 0.0)) &&
        (kind != LawKind::SECANT || a0 != a1) &&
        (kind == LawKind::BASELINE || kind == LawKind::NEWTON || kind == LawKind::SECANT ||
         kind == LawKind::SAFE_SECANT);
    return ok ? Fault::NONE : Fault::BAD_CONFIG;
}

// ---- Law ------------------------------------------------------------------------------------

Law::Law(const LawConfig &cfg, const RemnantModel *model) : cfg_(cfg), model_(model) {}

Decision Law::decide(Action action, StepKind step, double e) {
    Decision d;
    d.action = action;
    d.amplitude = a_;
    d.reset_sign = side_;
    d.state = state_;
    d.stop_reason = stop_;
    d.fault = fault_;
    d.step = step;
    d.error = e;
    d.measurements = n_meas_;
    d.clamped = clamped_;
    d.iteration = k_;
    return d;
}

Decision Law::stop(StopReason r, Fault f, double e) {
    stop_ = r;
    fault_ = f;
    if (r == StopReason::FAULT) {
        state_ = LawState::FAULT;
    } else {
        state_ = LawState::IDLE;
        a_ = best_a_;  // park at the best amplitude seen
    }
    return decide(Action::NONE, StepKind::NONE, e);
}

Decision Law::start(double y_d) {
    started_ = true;
    y_d_ = y_d;
    n_meas_ = 0;
    n_engaged_ = 0;
    have_prev_ = false;
    best_a_ = 0.0;
    best_e_ = std::numeric_limits<double>::infinity();
    stop_ = StopReason::NONE;
    fault_ = Fault::NONE;
    state_ = LawState::ACTIVE;
    side_ = -1;
    dir_ = 1.0;
    a_ = 0.0;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    if (cfg_.validate() != Fault::NONE || !finite(y_d)) return stop(StopReason::FAULT, Fault::BAD_CONFIG, nan);
    const bool needs_model = cfg_.kind == LawKind::NEWTON || cfg_.kind == LawKind::SAFE_SECANT;
    if (needs_model && model_ == nullptr) return stop(StopReason::FAULT, Fault::NO_MODEL, nan);

    // Side, decided once (laws.hpp).
    if (cfg_.reset_sign != 0) {
        side_ = cfg_.reset_sign;
    } else if (model_ != nullptr) {
        side_ = (y_d >= l_gain_ * model_->rho(0.0, -1)) ? -1 : +1;
    }
    dir_ = -static_cast<double>(side_);
    // Domain of the amplitude on this side: [0, a_max] or [-a_max, 0].
    lo_ = side_ < 0 ? 0.0 : -cfg_.a_max;
    hi_ = side_ < 0 ? cfg_.a_max : 0.0;
    have_lo_ = have_hi_ = flipped_ = local_ = false;
    hold_n_ = 0;
    hold_sum_ = 0.0;
    clamps_ = 0;
    clamped_ = false;
    k_ = 1;

    if (cfg_.kind == LawKind::SAFE_SECANT) {
        const double a = model_->rho_inv(y_d / l_gain_, side_);
        if (!finite(a)) return stop(StopReason::FAULT, Fault::NOT_FINITE, nan);
        a_ = std::clamp(a, lo_, hi_);
    } else {
        a_ = dir_ * std::fabs(cfg_.a0);
    }
    best_a_ = a_;
    return decide(Action::PULSE, StepKind::INITIAL, nan);
}

Decision Law::update(double y) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    if (!started_) {
        Decision d;
        d.state = LawState::FAULT;
        d.stop_reason = StopReason::FAULT;
        d.fault = Fault::NOT_STARTED;
        return d;
    }
    if (state_ == LawState::IDLE || state_ == LawState::FAULT) return decide(Action::NONE, StepKind::NONE, nan);
    // the paper laws have no hold monitoring: once converged they ignore further readings
    if (state_ == LawState::HOLD && cfg_.kind != LawKind::SAFE_SECANT) return decide(Action::NONE, StepKind::HOLD, nan);
    if (!finite(y)) return stop(StopReason::FAULT, Fault::BAD_MEASUREMENT, nan);
    clamped_ = false;
    y_last_ = y;
    if (state_ != LawState::HOLD) learn(a_, y);  // a pulse's reading: a point on the curve
    const double e = y - y_d_;
    ++n_meas_;
    ++n_engaged_;
    if (state_ != LawState::HOLD && std::fabs(e) < best_e_) {
        best_e_ = std::fabs(e);
        best_a_ = a_;
    }
    return cfg_.kind == LawKind::SAFE_SECANT ? update_safe(y, e) : update_paper(y, e);
}

// BASELINE, NEWTON, SECANT: the paper's formulas, no clamping, no bracket.
Decision Law::update_paper(double y, double e) {
    if (!cfg_.keep_running && std::fabs(e) <= cfg_.tol) {
        stop_ = StopReason::CONVERGED;
        state_ = LawState::HOLD;  // the paper laws stop here: no re-engagement
        return decide(Action::NONE, StepKind::HOLD, e);
    }
    if (!cfg_.keep_running && n_engaged_ >= cfg_.max_iter) return stop(StopReason::ITERATION_CAP, Fault::NONE, e);

    double next = a_;
    StepKind step = StepKind::FORMULA;
    switch (cfg_.kind) {
    case LawKind::BASELINE:
        next = a_ - cfg_.lambda * e;
        break;
    case LawKind::NEWTON: {
        const double s = l_gain_ * model_->drho(a_, side_);
        if (!(s > cfg_.slope_min)) return stop(StopReason::FAULT, Fault::SLOPE_NOT_POSITIVE, e);
        next = a_ - e / s;
        break;
    }
    case LawKind::SECANT:
        if (!have_prev_) {
            next = dir_ * std::fabs(cfg_.a1);  // A_1 of the paper
            step = StepKind::INITIAL;
        } else {
            const double den = y - y_prev_;
            if (den == 0.0) return stop(StopReason::FAULT, Fault::ZERO_DENOMINATOR, e);
            next = a_ - (a_ - a_prev_) * e / den;
        }
        break;
    default:
        return stop(StopReason::FAULT, Fault::BAD_CONFIG, e);
    }
    if (!finite(next)) return stop(StopReason::FAULT, Fault::NOT_FINITE, e);
    // as the firmware: clamped to the side's domain (within +-a_max), and reported
    const double c = std::clamp(next, lo_, hi_);
    if (c != next) {
        clamped_ = true;
        ++clamps_;
        // pinned at the end of the side with the error pointing outwards: UNREACHABLE
        if (c == a_) return stop(StopReason::UNREACHABLE, Fault::NONE, e);
    }
    a_prev_ = a_;
    y_prev_ = y;
    have_prev_ = true;
    a_ = c;
    ++k_;
    return decide(Action::PULSE, step, e);
}

// SAFE_SECANT, one measurement (A_k = a_, y_k = y), as firmware/core/src/law_safe_secant.c and
// hold.c (docs/control-laws.md):
//  1. holding: the hold logic (hold_reading) decides to keep holding or to re-engage.
//  2. |e| <= tol -> HOLD (CONVERGED), no pulse; this reading starts the hold's average.
//  3. bracket (rho non-decreasing): |e| > noise_floor moves it: e < 0 -> lo = A_k, e > 0 ->
//     hi = A_k (measured ends).
//  4. measurements since (re)engagement >= max_iter -> ITERATION_CAP (parks at the best).
//  5. the step (safe_step).
Decision Law::update_safe(double y, double e) {
    (void)y;
    if (state_ == LawState::HOLD) return hold_reading(y, e);
    if (std::fabs(e) <= cfg_.tol) {
        state_ = LawState::HOLD;
        stop_ = StopReason::CONVERGED;
        hold_n_ = 1;  // the converging reading is the first of the hold's average
        hold_sum_ = e;
        return decide(Action::MEASURE, StepKind::HOLD, e);
    }
    if (std::fabs(e) > cfg_.noise_floor) {
        if (e < 0.0 && a_ >= lo_) {
            lo_ = a_;
            have_lo_ = true;
        } else if (e > 0.0 && a_ <= hi_) {
            hi_ = a_;
            have_hi_ = true;
        }
    }
    if (n_engaged_ >= cfg_.max_iter) return stop(StopReason::ITERATION_CAP, Fault::NONE, e);
    return safe_step(e);
}

// The other reset sign, afresh (a collapsed bracket: the levels of the sides differ).
void Law::flip_side() {
    side_ = -side_;
    dir_ = -static_cast<double>(side_);
    lo_ = side_ < 0 ? 0.0 : -cfg_.a_max;
    hi_ = side_ < 0 ? cfg_.a_max : 0.0;
    have_lo_ = have_hi_ = have_prev_ = local_ = false;
    flipped_ = true;
}

//  5. next amplitude inside [lo_ok, hi_ok] (a measured end excluded by a_resolution):
//     collapsed (lo_ok > hi_ok): against a local end -> that end back to the side's end; else
//     switch the reset side once (A = rho^-1(y_d) there), then UNREACHABLE;
//     a. secant through the last two points (positive slope, |dy| > noise_floor) if inside;
//     b. model-slope step A_k - e_k / rho'(A_k) if inside (fallback 0);
//     c. halfway from A_k to the bracket end the error points to (the bracket's midpoint when
//        this measurement moved the other end; near A_k after a re-engagement).
Decision Law::safe_step(double e) {
    const double res = cfg_.a_resolution;
    double lo_ok = lo_ + (have_lo_ ? res : 0.0);
    double hi_ok = hi_ - (have_hi_ ? res : 0.0);
    if (lo_ok > hi_ok && local_) {
        local_ = false;
        if (!have_lo_) lo_ = side_ < 0 ? 0.0 : -cfg_.a_max;
        if (!have_hi_) hi_ = side_ < 0 ? cfg_.a_max : 0.0;
        return safe_step(e);
    }
    if (lo_ok > hi_ok) {
        if (flipped_) return stop(StopReason::UNREACHABLE, Fault::NONE, e);
        flip_side();
        const double a = model_->rho_inv(y_d_ / l_gain_, side_);
        if (!finite(a)) return stop(StopReason::FAULT, Fault::NOT_FINITE, e);
        a_ = std::clamp(a, lo_, hi_);
        ++k_;
        return decide(Action::PULSE, StepKind::INITIAL, e);
    }
    const double y = y_last_;
    double next = std::numeric_limits<double>::quiet_NaN();
    StepKind step = StepKind::BISECTION;
    const auto in = [&](double c) { return finite(c) && c >= lo_ok && c <= hi_ok; };
    if (have_prev_ && a_ != a_prev_) {
        const double da = a_ - a_prev_;
        const double dy = y - y_prev_;
        if (std::fabs(dy) > cfg_.noise_floor && (dy > 0.0) == (da > 0.0)) {
            const double c = a_ - da * e / dy;
            if (in(c)) {
                next = c;
                step = StepKind::SECANT;
            }
        }
    }
    if (step == StepKind::BISECTION && cfg_.fallback == 0) {
        const double s = l_gain_ * model_->drho(a_, side_);
        if (s > cfg_.slope_min) {
            const double c = a_ - e / s;
            if (in(c)) {
                next = c;
                step = StepKind::MODEL_SLOPE;
            }
        }
    }
    if (step == StepKind::BISECTION) {
        next = 0.5 * (a_ + (e < 0.0 ? hi_ok : lo_ok));
        if (!in(next)) next = 0.5 * (lo_ok + hi_ok);  // A_k outside (a reading noise contradicted)
    }
    a_prev_ = a_;
    y_prev_ = y;
    have_prev_ = true;
    a_ = next;
    ++k_;
    return decide(Action::PULSE, step, e);
}

// A reading while holding after CONVERGED (firmware: rm_law_hold_reading, hold.c).
Decision Law::hold_reading(double y, double e) {
    (void)y;
    const double sigma = cfg_.noise_floor / 3.0;
    if (std::fabs(e) > cfg_.reengage_band() + 5.0 * sigma) return reengage(e);
    hold_sum_ += e;
    ++hold_n_;
    if (hold_n_ >= 32) {  // the window: old readings fade
        hold_n_ = 16;
        hold_sum_ *= 0.5;
    }
    const double n = hold_n_;
    const double excess = std::fabs(hold_sum_) - n * cfg_.tol;
    if (excess > 0.0 && excess * excess > 4.0 * sigma * sigma * n) return reengage(hold_sum_ / n);
    return decide(Action::MEASURE, StepKind::HOLD, e);
}

// Re-engage from the held amplitude a_ (firmware: rm_law_reengage): k restarts, the held point
// is the best one, a local bracket a_ +- w, w = 4 |e| / rho'(a_) (a_max / 16 on a flat model),
// then the step as if e_est had been measured at a_.
Decision Law::reengage(double e_est) {
    state_ = LawState::ACTIVE;
    stop_ = StopReason::NONE;
    n_engaged_ = 0;  // the re-engaged pulse is the sequence's first (as the firmware's k)
    k_ = 0;
    hold_n_ = 0;
    hold_sum_ = 0.0;
    best_a_ = a_;
    best_e_ = std::fabs(e_est);
    y_last_ = y_d_ + e_est;
    learn(a_, y_last_);  // the held point, its averaged reading (as the firmware's update)
    double w = cfg_.a_max / 16.0;
    const double s = l_gain_ * model_->drho(a_, side_);
    if (s > cfg_.slope_min) w = std::min(cfg_.a_max, 4.0 * std::fabs(e_est) / s);
    w = std::max(w, 8.0 * cfg_.a_resolution);
    const double dlo = side_ < 0 ? 0.0 : -cfg_.a_max, dhi = side_ < 0 ? cfg_.a_max : 0.0;
    lo_ = std::clamp(a_ - w, dlo, dhi);
    hi_ = std::clamp(a_ + w, dlo, dhi);
    have_lo_ = have_hi_ = have_prev_ = flipped_ = false;
    local_ = true;
    if (std::fabs(e_est) <= cfg_.tol) {  // (cannot happen: the hold re-engages beyond tol)
        state_ = LawState::HOLD;
        stop_ = StopReason::CONVERGED;
        return decide(Action::MEASURE, StepKind::HOLD, e_est);
    }
    return update_safe(y_last_, e_est);
}

// The learned gain (firmware/core/include/remnant/learn.h): y = g x over the pulses' points,
// x the model's rho; used while it explains them.
void Law::learn(double A, double y) {
    if (model_ == nullptr) return;
    const double x = model_->rho(A, side_);
    if (!finite(x) || std::fabs(x) < 1.0 / 16.0) return;
    if (l_n_ >= 32) {
        l_sxy_ *= 0.5;
        l_sxx_ *= 0.5;
        l_syy_ *= 0.5;
        l_n_ = 16;
    }
    l_sxy_ += x * y;
    l_sxx_ += x * x;
    l_syy_ += y * y;
    ++l_n_;
    l_gain_ = 1.0;
    if (l_sxx_ < 1.0 / 256.0) return;
    const double g = l_sxy_ / l_sxx_;
    if (g >= 0.5 && g <= 2.0 && (l_syy_ - g * l_sxy_) * 1000.0 <= l_syy_) l_gain_ = g;
}

// ---- run ------------------------------------------------------------------------------------

RunResult run(const LawConfig &cfg, const RemnantModel *model, const MeasureFn &measure, double y_d) {
    Law law(cfg, model);
    RunResult r;
    Decision d = law.start(y_d);
    r.reset_sign = law.reset_sign();
    double best = std::numeric_limits<double>::infinity();
    while (d.action != Action::NONE && r.measurements < cfg.max_iter) {
        const bool pulse = d.action == Action::PULSE;
        const double a = d.amplitude;
        r.max_abs_amplitude = std::max(r.max_abs_amplitude, std::fabs(a));
        const Measurement m = measure(a, d.reset_sign, pulse);
        r.A.push_back(a);
        r.y.push_back(m.y);
        r.e.push_back(m.y - y_d);
        r.y_true.push_back(m.y_true);
        r.step.push_back(static_cast<int>(d.step));
        r.pulsed.push_back(pulse ? 1 : 0);
        ++r.measurements;
        const double ae = std::fabs(m.y - y_d);
        best = std::min(best, ae);
        if (!r.converged && ae <= cfg.tol) {
            r.converged = true;
            r.iterations = r.measurements;
        }
        d = law.update(m.y);
        if (!cfg.keep_running && d.stop_reason == StopReason::CONVERGED) break;
    }
    if (!r.converged) r.iterations = r.measurements;
    r.fault = law.fault();
    r.clamps = law.clamps();
    r.final_state = law.state();
    r.stop_reason = law.stop_reason();
    if (r.stop_reason == StopReason::NONE) {
        // ran out of measurements while active (keep_running, or the cap hit in run())
        r.stop_reason = (!r.e.empty() && std::fabs(r.e.back()) <= cfg.tol) ? StopReason::CONVERGED
                                                                          : StopReason::ITERATION_CAP;
    }
    if (!r.e.empty()) {
        r.final_error = r.e.back();
        r.final_true_error = r.y_true.back() - y_d;
        r.final_amplitude = r.A.back();
        r.best_error = best;
    }
    return r;
}

// ---- AnalyticModel --------------------------------------------------------------------------

AnalyticModel::AnalyticModel(double a_max, double y0, double span, Shape shape, double curvature,
                             int levels)
    : a_max_(a_max), y0_(y0), span_(span), shape_(shape), k_(curvature), levels_(levels) {
    if (!(a_max > 0.0) || !(span > 0.0) || levels < 0 || (shape == Shape::TANH && !(curvature > 0.0)))
        throw std::invalid_argument("AnalyticModel: need a_max > 0, span > 0, levels >= 0, curvature > 0");
}

double AnalyticModel::g(double x) const {
    x = std::clamp(x, 0.0, 1.0);
    return shape_ == Shape::LINEAR ? x : std::tanh(k_ * x) / std::tanh(k_);
}
double AnalyticModel::dg(double x) const {
    if (x < 0.0 || x > 1.0) return 0.0;
    if (shape_ == Shape::LINEAR) return 1.0;
    const double c = std::cosh(k_ * x);
    return k_ / (c * c * std::tanh(k_));
}
double AnalyticModel::g_inv(double v) const {
    v = std::clamp(v, 0.0, 1.0);
    return shape_ == Shape::LINEAR ? v : std::atanh(v * std::tanh(k_)) / k_;
}

double AnalyticModel::smooth(double A) const { return y0_ + span_ * g(A / a_max_); }

double AnalyticModel::rho(double A, int reset_sign) const {
    if (reset_sign > 0) return -rho(-A, -1);
    if (levels_ == 0) return smooth(A);
    // m thresholds (i + 1/2) a_max / levels strictly below A
    const double h = a_max_ / levels_;
    const double m = std::clamp(std::ceil(A / h - 0.5), 0.0, static_cast<double>(levels_));
    return y0_ + span_ * g(m / levels_);
}

double AnalyticModel::drho(double A, int reset_sign) const {
    if (reset_sign > 0) return drho(-A, -1);
    return span_ * dg(A / a_max_) / a_max_;
}

double AnalyticModel::rho_inv(double y, int reset_sign) const {
    if (reset_sign > 0) return -rho_inv(-y, -1);
    const double x = g_inv((y - y0_) / span_);
    if (levels_ == 0) return x * a_max_;
    // nearest level, at the centre of its flat piece
    double best_m = 0.0, best_d = std::numeric_limits<double>::infinity();
    for (int m = 0; m <= levels_; ++m) {
        const double d = std::fabs(y0_ + span_ * g(static_cast<double>(m) / levels_) - y);
        if (d < best_d) {
            best_d = d;
            best_m = m;
        }
    }
    return std::min(best_m * a_max_ / levels_, a_max_);
}

double AnalyticModel::lambda_max(int) const {
    const double smax = span_ * (shape_ == Shape::LINEAR ? 1.0 : dg(0.0)) / a_max_;
    return 2.0 / smax;
}

std::vector<double> AnalyticModel::reachable_levels(int reset_sign) const {
    std::vector<double> out;
    if (levels_ == 0) {
        out = {rho(0.0, reset_sign), rho(reset_sign < 0 ? a_max_ : -a_max_, reset_sign)};
    } else {
        for (int m = 0; m <= levels_; ++m) out.push_back(y0_ + span_ * g(static_cast<double>(m) / levels_));
        if (reset_sign > 0)
            for (double &v : out) v = -v;
    }
    std::sort(out.begin(), out.end());
    return out;
}

// ---- names ----------------------------------------------------------------------------------

const char *to_string(LawKind k) {
    switch (k) {
    case LawKind::BASELINE: return "BASELINE";
    case LawKind::NEWTON: return "NEWTON";
    case LawKind::SECANT: return "SECANT";
    case LawKind::SAFE_SECANT: return "SAFE_SECANT";
    }
    return "?";
}
const char *to_string(StopReason r) {
    switch (r) {
    case StopReason::NONE: return "NONE";
    case StopReason::CONVERGED: return "CONVERGED";
    case StopReason::ITERATION_CAP: return "ITERATION_CAP";
    case StopReason::UNREACHABLE: return "UNREACHABLE";
    case StopReason::FAULT: return "FAULT";
    case StopReason::STOPPED: return "STOPPED";
    }
    return "?";
}
const char *to_string(Fault f) {
    switch (f) {
    case Fault::NONE: return "NONE";
    case Fault::BAD_CONFIG: return "BAD_CONFIG";
    case Fault::NO_MODEL: return "NO_MODEL";
    case Fault::SLOPE_NOT_POSITIVE: return "SLOPE_NOT_POSITIVE";
    case Fault::ZERO_DENOMINATOR: return "ZERO_DENOMINATOR";
    case Fault::NOT_FINITE: return "NOT_FINITE";
    case Fault::BAD_MEASUREMENT: return "BAD_MEASUREMENT";
    case Fault::NOT_STARTED: return "NOT_STARTED";
    }
    return "?";
}
const char *to_string(StepKind s) {
    switch (s) {
    case StepKind::NONE: return "NONE";
    case StepKind::INITIAL: return "INITIAL";
    case StepKind::FORMULA: return "FORMULA";
    case StepKind::SECANT: return "SECANT";
    case StepKind::MODEL_SLOPE: return "MODEL_SLOPE";
    case StepKind::BISECTION: return "BISECTION";
    case StepKind::HOLD: return "HOLD";
    }
    return "?";
}
const char *to_string(LawState s) {
    switch (s) {
    case LawState::IDLE: return "IDLE";
    case LawState::ACTIVE: return "ACTIVE";
    case LawState::HOLD: return "HOLD";
    case LawState::FAULT: return "FAULT";
    }
    return "?";
}

}  // namespace remnant::sim
