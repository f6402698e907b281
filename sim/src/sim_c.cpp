// The C API (remnant/sim_c.h) over FastPreisach. No exception crosses the C boundary:
// constructors return NULL, int functions a negative code, double functions NaN.
#include "remnant/sim_c.h"

#include <cmath>
#include <limits>
#include <new>
#include <random>

#include "remnant/sim/fast_preisach.hpp"
#include "remnant/sim/remnant_curve.hpp"
#include "remnant/sim/weights.hpp"

using remnant::sim::FastPreisach;
using remnant::sim::Grid;
using remnant::sim::Thresholds;
using remnant::sim::WeightMatrix;

struct rs_plant {
    FastPreisach op;
    double noise_sigma = 0.0;
    std::mt19937_64 rng{0};
    std::normal_distribution<double> normal{0.0, 1.0};
};

namespace {

constexpr int kBadArgument = -1;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

Thresholds placement(int thresholds_at_nodes) { return thresholds_at_nodes ? Thresholds::nodes : Thresholds::centres; }

rs_plant *make(int n, double a_max, int nodes, const WeightMatrix &W) noexcept {
    try {
        if (n < 2) return nullptr;
        return new rs_plant{FastPreisach(W, a_max, placement(nodes))};
    } catch (...) {  // invalid weights / grid, or out of memory
        return nullptr;
    }
}

}  // namespace

extern "C" {

rs_plant *rs_plant_new_uniform(int n, double a_max, int thresholds_at_nodes) {
    if (n < 2) return nullptr;
    try {
        return make(n, a_max, thresholds_at_nodes, remnant::sim::weights_uniform(n));
    } catch (...) {
        return nullptr;
    }
}

rs_plant *rs_plant_new_gaussian(int n, double a_max, double mu, double s_w, double s_c, int thresholds_at_nodes) {
    if (n < 2) return nullptr;
    try {
        const Grid grid(n, a_max, placement(thresholds_at_nodes));
        return make(n, a_max, thresholds_at_nodes, remnant::sim::weights_gaussian(grid, mu, s_w, s_c));
    } catch (...) {
        return nullptr;
    }
}

rs_plant *rs_plant_new_weights(int n, double a_max, const double *w, int thresholds_at_nodes) {
    if (n < 2 || w == nullptr) return nullptr;
    try {
        return make(n, a_max, thresholds_at_nodes, Eigen::Map<const WeightMatrix>(w, n, n));
    } catch (...) {
        return nullptr;
    }
}

void rs_plant_free(rs_plant *p) { delete p; }

int rs_plant_n(const rs_plant *p) { return p ? p->op.n() : kBadArgument; }

double rs_plant_a_max(const rs_plant *p) { return p ? p->op.a_max() : kNaN; }

int rs_plant_weights(const rs_plant *p, double *out, int cap) {
    if (!p || !out) return kBadArgument;
    const int n = p->op.n();
    if (cap < n * n) return kBadArgument;
    Eigen::Map<WeightMatrix>(out, n, n) = p->op.table()->weights();
    return n * n;
}

void rs_plant_set_gain(rs_plant *p, double gain) {
    if (p && std::isfinite(gain)) p->op.set_gain(gain);
}

void rs_plant_set_noise(rs_plant *p, double sigma, uint64_t seed) {
    if (!p || !(sigma >= 0.0) || !std::isfinite(sigma)) return;
    p->noise_sigma = sigma;
    p->rng.seed(seed);
    p->normal.reset();
}

void rs_plant_set_negative_saturation(rs_plant *p) {
    if (p) p->op.set_negative_saturation();
}

void rs_plant_set_positive_saturation(rs_plant *p) {
    if (p) p->op.set_positive_saturation();
}

int rs_plant_set_random_interface(rs_plant *p, uint64_t seed, int depth) {
    if (!p || depth < 0) return kBadArgument;
    try {
        p->op.set_random_interface(seed, depth);
        return 0;
    } catch (...) {
        return kBadArgument;
    }
}

double rs_plant_apply(rs_plant *p, double u) {
    if (!p || std::isnan(u)) return kNaN;
    return p->op.apply(u);
}

double rs_plant_output(const rs_plant *p) { return p ? p->op.output() : kNaN; }

double rs_plant_measure(rs_plant *p) {
    if (!p) return kNaN;
    double y = p->op.output();
    if (p->noise_sigma > 0.0) y += p->noise_sigma * p->normal(p->rng);
    return y;
}

double rs_plant_remnant(const rs_plant *p, double A, int reset_sign) {
    if (!p || std::isnan(A) || reset_sign < -1 || reset_sign > 1) return kNaN;
    try {
        return p->op.rho(A, reset_sign);
    } catch (...) {
        return kNaN;
    }
}

double rs_plant_slope(const rs_plant *p, double A, int reset_sign) {
    if (!p || std::isnan(A) || reset_sign < -1 || reset_sign > 1) return kNaN;
    try {
        return p->op.drho(A, reset_sign);
    } catch (...) {
        return kNaN;
    }
}

double rs_plant_rho_inv(const rs_plant *p, double y, int reset_sign) {
    if (!p || std::isnan(y) || reset_sign < -1 || reset_sign > 1) return kNaN;
    try {
        return p->op.rho_inv(y, reset_sign);
    } catch (...) {
        return kNaN;
    }
}

int rs_plant_reachable_levels(const rs_plant *p, int reset_sign, double *out, int cap) {
    if (!p || cap < 0 || (cap > 0 && !out) || reset_sign < -1 || reset_sign > 1) return kBadArgument;
    try {
        const std::vector<double> levels = remnant::sim::reachable_levels(p->op, reset_sign);
        const int count = static_cast<int>(levels.size());
        for (int k = 0; k < count && k < cap; ++k) out[k] = levels[k];
        return count;
    } catch (...) {
        return kBadArgument;
    }
}

}  // extern "C"
