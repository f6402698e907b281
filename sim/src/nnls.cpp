#include "remnant/sim/nnls.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace remnant::sim {

namespace {

// Least squares on the passive columns only (the others are held at 0).
Eigen::VectorXd solve_passive(const Eigen::MatrixXd &A, const Eigen::VectorXd &b, const std::vector<bool> &passive) {
    std::vector<Eigen::Index> cols;
    for (Eigen::Index j = 0; j < A.cols(); ++j)
        if (passive[j]) cols.push_back(j);
    Eigen::MatrixXd Ap(A.rows(), static_cast<Eigen::Index>(cols.size()));
    for (size_t k = 0; k < cols.size(); ++k) Ap.col(static_cast<Eigen::Index>(k)) = A.col(cols[k]);
    const Eigen::VectorXd zp = Ap.colPivHouseholderQr().solve(b);
    Eigen::VectorXd z = Eigen::VectorXd::Zero(A.cols());
    for (size_t k = 0; k < cols.size(); ++k) z(cols[k]) = zp(static_cast<Eigen::Index>(k));
    return z;
}

}  // namespace

NnlsResult nnls(const Eigen::MatrixXd &A, const Eigen::VectorXd &b, int max_iterations, double tol) {
    if (A.rows() != b.size())
        throw std::invalid_argument("nnls: A has " + std::to_string(A.rows()) + " rows but b has " +
                                    std::to_string(b.size()) + " entries");
    if (!A.allFinite() || !b.allFinite()) throw std::invalid_argument("nnls: A and b must be finite");
    const Eigen::Index n = A.cols();
    if (max_iterations <= 0) max_iterations = static_cast<int>(3 * n + 10);
    if (tol < 0.0)
        tol = 10.0 * std::numeric_limits<double>::epsilon() * static_cast<double>(std::max(A.rows(), n)) *
              std::max(1.0, A.cwiseAbs().maxCoeff()) * std::max(1.0, b.cwiseAbs().maxCoeff());

    NnlsResult res;
    res.x = Eigen::VectorXd::Zero(n);
    std::vector<bool> passive(n, false);
    Eigen::VectorXd w = A.transpose() * (b - A * res.x);  // dual: minus the gradient / 2
    while (res.iterations < max_iterations) {
        // The most promising held-at-zero variable enters, if any would decrease the residual.
        Eigen::Index enter = -1;
        double best = tol;
        for (Eigen::Index j = 0; j < n; ++j)
            if (!passive[j] && w(j) > best) best = w(j), enter = j;
        if (enter < 0) {
            res.converged = true;
            return res;
        }
        passive[enter] = true;
        ++res.iterations;
        // Inner loop: step towards the unconstrained passive solution, stopping where a variable
        // would turn negative; that variable leaves.
        for (;;) {
            const Eigen::VectorXd z = solve_passive(A, b, passive);
            double step = 1.0;
            Eigen::Index leave = -1;
            for (Eigen::Index j = 0; j < n; ++j) {
                if (passive[j] && z(j) <= 0.0) {
                    const double gap = res.x(j) - z(j);
                    const double s = gap > 0.0 ? res.x(j) / gap : 0.0;
                    if (s < step) step = s, leave = j;
                }
            }
            if (leave < 0) {
                res.x = z;
                break;
            }
            res.x += step * (z - res.x);
            passive[leave] = false;
            for (Eigen::Index j = 0; j < n; ++j)
                if (passive[j] && res.x(j) <= 0.0) passive[j] = false;
            for (Eigen::Index j = 0; j < n; ++j)
                if (!passive[j]) res.x(j) = 0.0;
        }
        w = A.transpose() * (b - A * res.x);
    }
    return res;
}

}  // namespace remnant::sim
