#include "remnant/sim/grid.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace remnant::sim {

Thresholds parse_thresholds(const std::string &name) {
    if (name == "centres" || name == "centers") return Thresholds::centres;
    if (name == "nodes") return Thresholds::nodes;
    throw std::invalid_argument("thresholds must be \"centres\" or \"nodes\", got \"" + name + "\"");
}

const char *to_string(Thresholds placement) {
    return placement == Thresholds::centres ? "centres" : "nodes";
}

void require_finite_input(double u, const char *what) {
    if (std::isnan(u)) throw std::invalid_argument(std::string(what) + " is NaN");
}

Grid::Grid(int n, double a_max, Thresholds placement) : n_(n), a_max_(a_max), placement_(placement) {
    const int min_n = placement == Thresholds::nodes ? 2 : 1;
    if (n < min_n)
        throw std::invalid_argument("grid size n must be >= " + std::to_string(min_n) + " with " +
                                    to_string(placement) + " thresholds, got " + std::to_string(n));
    if (!(a_max > 0.0) || !std::isfinite(a_max))
        throw std::invalid_argument("a_max must be a positive finite voltage, got " + std::to_string(a_max));
    if (placement == Thresholds::centres) {
        h_ = 2.0 * a_max / n;
        t0_ = -a_max + 0.5 * h_;
    } else {
        h_ = 2.0 * a_max / (n - 1);
        t0_ = -a_max;
    }
    t_.resize(n);
    for (int k = 0; k < n; ++k) t_[k] = t0_ + k * h_;
    if (placement == Thresholds::nodes) t_[n - 1] = a_max;  // exactly, so a pulse to a_max never passes it
}

int Grid::index_guess(double u) const {
    // Clamp in double before converting: u may be +-inf or huge.
    const double x = std::clamp((u - t0_) / h_ + 1.0, 0.0, static_cast<double>(n_));
    return static_cast<int>(x);
}

// The formula only guesses; the comparisons against the stored thresholds decide, so the
// counts agree exactly with a relay-by-relay test (the brute-force operator's).
int Grid::count_below(double u) const {
    int k = index_guess(u);
    while (k > 0 && !(t_[k - 1] < u)) --k;
    while (k < n_ && t_[k] < u) ++k;
    return k;
}

int Grid::count_at_or_below(double u) const {
    int k = index_guess(u);
    while (k > 0 && !(t_[k - 1] <= u)) --k;
    while (k < n_ && t_[k] <= u) ++k;
    return k;
}

// Cell k spans [t_k - h/2, t_k + h/2); the boundary is compared as computed (t_k - h/2, as
// forc_levels() lists it), so an amplitude exactly on a boundary lands in the upper cell.
int Grid::cell_of(double A) const {
    const double x = std::floor((A - t0_) / h_ + 0.5);
    int k = static_cast<int>(std::clamp(x, 0.0, static_cast<double>(n_ - 1)));
    const double half = 0.5 * h_;
    while (k > 0 && A < t_[k] - half) --k;
    while (k + 1 < n_ && A >= t_[k + 1] - half) ++k;
    return k;
}

}  // namespace remnant::sim
