// Weight matrices of the discretized plane: W(i, j) is the weight of relay (alpha index i,
// beta index j); only j <= i is used. Row-major so numpy arrays map without copies.
#pragma once
#include <Eigen/Dense>

#include "remnant/sim/grid.hpp"

namespace remnant::sim {

using WeightMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using WeightRef = Eigen::Ref<const WeightMatrix>;

// Every relay 1/N, N = n(n+1)/2 (upper triangle 0): the paper's plant at n = 1000.
WeightMatrix weights_uniform(int n);

// Gaussian near the diagonal, evaluated at the thresholds (alpha, beta) = (t_i, t_j):
// w ~ exp(-((alpha-beta)/2 - mu)^2 / (2 s_w^2)) * exp(-((alpha+beta)/2)^2 / (2 s_c^2)),
// normalized to sum 1. mu, s_w, s_c in volts; s_w, s_c > 0.
WeightMatrix weights_gaussian(const Grid &grid, double mu, double s_w, double s_c);

// Throws std::invalid_argument unless W is square n x n (n = expected_n when > 0), finite,
// non-negative, with zeros above the diagonal.
void validate_weights(const WeightRef &W, int expected_n = 0);

}  // namespace remnant::sim
