// One algorithm, two builds (issue 9 item 5): the same plant, targets and noise through the
// double laws (sim/src/laws.cpp, remnant::sim::Law) and the fixed-point laws (firmware/core,
// rm_law_*). The double law's model is the firmware's model in double (ts_ref: the same
// 64-level cell density); both see the same readings (the plant's remnant of the amplitude each
// build chose, plus the same noise sample, quantized to Q11.20). One Law / model per channel
// over a sequence of targets, so the learned gain (learn.h) is compared too.
// Goals: the same stop reason and iteration count on >= 99 % of runs, and while the histories
// agree the amplitudes equal within the fixed-point rounding (a few LSB = 1/2048 V).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <vector>

extern "C" {
#include "support.h"
}
#include "remnant/sim/laws.hpp"

namespace rs = remnant::sim;

namespace {

// The firmware's model in double: rho from the cells (ts_ref_rho), the upper-right slope, the
// smallest |A| reaching y (bisection to 1e-9 V), as model.h describes them.
class CellModel : public rs::RemnantModel {
public:
    explicit CellModel(const ts_cells_t *c) : c_(c) {}
    double a_max() const override { return c_->a_max; }
    double rho(double A, int s) const override { return ts_ref_rho(c_, A, s); }
    double drho(double A, int s) const override {
        const double h = 1e-6;
        const double a1 = s < 0 ? std::min(A + h, c_->a_max) : std::min(A + h, 0.0);
        if (a1 <= A) return (rho(A, s) - rho(A - h, s)) / h;
        return (rho(a1, s) - rho(A, s)) / (a1 - A);
    }
    double rho_inv(double y, int s) const override {
        double lo = s < 0 ? 0.0 : -c_->a_max, hi = s < 0 ? c_->a_max : 0.0;
        if (s < 0) {
            if (rho(lo, s) >= y) return lo;
            if (rho(hi, s) < y) return hi;
            while (hi - lo > 1e-9) {
                const double mid = 0.5 * (lo + hi);
                (rho(mid, s) >= y ? hi : lo) = mid;
            }
            return hi;
        }
        if (rho(hi, s) <= y) return hi;
        if (rho(lo, s) > y) return lo;
        while (hi - lo > 1e-9) {
            const double mid = 0.5 * (lo + hi);
            (rho(mid, s) <= y ? lo : hi) = mid;
        }
        return lo;
    }

private:
    const ts_cells_t *c_;
};

struct Tally {
    int runs = 0, same = 0, amp_ok = 0;
    double max_da_lsb = 0;  // largest amplitude difference / the rounding allowed
};

int32_t quantize(double y) {
    int32_t q = ts_qy(y);
    if (q <= RM_Y_WIRE_MIN) q = RM_Y_WIRE_MIN + 1;
    if (q > RM_Y_WIRE_MAX) q = RM_Y_WIRE_MAX;
    return q;
}

// One channel: `targets` in sequence through both builds, `law`, noise sigma.
void channel(int plant_gauss, double plant_gain, int model_gauss, uint8_t law, double sigma, uint64_t seed,
             const double *targets, int nt, Tally *t) {
    static ts_cells_t cells[2];
    alignas(8) static uint8_t blob[2][RM_TABLE_BLOB_BYTES];
    static rm_table_t tab[2];
    static bool ready = false;
    if (!ready) {
        for (int g = 0; g < 2; g++) {
            rs_plant *p = g ? rs_plant_new_gaussian(1000, 400.0, 100.0, 80.0, 150.0, 0) : rs_plant_new_uniform(1000, 400.0, 0);
            ts_cells_from_plant(&cells[g], p);
            rs_plant_free(p);
            ts_write_blob(&cells[g], 0, 0, blob[g]);
            if (rm_table_from_blob(blob[g], sizeof(blob[g]), &tab[g]) != 0) std::abort();
        }
        ready = true;
    }
    // the plant: a continuous curve (the cell density of the uniform or the Gaussian weights,
    // times plant_gain), so a rounding-level difference of amplitude is a rounding-level
    // difference of reading (a staircase plant turns it into a level now and then)
    const ts_cells_t *pc = &cells[plant_gauss];
    const auto plant = [&](double A, int sign) { return plant_gain * ts_ref_rho(pc, A, sign); };
    rm_model_t fm;
    if (rm_model_init(&fm, &tab[model_gauss], RM_GAIN_ONE, 0) != 0) std::abort();
    CellModel dm(&cells[model_gauss]);
    rm_law_params_t p;
    rm_law_params_default(&p);
    p.noise_floor = ts_qy(sigma > 0 ? 3 * sigma : 2e-4);
    p.max_iter = 30;
    rs::LawConfig cfg;
    cfg.kind = static_cast<rs::LawKind>(law);
    cfg.tol = ts_y(p.tol);
    cfg.reengage = ts_y(p.reengage);
    cfg.noise_floor = ts_y(p.noise_floor);
    cfg.max_iter = p.max_iter;
    cfg.a_max = 400.0;
    cfg.a0 = ts_v(p.a0);
    cfg.a1 = ts_v(p.a1);
    cfg.lambda = 0.45 * 2.0 / ts_model_max_slope(&tab[model_gauss]);
    p.lambda = (int32_t)(cfg.lambda * RM_GAIN_ONE + 0.5);
    cfg.lambda = p.lambda / (double)RM_GAIN_ONE;
    cfg.a_resolution = 1.0 / RM_VOLT_ONE;
    rs::Law dl(cfg, &dm);
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> gauss(0.0, 1.0);
    for (int i = 0; i < nt; i++) {
        rm_law_state_t s;
        int32_t a = 0;
        if (rm_law_begin(&s, (rm_law_id_t)law, &p, &fm, ts_qy(targets[i]), &a) != 0) std::abort();
        rs::Decision d = dl.start(ts_y(ts_qy(targets[i])));
        rm_law_step_t st{};
        bool agree = true, amp_ok = true;
        double a_dbl_prev = d.amplitude;
        uint8_t fw_stop = RM_STOP_NONE;
        int fw_k = 0;
        for (int n = 0; n < 40 && fw_stop == RM_STOP_NONE; n++) {
            const double noise = sigma * gauss(rng);
            const bool dbl_pulses = d.action == rs::Action::PULSE;
            if (dbl_pulses) {
                // rounding: the amplitude's LSB; a Q8.24 slope's relative resolution (~4e-5 at
                // the smallest slopes) on a model-slope step; the fixed-point model's remnant
                // (within 2e-6 FS of the double one, bench/firmware/accuracy) seen through the
                // slope where rho^-1 or a secant solves for an amplitude
                const double da = std::fabs(ts_v(s.a) - d.amplitude) * RM_VOLT_ONE;
                // (and the learned gains' difference, itself within 1e-4: Q16.16 of sums of
                // rounded products)
                const double slope = std::max(std::fabs(dm.drho(d.amplitude, d.reset_sign)), 1e-6);
                const double dg = std::fabs(fm.learn.gain / (double)RM_GAIN_ONE - dl.learned_gain());
                if (dg > 1e-4) amp_ok = false;
                const double allowed = 4.0 + (2e-4 * std::fabs(d.amplitude - a_dbl_prev) +
                                              (2e-6 + dg * std::fabs(dl.target())) / slope) * RM_VOLT_ONE;
                if (s.reset_sign != d.reset_sign) {
                    agree = false;
                } else {
                    if (da / allowed > t->max_da_lsb) t->max_da_lsb = da / allowed;
                    if (da > allowed) {
                        amp_ok = false;
                        if (std::getenv("TWIN_TRACE"))
                            std::printf("#   law %d target %.5f step %d: fw %.5f double %.5f (%.1f LSB, allowed %.1f) slope %.3g k %d\n",
                                        law, targets[i], n, ts_v(s.a), d.amplitude, da, allowed, slope, s.k);
                    }
                }
                a_dbl_prev = d.amplitude;
            } else if (d.stop_reason == rs::StopReason::NONE || d.stop_reason == rs::StopReason::CONVERGED) {
                agree = false; /* the double law stopped (or holds) while the firmware pulses on */
            } /* else: the firmware's parking pulse after the double's stop (not an iteration) */
            const int32_t yf = quantize(plant(ts_v(s.a), s.reset_sign) + noise);
            if (rm_law_update(&s, &p, &fm, yf, &st) != 0) std::abort();
            fw_k = s.k;
            fw_stop = st.stop_reason;
            if (dbl_pulses) {
                const int32_t yd = quantize(plant(d.amplitude, d.reset_sign) + noise);
                d = dl.update(ts_y(yd));
            }
        }
        // the double law's stop (HOLD = CONVERGED; NONE + stop reason otherwise)
        const int dbl_stop = static_cast<int>(d.stop_reason);
        const int dbl_k = d.iteration;
        t->runs++;
        const bool same = agree && dbl_stop == fw_stop && dbl_k == fw_k;
        t->same += same;
        t->amp_ok += same && amp_ok;
        if (!same && t->runs - t->same <= 3)
            std::printf("# differ: law %d target %.5f fw stop %d k %d, double stop %d k %d\n", law, targets[i], fw_stop, fw_k,
                        dbl_stop, dbl_k);
    }
}

}  // namespace

int main() {
    static double targets[100];
    ts_gauss_targets(targets, 100, 0.1, 0.0878, 3);
    const char *names[] = {"baseline", "Newton", "paper secant", "safe secant"};
    int rc = 0;
    std::printf("# law | plant / model | sigma | runs | same stop + k | amplitudes within rounding | max |dA| / allowed\n");
    struct Case { int plant_gauss; double gain; const char *name; } cases[] = {
        {0, 1.0, "uniform / uniform"}, {0, 0.8, "uniform x 0.8 / uniform"}, {1, 1.0, "Gaussian / uniform"}};
    int runs = 0, same = 0;
    for (uint8_t law = 0; law < 4; law++) {
        for (const Case &c : cases) {
            for (double sigma : {0.0, 1e-4}) {
                Tally t;
                for (int ch = 0; ch < 10; ch++) channel(c.plant_gauss, c.gain, 0, law, sigma, 1000 + ch, &targets[ch * 10], 10, &t);
                std::printf("# %s | %s | %g | %d | %d | %d | %.2f\n", names[law], c.name, sigma, t.runs, t.same, t.amp_ok,
                            t.max_da_lsb);
                runs += t.runs;
                same += t.same;
                if (t.amp_ok < t.same) rc = 1;
            }
        }
    }
    std::printf("# in all: %d of %d runs with the same stop reason and iteration count (%.1f %%)\n", same, runs, 100.0 * same / runs);
    if (same * 100 < 99 * runs) rc = 1;
    std::printf(rc ? "FAILED: fewer than 99 %% of runs agree, or amplitudes beyond the rounding\n" : "ok\n");
    return rc;
}
