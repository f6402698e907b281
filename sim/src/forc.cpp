#include "remnant/sim/forc.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>

namespace remnant::sim {

std::vector<double> forc_levels(const Grid &grid) {
    std::vector<double> b;
    const double half = 0.5 * grid.h();
    for (int k = 0; k < grid.n(); ++k) b.push_back(grid.threshold(k) - half);
    b.push_back(grid.threshold(grid.n() - 1) + half);
    return b;
}

ForcData forc_data(const PreisachOperator &op, const std::vector<double> &alphas, const std::vector<double> &betas) {
    for (double a : alphas) require_finite_input(a, "FORC alpha");
    for (double b : betas) require_finite_input(b, "FORC beta");
    ForcData data{alphas, betas, Eigen::MatrixXd::Constant(static_cast<Eigen::Index>(alphas.size()),
                                                           static_cast<Eigen::Index>(betas.size()),
                                                           std::numeric_limits<double>::quiet_NaN())};
    // Betas in descending order: each FORC descends through them once.
    std::vector<size_t> order(betas.size());
    std::iota(order.begin(), order.end(), size_t{0});
    std::sort(order.begin(), order.end(), [&](size_t x, size_t y) { return betas[x] > betas[y]; });
    auto curve = op.clone();
    for (size_t k = 0; k < alphas.size(); ++k) {
        curve->set_negative_saturation();
        curve->apply(alphas[k]);
        for (size_t j : order)
            if (betas[j] <= alphas[k]) data.y(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(j)) = curve->apply(betas[j]);
    }
    return data;
}

WeightMatrix fit_weights_nnls(const Grid &grid, const ForcData &data) {
    const Eigen::Index rows_expected = static_cast<Eigen::Index>(data.alphas.size());
    const Eigen::Index cols_expected = static_cast<Eigen::Index>(data.betas.size());
    if (data.y.rows() != rows_expected || data.y.cols() != cols_expected)
        throw std::invalid_argument("FORC outputs must be len(alphas) x len(betas) = " + std::to_string(rows_expected) +
                                    " x " + std::to_string(cols_expected));
    const int n = grid.n();
    // One unknown per relay of the lower triangle, in row-major order.
    std::vector<std::pair<int, int>> relays;
    for (int i = 0; i < n; ++i)
        for (int j = 0; j <= i; ++j) relays.emplace_back(i, j);

    std::vector<std::pair<Eigen::Index, Eigen::Index>> recorded;
    for (Eigen::Index k = 0; k < data.y.rows(); ++k)
        for (Eigen::Index j = 0; j < data.y.cols(); ++j)
            if (!std::isnan(data.y(k, j))) recorded.emplace_back(k, j);
    if (recorded.empty()) throw std::invalid_argument("FORC data holds no recorded output");

    Eigen::MatrixXd A(static_cast<Eigen::Index>(recorded.size()), static_cast<Eigen::Index>(relays.size()));
    Eigen::VectorXd b(A.rows());
    for (Eigen::Index r = 0; r < A.rows(); ++r) {
        const double alpha = data.alphas[recorded[r].first], beta = data.betas[recorded[r].second];
        b(r) = data.y(recorded[r].first, recorded[r].second);
        for (size_t m = 0; m < relays.size(); ++m) {
            // Up after rising to alpha from negative saturation and descending to beta.
            const bool up = grid.threshold(relays[m].first) < alpha && grid.threshold(relays[m].second) <= beta;
            A(r, static_cast<Eigen::Index>(m)) = up ? 1.0 : -1.0;
        }
    }
    const NnlsResult fit = nnls(A, b);
    WeightMatrix W = WeightMatrix::Zero(n, n);
    for (size_t m = 0; m < relays.size(); ++m) W(relays[m].first, relays[m].second) = fit.x(static_cast<Eigen::Index>(m));
    return W;
}

}  // namespace remnant::sim
