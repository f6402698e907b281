// The two Preisach operators: FastPreisach (memory stack + shared Everett table) and
// BrutePreisach (every relay; the oracle). Both get the same Python interface.
#include <cmath>
#include <cstdio>

#include "bind_common.hpp"
#include "remnant/sim/brute_preisach.hpp"
#include "remnant/sim/fast_preisach.hpp"
#include "remnant/sim/remnant_curve.hpp"

using namespace remnant::sim;
using namespace remnant::sim::py;

namespace {

std::vector<Corner> corners_from(const nb::ndarray<const int64_t, nb::ndim<2>, nb::c_contig, nb::device::cpu> &a) {
    if (a.shape(0) > 0 && a.shape(1) != 2) throw std::invalid_argument("interface corners must be a (k, 2) array of (p, q)");
    std::vector<Corner> corners;
    for (size_t k = 0; k < a.shape(0); ++k) {
        const int64_t p = a(k, 0), q = a(k, 1);
        if (p < 0 || q < 0 || p > INT32_MAX || q > INT32_MAX) throw std::invalid_argument("interface corner out of range");
        corners.push_back({static_cast<int>(p), static_cast<int>(q)});
    }
    return corners;
}

nb::ndarray<nb::numpy, int32_t> corners_to_numpy(const std::vector<Corner> &corners) {
    std::vector<int32_t> flat;
    for (const Corner &c : corners) flat.insert(flat.end(), {c.p, c.q});
    const size_t k = corners.size();
    return to_numpy(std::move(flat), {k, 2});
}

template <class Op>
void bind_common_interface(nb::class_<Op> &cls, const char *name) {
    cls.def("__repr__",
            [name](const Op &op) {
                char buf[160];
                std::snprintf(buf, sizeof buf, "%s(n=%d, a_max=%g V, thresholds=%s, output=%.6g)", name, op.n(),
                              op.a_max(), to_string(op.grid().placement()), op.output());
                return std::string(buf);
            })
        .def(
           "__init__",
           [](Op *self, const WeightRef &W, double a_max, const std::string &placement) {
               new (self) Op(W, a_max, parse_thresholds(placement));
           },
           nb::arg("W"), nb::arg("a_max"),
            nb::arg("thresholds") = "centres",
            "W: (n, n) float64 weights (W[i, j] for alpha index i, beta index j; j <= i used, the\n"
            "rest must be 0), a_max: half-range of the plane in volts, thresholds: 'centres' or\n"
            "'nodes'. Starts in negative saturation.")
        .def_prop_ro("n", &Op::n, "Grid size: n thresholds, n(n+1)/2 relays.")
        .def_prop_ro("a_max", &Op::a_max, "Half-range of the plane (V).")
        .def_prop_ro("h", [](const Op &op) { return op.grid().h(); }, "Threshold spacing = cell width (V).")
        .def_prop_ro("thresholds", [](const Op &op) { return std::string(to_string(op.grid().placement())); },
                     "'centres' or 'nodes'.")
        .def_prop_ro("threshold_values", [](const Op &op) { return to_numpy(std::vector<double>(op.grid().thresholds())); },
                     nb::rv_policy::move, "The n thresholds t_k (V).")
        .def("set_negative_saturation", &Op::set_negative_saturation, "Every relay -1 (output -sum W).")
        .def("set_positive_saturation", &Op::set_positive_saturation, "Every relay +1 (output +sum W).")
        .def("set_random_interface", &Op::set_random_interface, nb::arg("seed"), nb::arg("depth"),
             "Negative saturation, then the seeded history +r1, -r2, +r3, ... (a_max > r1 > r2 > ...,\n"
             "`depth` extrema, uniform), then 0 V. Same seed, same interface (any operator, any platform).")
        .def(
            "set_interface",
            [](Op &op, const nb::ndarray<const int64_t, nb::ndim<2>, nb::c_contig, nb::device::cpu> &corners) {
                op.set_interface(corners_from(corners));
            },
            nb::arg("corners"),
            "A given staircase: (k, 2) int array of corners (p, q), the relays i < p, j < q (j <= i)\n"
            "are +1, the rest -1; p strictly decreasing, q strictly increasing, 0 < q <= p <= n.")
        .def("apply", &Op::apply, nb::arg("u"),
             "Apply one input value u (V) and return the output. A monotone ramp to u leaves the\n"
             "same state (rate independence), so a segment is applied as its end value.")
        .def(
            "apply_many",
            [](Op &op, const ArrayLike &us_like) {
                const DoubleArray us = as_doubles(us_like, "us");
                std::vector<double> y(us.size());
                for (size_t k = 0; k < us.size(); ++k) y[k] = op.apply(us.data()[k]);
                return to_numpy(std::move(y));
            },
            nb::arg("us"), "Apply a sequence of inputs (V); returns the output after each (float64 array).")
        .def_prop_ro("output", &Op::output, "Current output (normalized units).")
        .def(
            "relay_states",
            [](const Op &op) {
                const size_t n = static_cast<size_t>(op.n());
                std::vector<int8_t> r(n * n);
                op.relay_states(r.data());
                return to_numpy(std::move(r), {n, n});
            },
            "(n, n) int8: +1 / -1 for each relay (j <= i), 0 above the diagonal.")
        .def("copy", [](const Op &op) { return Op(op); }, "An independent copy (a FastPreisach copy shares the Everett table).")
        .def("__copy__", [](const Op &op) { return Op(op); })
        .def("__deepcopy__", [](const Op &op, nb::handle /*memo*/) { return Op(op); }, nb::arg("memo"))
        .def("remnant", &Op::rho, nb::arg("A"), nb::arg("reset_sign") = -1,
             "Remnant (normalized units) after the reset to reset_sign * a_max and back to 0, then the\n"
             "pulse 0 -> A -> 0 (A in V); reset_sign = 0: no reset, from the current interface (the\n"
             "paper's rho_{L_k}). The state is unchanged.")
        .def(
            "remnant_curve",
            [](const Op &op, const ArrayLike &As, int reset_sign) {
                return to_numpy(remnant_curve(op, to_vector(as_doubles(As, "As")), reset_sign));
            },
            nb::arg("As"), nb::arg("reset_sign") = -1, "remnant() at each amplitude of As (V); float64 array.")
        .def("slope", &Op::drho, nb::arg("A"), nb::arg("reset_sign") = -1,
             "Upper-right slope d rho / dA (1/V) from the weights: 2 * (weight of the row (A > 0) or\n"
             "column (A < 0) of A's cell that the pulse newly switches) / h; at A = 0 the side the pulse\n"
             "of reset_sign moves into (reset_sign = +1: the first cell below 0). Constant over a cell;\n"
             "the brute-force remnant changes by h * slope across the cell's threshold.")
        .def("rho_inv", &Op::rho_inv, nb::arg("y"), nb::arg("reset_sign") = -1,
             "Amplitude (V) whose remnant reaches y, by bisection on the monotone curve: the smallest |A|\n"
             "with rho(A) >= y (A >= 0) or rho(A) <= y (A <= 0), clamped to [0, a_max] (reset_sign = -1),\n"
             "[-a_max, 0] (+1) or [-a_max, a_max] (0).")
        .def("max_slope", [](const Op &op, int s) { return max_slope(op, s); }, nb::arg("reset_sign") = -1,
             "Largest slope (1/V) over the cells the pulse can reach.")
        .def("lambda_max", [](const Op &op, int s) { return lambda_max(op, s); }, nb::arg("reset_sign") = -1,
             "Vasquez baseline gain bound 2 / max slope (V per normalized unit); inf for a flat curve.")
        .def(
            "reachable_levels", [](const Op &op, int s) { return to_numpy(reachable_levels(op, s)); },
            nb::arg("reset_sign") = -1,
            "Sorted distinct remnants the discretized plant can reach after the reset (rho is a step function).")
        .def(
            "distance_to_reachable", [](const Op &op, double y, int s) { return distance_to_reachable(op, y, s); },
            nb::arg("y"), nb::arg("reset_sign") = -1, "Distance from y to the nearest reachable level.");
}

}  // namespace

void bind_operators(nb::module_ &m) {
    nb::class_<FastPreisach> fast(m, "FastPreisach",
                                  "Preisach operator as a memory stack of dominant extrema (wiping-out) plus an\n"
                                  "Everett table: O(log depth) per input sample, independent of N.");
    bind_common_interface(fast, "FastPreisach");
    fast.def_prop_ro(
            "stack", [](const FastPreisach &op) { return corners_to_numpy(op.staircase().corners()); }, nb::rv_policy::move,
            "(k, 2) int32 corners (p, q) of the staircase interface: relays i < p, j < q are +1. Corner m\n"
            "is a dominant extremum pair: p = #{t < max}, q = #{t <= min} (q < next q, p > next p).")
        .def_prop_rw("gain", &FastPreisach::gain, &FastPreisach::set_gain, "Output gain (multiplies the output).")
        .def_prop_rw("offset", &FastPreisach::offset, &FastPreisach::set_offset, "Output offset (normalized units).")
        .def_prop_ro("weights", [](const FastPreisach &op) { return WeightMatrix(op.table()->weights()); },
                     nb::rv_policy::move, "(n, n) weights (a copy).");
    nb::class_<BrutePreisach> brute(m, "BrutePreisach",
                                    "Preisach operator as the full relay grid (int8 states): O(N) per input sample.\n"
                                    "The oracle the fast operator is tested against.");
    bind_common_interface(brute, "BrutePreisach");
    brute.def_prop_ro("weights", [](const BrutePreisach &op) { return WeightMatrix(op.weights()); }, nb::rv_policy::move,
                      "(n, n) weights (a copy).");
}
