// Grid thresholds and weight matrices.
#include "bind_common.hpp"
#include "remnant/sim/weights.hpp"

using namespace remnant::sim;
using namespace remnant::sim::py;

void bind_weights(nb::module_ &m) {
    m.def(
        "thresholds",
        [](int n, double a_max, const std::string &placement) {
            return to_numpy(std::vector<double>(Grid(n, a_max, parse_thresholds(placement)).thresholds()));
        },
        nb::arg("n"), nb::arg("a_max"), nb::arg("thresholds") = "centres",
        "The n relay thresholds t_k in volts (alpha_k = beta_k = t_k): 'centres' puts them at\n"
        "-a_max + (k + 1/2) * 2 a_max / n, 'nodes' at -a_max + k * 2 a_max / (n - 1).");
    m.def("weights_uniform", &weights_uniform, nb::arg("n"),
          "(n, n) float64 weights, every relay (j <= i) 1/N with N = n(n+1)/2, zeros above the\n"
          "diagonal: the paper's plant at n = 1000. Sum 1, so outputs lie in [-1, 1].");
    m.def(
        "weights_gaussian",
        [](int n, double a_max, double mu, double s_w, double s_c, const std::string &placement) {
            return weights_gaussian(Grid(n, a_max, parse_thresholds(placement)), mu, s_w, s_c);
        },
        nb::arg("n"), nb::arg("a_max"), nb::arg("mu"), nb::arg("s_w"), nb::arg("s_c"), nb::arg("thresholds") = "centres",
        "(n, n) float64 weights concentrated near the diagonal, evaluated at the thresholds\n"
        "(alpha, beta) = (t_i, t_j): exp(-((alpha-beta)/2 - mu)^2 / (2 s_w^2)) *\n"
        "exp(-((alpha+beta)/2)^2 / (2 s_c^2)), normalized to sum 1. a_max, mu, s_w, s_c in volts.");
    m.def(
        "validate_weights", [](const WeightRef &W) { validate_weights(W); }, nb::arg("W"),
        "Raise ValueError unless W is a square float matrix, finite, non-negative, zero above the diagonal.");
}
