// The memory of a Preisach operator on the discretized plane, as the set U of relays at +1.
// Every state reachable from a saturation is a staircase: U = union over corners k of
// {(i, j) : i < p_k, j < q_k, j <= i} with p strictly decreasing, q strictly increasing and
// 0 < q_k <= p_k <= n. Corner k is the memory of one dominant extremum pair: p_k = a(max),
// q_k = d(min) (grid.hpp). Corners carry the running inclusion-exclusion sum, so applying an
// input and reading the output cost amortized O(log corners), independent of N.
#pragma once
#include <cstdint>
#include <vector>

#include "remnant/sim/everett.hpp"

namespace remnant::sim {

struct Corner {
    int p;  // rows i < p are up (to column q)
    int q;  // columns j < q are up (to row p)
};

// Throws std::invalid_argument unless the corners form a staircase for an n-grid.
void validate_staircase(const std::vector<Corner> &corners, int n);

class Staircase {
public:
    Staircase() = default;

    void clear() {  // negative saturation
        corners_.clear();
        sums_.clear();
    }
    void set_full(int n, const EverettTable &table);    // positive saturation
    // Throws std::invalid_argument unless the corners form a valid staircase for n.
    void set(const std::vector<Corner> &corners, const EverettTable &table);

    // Apply an input u given as a = a(u), d = d(u) (a <= d):
    // up: U |= {i < a}; down: U &= {j < d} (disjoint: j >= d >= a > i contradicts j <= i).
    void apply(int a, int d, const EverettTable &table);

    // Sum of the weights of U; the output is 2 * up_weight - total.
    double up_weight() const { return corners_.empty() ? 0.0 : sums_.back(); }
    size_t depth() const { return corners_.size(); }
    const std::vector<Corner> &corners() const { return corners_; }

    // Row i is up for columns j < row_extent(i); column j is up for rows i < column_extent(j)
    // (both before the j <= i restriction).
    int row_extent(int i) const;
    int column_extent(int j) const;

    // Relay states, row-major n x n: +1 / -1 for j <= i, 0 above the diagonal.
    void relay_states(int n, int8_t *out) const;

private:
    void push(Corner c, const EverettTable &table);
    void resum_from(size_t k, const EverettTable &table);

    std::vector<Corner> corners_;
    // sums_[k] = weight of the union of corners 0..k:
    // sum_m C(p_m, q_m) - sum_{m >= 1} C(p_m, q_{m-1}) (rectangle m overlaps the union of the
    // earlier ones exactly in {i < p_m, j < q_{m-1}}).
    std::vector<double> sums_;
};

}  // namespace remnant::sim
