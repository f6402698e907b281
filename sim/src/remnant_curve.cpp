#include "remnant/sim/remnant_curve.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace remnant::sim {

namespace {

// One amplitude per threshold a pulse on [lo, hi] can cross (A > t_k on the positive side,
// A < t_k on the negative side), placed in that threshold's cell on the correct side of 0:
// drho there is the slope of the step at t_k. With nodes, t = +-a_max cannot be crossed.
std::vector<double> crossed_cells(const Grid &g, double lo, double hi) {
    std::vector<double> As;
    for (double t : g.thresholds()) {
        if (hi > 0.0 && t >= std::max(lo, 0.0) && t < hi) As.push_back(t);
        if (lo < 0.0 && t > lo && t <= std::min(hi, 0.0)) As.push_back(t < 0.0 ? t : -0.25 * g.h());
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
        y.push_back(pulse_remnant(*start, A));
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
    double best = 0.0;
    for (double A : crossed_cells(op.grid(), lo, hi)) best = std::max(best, op.drho(A, reset_sign));
    return best;
}

double lambda_max(const PreisachOperator &op, int reset_sign) {
    const double s = max_slope(op, reset_sign);
    return s > 0.0 ? 2.0 / s : std::numeric_limits<double>::infinity();
}

}  // namespace remnant::sim
