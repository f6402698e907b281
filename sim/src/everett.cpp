#include "remnant/sim/everett.hpp"

namespace remnant::sim {

EverettTable::EverettTable(const WeightRef &W) : n_(static_cast<int>(W.rows())), w_(W) {
    validate_weights(W);
    const size_t stride = static_cast<size_t>(n_) + 1;
    c_.assign(stride * stride, 0.0);
    // Accumulated in long double and rounded once: every C(p, q) is then good to about one
    // ulp, so outputs from corner sums agree with a relay-by-relay sum to ~1e-15 even at n = 1000.
    std::vector<long double> column(stride, 0.0L);  // running C(p, q) for the current p
    for (int p = 1; p <= n_; ++p) {
        long double row_prefix = 0.0L;  // sum of row p-1 over columns < q
        for (int q = 1; q <= n_; ++q) {
            row_prefix += w_(p - 1, q - 1);  // zero above the diagonal (validated)
            column[q] += row_prefix;
            c_[p * stride + q] = static_cast<double>(column[q]);
        }
    }
}

double EverettTable::row_sum(int i, int j0, int j1) const {
    if (j1 <= j0) return 0.0;
    return C(i + 1, j1) - C(i, j1) - C(i + 1, j0) + C(i, j0);
}

double EverettTable::column_sum(int j, int i0, int i1) const {
    if (i1 <= i0) return 0.0;
    return C(i1, j + 1) - C(i1, j) - C(i0, j + 1) + C(i0, j);
}

}  // namespace remnant::sim
