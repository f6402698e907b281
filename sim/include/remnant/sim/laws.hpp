// Iterative remnant-control update laws: the double-precision reference of the firmware's laws.
//
// One channel, one target y_d. Each iteration k the channel gets a reset pulse to
// reset_sign * a_max, back to 0, then a pulse 0 -> A_k -> 0, and the sensor reads the remnant
// y_k (normalized units). The error is e_k = y_k - y_d. A law is a small stepper:
//
//     Law law(cfg, &model);                  // model: rho, rho', rho^-1 (may be null, see below)
//     Decision d = law.start(y_d);           // first command: d.action == PULSE, d.amplitude
//     while (d.action != Action::NONE) {
//         y = (d.action == PULSE) ? pulse_and_measure(d.amplitude, d.reset_sign)
//                                 : measure();          // Action::MEASURE: holding, no pulse
//         d = law.update(y);
//     }
//
// The laws (LawKind; numbers as on the wire, docs/architecture.md):
//  * BASELINE (Vasquez et al.):  A_0 = a0,  A_{k+1} = A_k - lambda e_k.
//  * NEWTON:                     A_0 = a0,  A_{k+1} = A_k - e_k / rho'(A_k)   (model slope).
//      Guard: rho'(A_k) <= slope_min  ->  FAULT (SLOPE_NOT_POSITIVE), never a division.
//  * SECANT (the paper's, no safeguards):  A_0 = a0, A_1 = a1,
//      A_{k+1} = A_k - (A_k - A_{k-1}) e_k / (y_k - y_{k-1}).
//      y_k == y_{k-1} exactly  ->  FAULT (ZERO_DENOMINATOR).  Amplitudes are NOT clamped.
//  * SAFE_SECANT (default, the one the firmware ships), see SafeSecant below.
//
// Side (reset sign), decided once in start(), as in the paper (Sec. IV): the normal reset is to
// -a_max and then A >= 0 raises the remnant from rho(0, -1). A target below that post-reset
// remnant, y_d < rho(0, -1), cannot be reached that way, so the mirrored reset to +a_max is used
// and then A <= 0 lowers the remnant from rho(0, +1). With cfg.reset_sign = 0 (auto) the side is
// taken from the model: -1 if y_d >= rho(0, -1) else +1; without a model it is -1.
// cfg.reset_sign = -1 / +1 forces it. On the mirrored side the start amplitudes are mirrored
// too (-a0, -a1). A target above rho(a_max, -1) (or below rho(-a_max, +1)) is out of range:
// the safeguarded secant then reports UNREACHABLE, the paper laws run into the cap or a fault.
// rho(A, s) is non-decreasing in A on both sides, so every law uses the same signs.
// Note: on a Preisach operator whose thresholds lie inside (-a_max, a_max) (cell centres) the
// full resets wipe the memory, so rho(-a_max, +1) = rho(0, -1) and rho(a_max, -1) = rho(0, +1):
// both sides span the same range and a target below rho(0, -1) is UNREACHABLE on either side;
// the mirrored side matters for models whose two sides differ (e.g. a measured or drifted curve).
//
// SAFE_SECANT and the hold: the same algorithm as the firmware's (firmware/core/src/law_safe_secant.c,
// hold.c), described once in docs/control-laws.md. A_1 = rho^-1(y_d); a bracket [lo, hi] of
// measured points (|e| > noise_floor moves it); the secant step if it lands inside, else the
// model-slope step if inside, else halfway from A_k to the bracket end the error points to; a
// collapsed bracket switches the reset side once, then UNREACHABLE. Holding (SAFE_SECANT; the
// firmware holds every law this way, the paper laws here stop at CONVERGED as in the paper's
// study): readings are averaged; re-engage from the held amplitude
// when the mean exceeds tol by more than 2 sigma / sqrt(n) (sigma = noise_floor / 3) or one
// reading leaves reengage_band + 5 sigma; SAFE_SECANT then uses a local bracket around A.
// All laws: amplitudes clamped to the side's domain (counted in clamps(), Decision::clamped).
// Every pulse's reading teaches the law a gain of its model (learned_gain(), the firmware's
// learn.h), kept across start(): rho, rho' and rho^-1 are the model's times that gain.
//
// Convergence test (all laws): |e_k| <= tol. Iterations are counted as MEASUREMENTS: the
// number of pulses applied and measured, up to and including the first with |e| <= tol
// (a law that hits the target with its first pulse needs 1 iteration). max_iter caps the
// measurements (counted from the start or from the last re-engagement).
//
// Fixed-point port notes: every law keeps O(1) state (two points, a bracket, the best point);
// the only divisions are by (y_k - y_{k-1}) and by the model slope, both guarded; the model
// calls are rho(0, -1) once, rho_inv(y_d) once and drho(A_k) per fallback step (a table
// look-up in firmware).
#pragma once
#include <cstdint>
#include <functional>
#include <limits>
#include <random>
#include <vector>

#include "remnant/sim/remnant_model.hpp"

namespace remnant::sim {

enum class LawKind : int { BASELINE = 0, NEWTON = 1, SECANT = 2, SAFE_SECANT = 3 };

// Channel states of the protocol that a law can be in (the RESET/PULSE/AWAIT states belong to
// the firmware's sequencer, not to the law).
enum class LawState : int { IDLE = 0, ACTIVE = 4, HOLD = 5, FAULT = 6 };

enum class StopReason : int {
    NONE = 0,           // still iterating
    CONVERGED = 1,      // |e| <= tol (the safeguarded secant holds and watches the re-engage band)
    ITERATION_CAP = 2,  // max_iter measurements without |e| <= tol
    UNREACHABLE = 3,    // bracket narrower than a_resolution while |e| > tol: y_d lies between two
                        // reachable levels (discretized plant) or outside the reachable range
    FAULT = 4,          // see Fault
    STOPPED = 5,        // stopped from outside (firmware STOP); not produced by the laws
};

enum class Fault : int {
    NONE = 0,
    BAD_CONFIG = 1,          // see LawConfig::validate
    NO_MODEL = 2,            // NEWTON and SAFE_SECANT need a model
    SLOPE_NOT_POSITIVE = 3,  // NEWTON: rho'(A_k) <= slope_min
    ZERO_DENOMINATOR = 4,    // SECANT: y_k == y_{k-1}
    NOT_FINITE = 5,          // the next amplitude is NaN or infinite
    BAD_MEASUREMENT = 6,     // y is NaN or infinite
    NOT_STARTED = 7,         // update() before start()
};

// What the caller does next.
enum class Action : int {
    PULSE = 0,    // reset, pulse to Decision::amplitude, back to 0, measure, call update()
    MEASURE = 1,  // holding (0 V, no pulse): measure again and call update()
    NONE = 2,     // stopped (see stop_reason); after UNREACHABLE / ITERATION_CAP the channel may
                  // be parked at Decision::amplitude, the best amplitude seen (smallest |e|)
};

// How the amplitude in a Decision was obtained (diagnostics; the firmware reports it in tests).
enum class StepKind : int {
    NONE = 0,
    INITIAL = 1,      // a0 / a1 / rho^-1(y_d)
    FORMULA = 2,      // the paper law's update (BASELINE, NEWTON, SECANT)
    SECANT = 3,       // SAFE_SECANT: secant step accepted
    MODEL_SLOPE = 4,  // SAFE_SECANT: A_k - e_k / rho'(A_k) (no usable secant, or it left the bracket)
    BISECTION = 5,    // SAFE_SECANT: middle of the bracket
    HOLD = 6,         // holding: no pulse
};

struct LawConfig {
    LawKind kind = LawKind::SAFE_SECANT;
    double tol = 1e-3;          // convergence band on |e| (normalized units)
    double reengage = 0.0;      // SAFE_SECANT hold: re-engage when |e| > reengage; <= 0 means 2 tol
    int max_iter = 100;         // measurements before ITERATION_CAP
    double a_max = 400.0;       // V; reset amplitude and SAFE_SECANT amplitude bound
    double lambda = 0.0;        // BASELINE gain, V per normalized unit (> 0)
    double a0 = 50.0;           // V; first amplitude of BASELINE, NEWTON, SECANT
    double a1 = 100.0;          // V; second amplitude of SECANT
    double noise_floor = 0.0;   // SAFE_SECANT: sensor noise level (e.g. 3 sigma): a secant
                                // denominator |y_k - y_{k-1}| <= noise_floor is not used, and a
                                // measurement moves the bracket only when |e| > noise_floor
    double a_resolution = 1e-3; // V; SAFE_SECANT: bracket width below which -> UNREACHABLE
    double slope_min = 1e-12;   // 1/V; model slopes <= slope_min are "not positive"
    int reset_sign = 0;         // 0: from the model (see above), -1 or +1: forced
    int fallback = 0;           // SAFE_SECANT: 0 model slope then bisection, 1 bisection only
                                // (the firmware's RM_FALLBACK_*)
    bool keep_running = false;  // run(): go on for max_iter measurements after convergence:
                                // SAFE_SECANT holds and re-engages, the paper laws (which have
                                // no hold) keep applying their update formula

    double reengage_band() const { return reengage > 0.0 ? reengage : 2.0 * tol; }
    // Fault::NONE or Fault::BAD_CONFIG: tol > 0, reengage_band >= tol, max_iter >= 1,
    // a_max > 0, |a0|, |a1| <= a_max, noise_floor >= 0, a_resolution > 0, slope_min >= 0,
    // reset_sign in {-1, 0, 1}, BASELINE: lambda > 0, SECANT: a0 != a1; all finite.
    Fault validate() const;
};

struct Decision {
    Action action = Action::NONE;
    double amplitude = 0.0;  // V: next pulse (PULSE), held amplitude (MEASURE), park (NONE)
    int reset_sign = -1;
    LawState state = LawState::IDLE;
    StopReason stop_reason = StopReason::NONE;
    Fault fault = Fault::NONE;
    StepKind step = StepKind::NONE;
    double error = std::numeric_limits<double>::quiet_NaN();  // e of the measurement just used
    int measurements = 0;  // measurements so far (all, including holds)
    bool clamped = false;  // the law's amplitude left the side's domain and was clamped to it
    int iteration = 0;     // the law's k: pulses of this sequence (the firmware's, ChannelStatus)
};

class Law {
public:
    // The model is borrowed (must outlive the law); it may be null for BASELINE and SECANT.
    explicit Law(const LawConfig &cfg, const RemnantModel *model = nullptr);

    Decision start(double y_d);
    Decision update(double y_measured);

    const LawConfig &config() const { return cfg_; }
    LawState state() const { return state_; }
    StopReason stop_reason() const { return stop_; }
    Fault fault() const { return fault_; }
    int reset_sign() const { return side_; }
    double target() const { return y_d_; }
    double amplitude() const { return a_; }      // amplitude of the last command
    int measurements() const { return n_meas_; }
    double bracket_lo() const { return lo_; }    // SAFE_SECANT bracket (A* in (lo, hi))
    double bracket_hi() const { return hi_; }
    double best_amplitude() const { return best_a_; }
    double best_error() const { return best_e_; }
    int clamps() const { return clamps_; }          // amplitudes clamped to the side's domain
    double learned_gain() const { return l_gain_; } // learn.h: the model's rho, rho' times this

private:
    Decision decide(Action action, StepKind step, double e);
    Decision stop(StopReason r, Fault f, double e);
    Decision update_paper(double y, double e);
    Decision update_safe(double y, double e);
    Decision hold_reading(double y, double e);
    Decision reengage(double e_est);
    Decision safe_step(double e);
    void flip_side();
    void learn(double A, double y);

    LawConfig cfg_;
    const RemnantModel *model_;
    double y_d_ = 0.0;
    int side_ = -1;       // reset sign
    double dir_ = 1.0;    // sign of the amplitudes on this side: -side_
    double a_ = 0.0;      // amplitude of the last command (the one being measured)
    bool have_prev_ = false;
    double a_prev_ = 0.0, y_prev_ = 0.0;
    double lo_ = 0.0, hi_ = 0.0;   // SAFE_SECANT bracket; the domain is [lo, hi] at (re)start
    bool have_lo_ = false, have_hi_ = false;  // bracket ends that are measured points
    bool flipped_ = false;         // SAFE_SECANT switched the reset sign once
    bool local_ = false;           // unmeasured bracket ends are local (re-engaged from a hold)
    double y_last_ = 0.0;          // the last reading the law used
    int hold_n_ = 0;               // hold readings averaged (firmware: rm_law_state_t.hold_n)
    double hold_sum_ = 0.0;
    int clamps_ = 0;
    int k_ = 0;                    // the law's k (pulses of this sequence)
    // the learned gain (learn.h), kept across start(): one Law per channel learns its curve
    double l_sxy_ = 0.0, l_sxx_ = 0.0, l_syy_ = 0.0, l_gain_ = 1.0;
    int l_n_ = 0;
    bool clamped_ = false;
    double best_a_ = 0.0, best_e_ = std::numeric_limits<double>::infinity();
    int n_meas_ = 0;      // all measurements
    int n_engaged_ = 0;   // measurements since start or the last re-engagement
    bool started_ = false;
    LawState state_ = LawState::IDLE;
    StopReason stop_ = StopReason::NONE;
    Fault fault_ = Fault::NONE;
};

// ---- Running a law against a plant --------------------------------------------------------

struct Measurement {
    double y;       // what the sensor reports (the law sees this)
    double y_true;  // noise-free remnant if known, else NaN
};
// measure(A, reset_sign, pulse): pulse = true: reset to reset_sign * a_max, pulse to A, back to 0,
// then measure; pulse = false: the channel holds, measure again.
using MeasureFn = std::function<Measurement(double A, int reset_sign, bool pulse)>;

struct RunResult {
    // One entry per measurement k = 1..measurements: the amplitude measured, the reading, its
    // error, the noise-free remnant (NaN if unknown), how the amplitude was chosen, and whether
    // it was a pulse (1) or a hold re-measurement (0).
    std::vector<double> A, y, e, y_true;
    std::vector<int> step, pulsed;
    int iterations = 0;    // measurements up to and incl. the first |e| <= tol; = measurements
                           // if it never converged
    bool converged = false;     // some measurement had |e| <= tol
    int measurements = 0;
    StopReason stop_reason = StopReason::NONE;
    Fault fault = Fault::NONE;
    LawState final_state = LawState::IDLE;
    int reset_sign = -1;
    double final_error = std::numeric_limits<double>::quiet_NaN();       // e of the last measurement
    double final_true_error = std::numeric_limits<double>::quiet_NaN();  // y_true - y_d, last
    double best_error = std::numeric_limits<double>::quiet_NaN();        // smallest |e| seen
    double final_amplitude = std::numeric_limits<double>::quiet_NaN();   // last amplitude measured
    double max_abs_amplitude = 0.0;                                      // over all commands
    int clamps = 0;  // amplitudes the law clamped to the side's domain (Law::clamps)
};

// Runs one law until it stops (converged, cap, unreachable, fault), or, with cfg.keep_running,
// for exactly max_iter measurements (stopping early only on a fault or UNREACHABLE).
RunResult run(const LawConfig &cfg, const RemnantModel *model, const MeasureFn &measure, double y_d);

// A plant measured through an operator with apply(u) and output() (FastPreisach,
// BrutePreisach): the operator is copied per run; each pulse applies reset_sign * a_max, A, 0;
// the reading is output() + N(0, noise_sigma^2) noise from a std::mt19937_64 seeded with seed.
template <class Op>
RunResult run_on_operator(const LawConfig &cfg, const Op &plant_proto, const RemnantModel *model,
                          double y_d, double noise_sigma, std::uint64_t seed) {
    Op plant = plant_proto;
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> gauss(0.0, 1.0);
    const double a_max = cfg.a_max;
    MeasureFn measure = [&](double A, int s, bool pulse) {
        if (pulse) {
            plant.apply(s * a_max);
            plant.apply(A);
            plant.apply(0.0);
        }
        const double y0 = plant.output();
        const double y = noise_sigma > 0.0 ? y0 + noise_sigma * gauss(rng) : y0;
        return Measurement{y, y0};
    };
    return run(cfg, model, measure, y_d);
}

// ---- Analytic remnant curves (tests, firmware reference vectors) ----------------------------

// rho(A, -1) = y0 + span * g(A / a_max) for A in [0, a_max] (constant outside), g(x) = x
// (LINEAR) or tanh(k x) / tanh(k) (TANH, k = curvature); rho(A, +1) = -rho(-A, -1) (the
// symmetric plant). levels > 0 quantizes the curve into a staircase of `levels` equal steps
// with thresholds at cell centres, like a discretized plant (rho jumps when A passes
// (i + 1/2) a_max / levels); drho is then the slope of the underlying smooth curve.
class AnalyticModel : public RemnantModel {
public:
    enum class Shape : int { LINEAR = 0, TANH = 1 };
    AnalyticModel(double a_max, double y0, double span, Shape shape = Shape::LINEAR,
                  double curvature = 2.0, int levels = 0);
    double a_max() const override { return a_max_; }
    double rho(double A, int reset_sign) const override;
    double drho(double A, int reset_sign) const override;
    double rho_inv(double y, int reset_sign) const override;
    double lambda_max(int reset_sign) const;  // 2 / max slope on the side
    // Levels a pulse can reach on a side (levels + 1 values if quantized, else the two ends).
    std::vector<double> reachable_levels(int reset_sign) const;

private:
    double g(double x) const;
    double dg(double x) const;
    double g_inv(double v) const;
    double smooth(double A) const;  // reset -1 curve, A in [0, a_max]
    double a_max_, y0_, span_;
    Shape shape_;
    double k_;
    int levels_;
};

const char *to_string(LawKind k);
const char *to_string(StopReason r);
const char *to_string(Fault f);
const char *to_string(StepKind s);
const char *to_string(LawState s);

}  // namespace remnant::sim
