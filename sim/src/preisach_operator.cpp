#include "remnant/sim/preisach_operator.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "remnant/sim/remnant_curve.hpp"
#include "remnant/sim/seeding.hpp"

namespace remnant::sim {

double pulse_remnant(const PreisachOperator &start, double A) {
    auto op = start.clone();
    op->apply(A);
    return op->apply(0.0);
}

void require_reset_sign(int reset_sign) {
    if (reset_sign < -1 || reset_sign > 1)
        throw std::invalid_argument("reset_sign must be -1, 0 or +1, got " + std::to_string(reset_sign));
}

std::vector<double> random_history(uint64_t seed, int depth, double a_max) {
    if (depth < 0) throw std::invalid_argument("random interface depth must be >= 0, got " + std::to_string(depth));
    uint64_t state = seed;
    std::vector<double> r(depth);
    for (double &x : r) x = a_max * unit_open(state);
    std::sort(r.begin(), r.end(), std::greater<double>());
    r.erase(std::unique(r.begin(), r.end()), r.end());  // strictly decreasing
    std::vector<double> inputs;
    inputs.reserve(r.size() + 1);
    for (size_t k = 0; k < r.size(); ++k) inputs.push_back(k % 2 == 0 ? r[k] : -r[k]);
    inputs.push_back(0.0);
    return inputs;
}

void PreisachOperator::set_random_interface(uint64_t seed, int depth) {
    const std::vector<double> inputs = random_history(seed, depth, a_max());
    set_negative_saturation();
    for (double u : inputs) apply(u);
}

double apply_remnant_pulse(PreisachOperator &op, double A, int reset_sign) {
    require_reset_sign(reset_sign);
    require_finite_input(A, "pulse amplitude A");
    if (reset_sign != 0) op.apply(reset_sign * op.a_max());
    op.apply(0.0);
    op.apply(A);
    return op.apply(0.0);
}

std::unique_ptr<PreisachOperator> PreisachOperator::after_reset(int reset_sign) const {
    require_reset_sign(reset_sign);
    auto op = clone();
    if (reset_sign != 0) op->apply(reset_sign * a_max());
    op->apply(0.0);
    return op;
}

PreisachOperator::SlopeCell PreisachOperator::slope_cell(double A, int reset_sign) const {
    require_reset_sign(reset_sign);
    require_finite_input(A, "pulse amplitude A");
    const bool rows = A > 0.0 || (A == 0.0 && reset_sign <= 0);
    if (A != 0.0) return {rows, grid_.cell_of(A)};
    // From 0 a positive pulse first passes the smallest t_k >= 0, a negative one the largest t_k <= 0.
    const int k = rows ? grid_.count_below(0.0) : grid_.count_at_or_below(0.0) - 1;
    return {rows, std::clamp(k, 0, grid_.n() - 1)};
}

double PreisachOperator::rho(double A, int reset_sign) const {
    auto op = clone();
    return apply_remnant_pulse(*op, A, reset_sign);
}

// rho is non-decreasing in A (non-negative weights) and, on the discrete grid, a step
// function: bisection brackets the step where y is crossed. Positive side: the infimum of
// {A : rho(A) >= y}; negative side: the supremum of {A : rho(A) <= y}. Both are the smallest
// |A| of a flat piece at level y.
double PreisachOperator::rho_inv(double y, int reset_sign) const {
    require_reset_sign(reset_sign);
    require_finite_input(y, "target remnant y");
    const auto start = after_reset(reset_sign);
    auto [lo, hi] = pulse_range(grid(), reset_sign);
    if (reset_sign == 0) (y >= pulse_remnant(*start, 0.0) ? lo : hi) = 0.0;
    const bool positive_side = lo >= 0.0;
    const double resolution = 1e-13 * a_max();
    if (positive_side) {
        if (pulse_remnant(*start, lo) >= y) return lo;
        if (pulse_remnant(*start, hi) < y) return hi;
        // invariant: rho(lo) < y <= rho(hi)
        while (hi - lo > resolution) {
            const double mid = 0.5 * (lo + hi);
            if (mid <= lo || mid >= hi) break;
            (pulse_remnant(*start, mid) >= y ? hi : lo) = mid;
        }
        return hi;
    }
    if (pulse_remnant(*start, hi) <= y) return hi;
    if (pulse_remnant(*start, lo) > y) return lo;
    // invariant: rho(lo) <= y < rho(hi)
    while (hi - lo > resolution) {
        const double mid = 0.5 * (lo + hi);
        if (mid <= lo || mid >= hi) break;
        (pulse_remnant(*start, mid) <= y ? lo : hi) = mid;
    }
    return lo;
}

}  // namespace remnant::sim
