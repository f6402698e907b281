#include "remnant/sim/weights.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace remnant::sim {

WeightMatrix weights_uniform(int n) {
    if (n < 1) throw std::invalid_argument("weights_uniform: n must be >= 1, got " + std::to_string(n));
    const double w = 2.0 / (static_cast<double>(n) * (n + 1));
    WeightMatrix W = WeightMatrix::Zero(n, n);
    for (int i = 0; i < n; ++i)
        for (int j = 0; j <= i; ++j) W(i, j) = w;
    return W;
}

WeightMatrix weights_gaussian(const Grid &grid, double mu, double s_w, double s_c) {
    if (!(s_w > 0.0) || !(s_c > 0.0) || !std::isfinite(s_w) || !std::isfinite(s_c) || !std::isfinite(mu))
        throw std::invalid_argument("weights_gaussian: s_w and s_c must be positive and finite, mu finite");
    const int n = grid.n();
    WeightMatrix W = WeightMatrix::Zero(n, n);
    for (int i = 0; i < n; ++i) {
        const double alpha = grid.threshold(i);
        for (int j = 0; j <= i; ++j) {
            const double beta = grid.threshold(j);
            const double half_width = 0.5 * (alpha - beta) - mu;
            const double centre = 0.5 * (alpha + beta);
            W(i, j) = std::exp(-half_width * half_width / (2.0 * s_w * s_w)) *
                      std::exp(-centre * centre / (2.0 * s_c * s_c));
        }
    }
    const double total = W.sum();
    if (!(total > 0.0) || !std::isfinite(total))
        throw std::invalid_argument("weights_gaussian: the density underflows on this grid (s_w, s_c too small)");
    return W / total;
}

void validate_weights(const WeightRef &W, int expected_n) {
    if (W.rows() != W.cols() || W.rows() < 1)
        throw std::invalid_argument("weights must be a non-empty square n x n matrix, got " +
                                    std::to_string(W.rows()) + " x " + std::to_string(W.cols()));
    if (expected_n > 0 && W.rows() != expected_n)
        throw std::invalid_argument("weights must be " + std::to_string(expected_n) + " x " +
                                    std::to_string(expected_n) + ", got " + std::to_string(W.rows()) + " x " +
                                    std::to_string(W.cols()));
    for (Eigen::Index i = 0; i < W.rows(); ++i) {
        for (Eigen::Index j = 0; j < W.cols(); ++j) {
            const double w = W(i, j);
            const std::string at = " at (" + std::to_string(i) + ", " + std::to_string(j) + ")";
            if (!std::isfinite(w)) throw std::invalid_argument("weight is not finite" + at);
            if (w < 0.0) throw std::invalid_argument("weight is negative" + at);
            if (j > i && w != 0.0)
                throw std::invalid_argument("weight above the diagonal (beta > alpha) must be 0" + at);
        }
    }
}

}  // namespace remnant::sim
