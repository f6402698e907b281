#include "remnant/sim/fast_preisach.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace remnant::sim {

FastPreisach::FastPreisach(EverettPtr table, const Grid &grid) : PreisachOperator(grid), table_(std::move(table)) {
    if (!table_) throw std::invalid_argument("FastPreisach: no Everett table");
    if (table_->n() != grid.n())
        throw std::invalid_argument("FastPreisach: Everett table is " + std::to_string(table_->n()) +
                                    "-grid, grid has n = " + std::to_string(grid.n()));
}

FastPreisach::FastPreisach(const WeightRef &W, double a_max, Thresholds placement)
    : FastPreisach(make_everett(W), Grid(static_cast<int>(W.rows()), a_max, placement)) {}

double FastPreisach::apply(double u) {
    require_finite_input(u, "input u");
    return apply_counts(grid().count_below(u), grid().count_at_or_below(u));
}

void FastPreisach::set_gain(double gain) {
    if (!std::isfinite(gain)) throw std::invalid_argument("output gain must be finite");
    gain_ = gain;
}

void FastPreisach::set_offset(double offset) {
    if (!std::isfinite(offset)) throw std::invalid_argument("output offset must be finite");
    offset_ = offset;
}

double FastPreisach::drho(double A, int reset_sign) const {
    const auto [rows, k] = slope_cell(A, reset_sign);
    const Grid &g = grid();
    // The interface the pulse starts from (the reset, then the return to 0).
    Staircase start = stair_;
    if (reset_sign != 0) {
        const double u = reset_sign * g.a_max();
        start.apply(g.count_below(u), g.count_at_or_below(u), *table_);
    }
    const int a0 = g.count_below(0.0), d0 = g.count_at_or_below(0.0);
    start.apply(a0, d0, *table_);

    double switched;
    if (rows) {
        // Row k goes up to the diagonal at the peak; the return to 0 keeps columns j < d0.
        // Newly up: columns from the row's current extent to min(k + 1, d0).
        switched = table_->row_sum(k, start.row_extent(k), std::min(k + 1, d0));
    } else {
        // Column k goes down at the trough; the return to 0 switches rows i < a0 back up.
        // Newly down for good: rows from max(k, a0) to the column's current extent.
        switched = table_->column_sum(k, std::max(k, a0), start.column_extent(k));
    }
    // -1 -> +1 (or back) changes the output by 2 w; the relays of one cell spread over h volts.
    return 2.0 * gain_ * switched / g.h();
}

}  // namespace remnant::sim
