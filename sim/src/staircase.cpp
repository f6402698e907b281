#include "remnant/sim/staircase.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace remnant::sim {

void Staircase::push(Corner c, const EverettTable &table) {
    const double before = sums_.empty() ? 0.0 : sums_.back();
    const int q_prev = corners_.empty() ? 0 : corners_.back().q;
    corners_.push_back(c);
    sums_.push_back(before + table.C(c.p, c.q) - table.C(c.p, q_prev));
}

void Staircase::resum_from(size_t k, const EverettTable &table) {
    for (; k < corners_.size(); ++k) {
        const double before = k == 0 ? 0.0 : sums_[k - 1];
        const int q_prev = k == 0 ? 0 : corners_[k - 1].q;
        sums_[k] = before + table.C(corners_[k].p, corners_[k].q) - table.C(corners_[k].p, q_prev);
    }
}

void Staircase::set_full(int n, const EverettTable &table) {
    clear();
    push({n, n}, table);
}

void validate_staircase(const std::vector<Corner> &corners, int n) {
    for (size_t k = 0; k < corners.size(); ++k) {
        const Corner c = corners[k];
        const std::string at = "staircase corner " + std::to_string(k) + " (p=" + std::to_string(c.p) +
                               ", q=" + std::to_string(c.q) + ")";
        if (c.q < 1 || c.q > c.p || c.p > n)
            throw std::invalid_argument(at + " must satisfy 0 < q <= p <= n = " + std::to_string(n));
        if (k > 0 && !(c.p < corners[k - 1].p && c.q > corners[k - 1].q))
            throw std::invalid_argument(at + ": p must strictly decrease and q strictly increase");
    }
}

void Staircase::set(const std::vector<Corner> &corners, const EverettTable &table) {
    validate_staircase(corners, table.n());
    corners_ = corners;
    sums_.assign(corners_.size(), 0.0);
    resum_from(0, table);
}

void Staircase::apply(int a, int d, const EverettTable &table) {
    // Up: rows i < a switch on, i.e. the triangle {i < a} = the square {i < a, j < a} joins U.
    // Corners with p <= a lie inside it (q <= p) and are wiped out.
    while (!corners_.empty() && corners_.back().p <= a) {
        corners_.pop_back();
        sums_.pop_back();
    }
    if (a > 0 && (corners_.empty() || corners_.back().q < a)) push({a, a}, table);
    // Down: columns j >= d switch off. q increases along the corners, so the first corner with
    // q >= d is clipped to q = d and the ones after it (smaller p, same clipped q) vanish.
    if (d == 0) {
        clear();
        return;
    }
    auto first = std::lower_bound(corners_.begin(), corners_.end(), d,
                                  [](const Corner &c, int value) { return c.q < value; });
    if (first == corners_.end()) return;
    const size_t k = static_cast<size_t>(first - corners_.begin());
    corners_.resize(k + 1);
    sums_.resize(k + 1);
    if (corners_[k].q != d) {
        corners_[k].q = d;
        resum_from(k, table);
    }
}

int Staircase::row_extent(int i) const {
    // The last corner with p > i (p decreases) bounds row i.
    int extent = 0;
    for (const Corner &c : corners_) {
        if (c.p <= i) break;
        extent = c.q;
    }
    return extent;
}

int Staircase::column_extent(int j) const {
    // The first corner with q > j (q increases) bounds column j.
    for (const Corner &c : corners_)
        if (c.q > j) return c.p;
    return 0;
}

void Staircase::relay_states(int n, int8_t *out) const {
    for (int i = 0; i < n; ++i) {
        const int up_to = row_extent(i);
        int8_t *row = out + static_cast<size_t>(i) * n;
        for (int j = 0; j < n; ++j) row[j] = j > i ? 0 : (j < up_to ? 1 : -1);
    }
}

}  // namespace remnant::sim
