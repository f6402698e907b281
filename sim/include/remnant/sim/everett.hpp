// Everett table: 2-D cumulative sums of the weights, the Preisach output of any staircase
// interface in O(corners). Immutable once built, so operators share one through a shared_ptr
// (a 1000-grid table, 8 MB, exists once for all channels of a batch plant).
#pragma once
#include <memory>
#include <vector>

#include "remnant/sim/weights.hpp"

namespace remnant::sim {

class EverettTable {
public:
    // Validates W (validate_weights) and builds C(p, q) for 0 <= p, q <= n.
    explicit EverettTable(const WeightRef &W);

    int n() const { return n_; }
    // C(p, q) = sum of W(i, j) over i < p, j < q, j <= i.
    double C(int p, int q) const { return c_[static_cast<size_t>(p) * (n_ + 1) + q]; }
    double total() const { return C(n_, n_); }
    const WeightMatrix &weights() const { return w_; }
    // Sum of row i over columns [j0, j1) and of column j over rows [i0, i1) (empty -> 0).
    double row_sum(int i, int j0, int j1) const;
    double column_sum(int j, int i0, int i1) const;

private:
    int n_;
    WeightMatrix w_;
    std::vector<double> c_;
};

using EverettPtr = std::shared_ptr<const EverettTable>;

inline EverettPtr make_everett(const WeightRef &W) { return std::make_shared<const EverettTable>(W); }

}  // namespace remnant::sim
