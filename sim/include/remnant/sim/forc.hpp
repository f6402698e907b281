// Identification from first-order reversal curves (FORCs): from negative saturation, rise to
// alpha_k, then descend through the betas <= alpha_k, recording the output at each; then a
// non-negative least-squares fit of the weights of a grid to those outputs.
#pragma once
#include <vector>

#include "remnant/sim/nnls.hpp"
#include "remnant/sim/preisach_operator.hpp"
#include "remnant/sim/weights.hpp"

namespace remnant::sim {

struct ForcData {
    std::vector<double> alphas;  // V, the turning points
    std::vector<double> betas;   // V, the reversal inputs
    Eigen::MatrixXd y;           // y(k, j): output at beta_j on the FORC of alpha_k; NaN if beta_j > alpha_k
};

// The n + 1 cell boundaries of the grid (t_k -+ h/2): FORCs at these inputs see every relay
// of the grid separately, so the fit is exactly determined.
std::vector<double> forc_levels(const Grid &grid);

// Measures the FORCs on a copy of op (its state is unchanged).
ForcData forc_data(const PreisachOperator &op, const std::vector<double> &alphas, const std::vector<double> &betas);

// Each recorded output is sum_relays w * (up ? +1 : -1) with up <=> t_i < alpha and t_j <= beta:
// a linear model in the n(n+1)/2 lower-triangle weights, solved by nnls(). Throws
// std::invalid_argument on mismatched sizes or when no output is recorded.
WeightMatrix fit_weights_nnls(const Grid &grid, const ForcData &data);

}  // namespace remnant::sim
