// The discretized Preisach plane: n thresholds t_0 < ... < t_{n-1} over [-a_max, a_max],
// shared by the alpha (row i) and beta (column j) axes; relays (i, j) with j <= i.
#pragma once
#include <string>
#include <vector>

namespace remnant::sim {

// Where the thresholds sit (docs/architecture.md):
//  * centres: t_k = -a_max + (k + 1/2) h, h = 2 a_max / n: all strictly inside (-a_max, a_max),
//    so the -a_max reset switches every relay off and wipes all memory;
//  * nodes:   t_k = -a_max + k h, h = 2 a_max / (n - 1): t_0 = -a_max, so the relays of
//    column 0 (beta = -a_max) survive the -a_max reset.
enum class Thresholds { centres, nodes };

// "centres" / "nodes"; throws std::invalid_argument otherwise.
Thresholds parse_thresholds(const std::string &name);
const char *to_string(Thresholds placement);

class Grid {
public:
    // Throws std::invalid_argument for n < 1 (n < 2 with nodes) or a non-positive a_max.
    Grid(int n, double a_max, Thresholds placement);

    int n() const { return n_; }
    double a_max() const { return a_max_; }
    Thresholds placement() const { return placement_; }
    // Threshold spacing (V): the width of the cell each relay index stands for.
    double h() const { return h_; }
    double threshold(int k) const { return t_[k]; }
    const std::vector<double> &thresholds() const { return t_; }

    // a(u) = #{k : t_k < u}: an input u switches up every relay with row i < a(u).
    int count_below(double u) const;
    // d(u) = #{k : t_k <= u}: an input u switches down every relay with column j >= d(u).
    int count_at_or_below(double u) const;
    // The cell of amplitude A: index of the nearest threshold, ties going up (so a slope
    // evaluated there is the upper-right one), clamped to [0, n-1].
    int cell_of(double A) const;

    bool operator==(const Grid &o) const {
        return n_ == o.n_ && a_max_ == o.a_max_ && placement_ == o.placement_;
    }

private:
    int index_guess(double u) const;  // about the number of thresholds below u

    int n_;
    double a_max_;
    Thresholds placement_;
    double h_;
    double t0_;
    std::vector<double> t_;
};

// Throws std::invalid_argument naming `what` when u is NaN.
void require_finite_input(double u, const char *what);

}  // namespace remnant::sim
