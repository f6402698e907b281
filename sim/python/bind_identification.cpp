// FORC identification and the NNLS solver.
#include <nanobind/stl/pair.h>

#include "bind_common.hpp"
#include "remnant/sim/brute_preisach.hpp"
#include "remnant/sim/fast_preisach.hpp"
#include "remnant/sim/forc.hpp"

using namespace remnant::sim;
using namespace remnant::sim::py;

namespace {

using Matrix = Eigen::MatrixXd;

template <class Op>
void def_forc_data(nb::module_ &m) {
    m.def(
        "forc_data",
        [](const Op &op, const ArrayLike &alphas, const ArrayLike &betas) {
            return forc_data(op, to_vector(as_doubles(alphas, "alphas")), to_vector(as_doubles(betas, "betas"))).y;
        },
        nb::arg("op"), nb::arg("alphas"), nb::arg("betas"),
        "FORCs measured on a copy of op: from negative saturation rise to alphas[k], then descend\n"
        "through the betas <= alphas[k] (in decreasing order). Returns y (len(alphas), len(betas))\n"
        "float64: output at betas[j] on the FORC of alphas[k], NaN where betas[j] > alphas[k].");
}

}  // namespace

void bind_identification(nb::module_ &m) {
    m.def(
        "forc_levels",
        [](int n, double a_max, const std::string &placement) {
            return to_numpy(forc_levels(Grid(n, a_max, parse_thresholds(placement))));
        },
        nb::arg("n"), nb::arg("a_max"), nb::arg("thresholds") = "centres",
        "The n + 1 cell boundaries t_k -+ h/2 (V): FORCs with these alphas and betas identify every\n"
        "relay weight of the grid.");
    def_forc_data<FastPreisach>(m);
    def_forc_data<BrutePreisach>(m);
    m.def(
        "fit_weights_nnls",
        [](const ArrayLike &alphas, const ArrayLike &betas, const Eigen::Ref<const Matrix> &y, int n, double a_max,
           const std::string &placement) {
            ForcData data{to_vector(as_doubles(alphas, "alphas")), to_vector(as_doubles(betas, "betas")), y};
            return fit_weights_nnls(Grid(n, a_max, parse_thresholds(placement)), data);
        },
        nb::arg("alphas"), nb::arg("betas"), nb::arg("y"), nb::arg("n"), nb::arg("a_max"),
        nb::arg("thresholds") = "centres",
        "Non-negative least-squares fit of (n, n) weights to FORC outputs y (as from forc_data; NaN =\n"
        "not recorded) on the grid (n, a_max, thresholds). Lawson-Hanson; fine for n <= ~30.");
    m.def(
        "nnls",
        [](const Eigen::Ref<const Matrix> &A, const Eigen::Ref<const Eigen::VectorXd> &b) {
            const NnlsResult r = nnls(A, b);
            return std::make_pair(Eigen::VectorXd(r.x), r.converged);
        },
        nb::arg("A"), nb::arg("b"), "(x, converged): min ||A x - b|| subject to x >= 0 (Lawson-Hanson).");
}
