// Non-negative least squares, min ||A x - b|| subject to x >= 0 (Lawson & Hanson 1974,
// active-set method). Dense, for the few hundred unknowns of an n <= ~30 weight fit.
#pragma once
#include <Eigen/Dense>

namespace remnant::sim {

struct NnlsResult {
    Eigen::VectorXd x;
    int iterations = 0;
    bool converged = false;  // false: max_iterations reached, x is the last feasible iterate
};

// tol: a dual variable must exceed it to enter the active set (default: a scale of A and b).
// Throws std::invalid_argument when b's length differs from A's rows or an entry is not finite.
NnlsResult nnls(const Eigen::MatrixXd &A, const Eigen::VectorXd &b, int max_iterations = 0,
                double tol = -1.0);

}  // namespace remnant::sim
