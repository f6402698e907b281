// Remnant-curve quantities beyond remnant_model.hpp, for any Preisach operator.
#pragma once
#include <utility>
#include <vector>

#include "remnant/sim/preisach_operator.hpp"

namespace remnant::sim {

// Amplitudes the pulse of reset_sign may take: [0, a_max] (-1), [-a_max, 0] (+1),
// [-a_max, a_max] (0).
std::pair<double, double> pulse_range(const Grid &grid, int reset_sign);

// rho at each of As (copying the operator once per amplitude; the state is unchanged).
std::vector<double> remnant_curve(const PreisachOperator &op, const std::vector<double> &As, int reset_sign);

// The distinct remnants the discretized plant reaches on pulse_range (rho is a step function:
// it only changes where the pulse crosses a threshold), sorted ascending.
std::vector<double> reachable_levels(const PreisachOperator &op, int reset_sign);

// Distance from y to the nearest reachable level.
double distance_to_reachable(const PreisachOperator &op, double y, int reset_sign);

// max of drho over the cells whose threshold a pulse on pulse_range crosses (1/V).
double max_slope(const PreisachOperator &op, int reset_sign);

// The Vasquez baseline gain bound 2 / max slope (V per output unit); +inf for a flat curve.
double lambda_max(const PreisachOperator &op, int reset_sign);

}  // namespace remnant::sim
