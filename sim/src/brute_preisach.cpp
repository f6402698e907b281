#include "remnant/sim/brute_preisach.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace remnant::sim {

BrutePreisach::BrutePreisach(const WeightRef &W, double a_max, Thresholds placement)
    : PreisachOperator(Grid(static_cast<int>(W.rows()), a_max, placement)), w_(W) {
    validate_weights(W);
    set_negative_saturation();
}

double BrutePreisach::sum_output() const {
    const int n = this->n();
    // Rows in double, their total in long double: keeps the 500500-term sum of the paper's grid
    // within ~1e-15 of the exact value (the oracle must not be the less accurate side).
    long double y = 0.0L;
    for (int i = 0; i < n; ++i) {
        const int8_t *r = &r_[static_cast<size_t>(i) * n];
        double row = 0.0;
        for (int j = 0; j <= i; ++j) row += w_(i, j) * r[j];
        y += row;
    }
    return static_cast<double>(y);
}

// The paper's relay rule, relay by relay: u > alpha -> +1, u < beta -> -1, otherwise keep.
double BrutePreisach::apply(double u) {
    require_finite_input(u, "input u");
    const int n = this->n();
    const std::vector<double> &t = grid().thresholds();
    for (int i = 0; i < n; ++i) {
        int8_t *r = &r_[static_cast<size_t>(i) * n];
        const bool above_alpha = u > t[i];
        for (int j = 0; j <= i; ++j) {
            if (above_alpha)
                r[j] = 1;
            else if (u < t[j])
                r[j] = -1;
        }
    }
    output_ = sum_output();
    return output_;
}

void BrutePreisach::set_negative_saturation() {
    const int n = this->n();
    r_.assign(static_cast<size_t>(n) * n, 0);
    for (int i = 0; i < n; ++i)
        for (int j = 0; j <= i; ++j) r_[static_cast<size_t>(i) * n + j] = -1;
    output_ = sum_output();
}

void BrutePreisach::set_positive_saturation() {
    set_negative_saturation();
    for (int8_t &r : r_) r = -r;
    output_ = sum_output();
}

void BrutePreisach::set_interface(const std::vector<Corner> &corners) {
    const int n = this->n();
    validate_staircase(corners, n);
    set_negative_saturation();
    for (const Corner &c : corners)
        for (int i = 0; i < c.p; ++i)
            for (int j = 0; j < c.q && j <= i; ++j) r_[static_cast<size_t>(i) * n + j] = 1;
    output_ = sum_output();
}

void BrutePreisach::relay_states(int8_t *out) const { std::copy(r_.begin(), r_.end(), out); }

double BrutePreisach::drho(double A, int reset_sign) const {
    const auto [rows, k] = slope_cell(A, reset_sign);
    const auto start_op = after_reset(reset_sign);
    const auto &start = static_cast<const BrutePreisach &>(*start_op).r_;
    const Grid &g = grid();
    const int n = this->n();
    double switched = 0.0;
    if (rows) {
        // Row k: off now, switched on by the peak, kept on by the return to 0 (beta <= 0).
        for (int j = 0; j <= k; ++j)
            if (start[static_cast<size_t>(k) * n + j] == -1 && g.threshold(j) <= 0.0) switched += w_(k, j);
    } else {
        // Column k: on now, switched off by the trough, not switched back by 0 (alpha >= 0).
        for (int i = k; i < n; ++i)
            if (start[static_cast<size_t>(i) * n + k] == 1 && g.threshold(i) >= 0.0) switched += w_(i, k);
    }
    return 2.0 * switched / g.h();
}

}  // namespace remnant::sim
