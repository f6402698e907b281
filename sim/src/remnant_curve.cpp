#include "remnant/sim/remnant_curve.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace remnant::sim {

namespace {

double pulse_from(const PreisachOperator &start, double A) {
    auto op = start.clone();
    op->apply(A);
    return op->apply(0.0);
}

// A representative amplitude inside each cell met by [lo, hi] (the midpoint of the overlap:
// strictly inside the cell, so drho there is the cell's slope).
std::vector<double> cell_representatives(const Grid &g, double lo, double hi) {
    std::vector<double> As;
    const double half = 0.5 * g.h();
    for (int k = 0; k < g.n(); ++k) {
        const double a = std::max(lo, g.threshold(k) - half), b = std::min(hi, g.threshold(k) + half);
        if (a < b) As.push_back(0.5 * (a + b));
    }
    return As;
}

}  // namespace

std::pair<double, double> pulse_range(const Grid &grid, int reset_sign) {
    require_reset_sign(reset_sign);
    const double a = grid.a_max();
    if (reset_sign < 0) return {0.0, a};
    if (reset_sign > 0) return {-a, 0.0};
    return {-a, a};
}

std::vector<double> remnant_curve(const PreisachOperator &op, const std::vector<double> &As, int reset_sign) {
    const auto start = op.after_reset(reset_sign);
    std::vector<double> y;
    y.reserve(As.size());
    for (double A : As) {
        require_finite_input(A, "pulse amplitude A");
        y.push_back(pulse_from(*start, A));
    }
    return y;
}

// rho only changes where the peak crosses a threshold (A > 0: a(A) = #{t < A} steps at each
// t_k; A < 0: d(A) = #{t <= A} steps just below each t_k), so the thresholds in range plus the
// range's ends and 0 meet every level.
std::vector<double> reachable_levels(const PreisachOperator &op, int reset_sign) {
    const auto [lo, hi] = pulse_range(op.grid(), reset_sign);
    std::vector<double> As{lo, 0.0, hi};
    for (double t : op.grid().thresholds())
        if (t >= lo && t <= hi) As.push_back(t);
    std::vector<double> levels = remnant_curve(op, As, reset_sign);
    std::sort(levels.begin(), levels.end());
    levels.erase(std::unique(levels.begin(), levels.end()), levels.end());
    return levels;
}

double distance_to_reachable(const PreisachOperator &op, double y, int reset_sign) {
    require_finite_input(y, "target remnant y");
    const std::vector<double> levels = reachable_levels(op, reset_sign);
    auto it = std::lower_bound(levels.begin(), levels.end(), y);
    double best = std::numeric_limits<double>::infinity();
    if (it != levels.end()) best = *it - y;
    if (it != levels.begin()) best = std::min(best, y - *(it - 1));
    return best;
}

double max_slope(const PreisachOperator &op, int reset_sign) {
    const auto [lo, hi] = pulse_range(op.grid(), reset_sign);
    // Split at 0: a cell across 0 has a row slope (A >= 0) and a column slope (A < 0).
    std::vector<double> As = cell_representatives(op.grid(), lo, std::min(hi, 0.0));
    const std::vector<double> positive = cell_representatives(op.grid(), std::max(lo, 0.0), hi);
    As.insert(As.end(), positive.begin(), positive.end());
    double best = 0.0;
    for (double A : As) best = std::max(best, op.drho(A, reset_sign));
    return best;
}

double lambda_max(const PreisachOperator &op, int reset_sign) {
    const double s = max_slope(op, reset_sign);
    return s > 0.0 ? 2.0 / s : std::numeric_limits<double>::infinity();
}

}  // namespace remnant::sim
