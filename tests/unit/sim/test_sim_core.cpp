// CMocka tests of the sim's C++ core without Python: fast operator == brute-force oracle relay
// by relay, the staircase invariants, the coupled batch plant, NNLS on a FORC fit.
#include <cmath>
#include <cstdarg>
#include <cstddef>
#include <cstdint>
#include <csetjmp>
#include <random>
#include <vector>

#include "remnant/sim/batch_plant.hpp"
#include "remnant/sim/brute_preisach.hpp"
#include "remnant/sim/fast_preisach.hpp"
#include "remnant/sim/forc.hpp"

// Last: cmocka defines macros (fail, ...) that clash with the standard library's names.
extern "C" {
#include <cmocka.h>
}

using namespace remnant::sim;

namespace {

WeightMatrix random_weights(int n, std::mt19937_64 &rng) {
    std::uniform_real_distribution<double> U(0.0, 1.0);
    WeightMatrix W = WeightMatrix::Zero(n, n);
    for (int i = 0; i < n; ++i)
        for (int j = 0; j <= i; ++j) W(i, j) = U(rng);
    return W;
}

void fast_equals_brute(void **) {
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> volts(-1.2, 1.2);
    for (int n : {1, 2, 7, 25}) {
        for (Thresholds placement : {Thresholds::centres, Thresholds::nodes}) {
            if (placement == Thresholds::nodes && n < 2) continue;
            const WeightMatrix W = random_weights(n, rng);
            FastPreisach fast(W, 1.0, placement);
            BrutePreisach brute(W, 1.0, placement);
            std::vector<int8_t> rf(n * n), rb(n * n);
            for (int k = 0; k < 2000; ++k) {
                // every 5th input exactly on a threshold: the rule's strict inequalities matter
                const double u = k % 5 ? volts(rng) : fast.grid().threshold(static_cast<int>(rng() % n));
                const double yf = fast.apply(u), yb = brute.apply(u);
                fast.relay_states(rf.data());
                brute.relay_states(rb.data());
                assert_memory_equal(rf.data(), rb.data(), rf.size());
                assert_true(std::fabs(yf - yb) < 1e-12);
                const auto &c = fast.staircase().corners();
                for (size_t m = 1; m < c.size(); ++m) assert_true(c[m].p < c[m - 1].p && c[m].q > c[m - 1].q);
            }
        }
    }
}

void coupled_batch_plant(void **) {
    BatchPlantConfig cfg;
    cfg.channels = 9;
    cfg.rows = cfg.cols = 3;
    cfg.coupling = 0.25;
    cfg.tables = {make_everett(weights_uniform(16))};
    BatchPlant plant(cfg);
    const int32_t ch[2] = {4, 5};  // the centre and its right neighbour
    const double v[2] = {0.8, 0.4};
    plant.apply(ch, v, 2);
    FastPreisach ref(cfg.tables[0], plant.grid());
    assert_true(std::fabs(plant.output(4) - FastPreisach(ref).apply(0.8 + 0.25 * 0.4)) < 1e-14);
    assert_true(std::fabs(plant.output(5) - FastPreisach(ref).apply(0.4 + 0.25 * 0.8)) < 1e-14);
    assert_true(std::fabs(plant.output(1) - FastPreisach(ref).apply(0.25 * 0.8)) < 1e-14);
    assert_true(plant.output(0) == ref.output());  // diagonal: not a neighbour
    const int32_t bad = 9;
    bool threw = false;
    try {
        plant.apply(&bad, v, 1);
    } catch (const std::invalid_argument &) {
        threw = true;
    }
    assert_true(threw);
}

void forc_fit_recovers_weights(void **) {
    std::mt19937_64 rng(5);
    const WeightMatrix W = random_weights(6, rng);
    FastPreisach plant(W, 2.0, Thresholds::centres);
    const std::vector<double> levels = forc_levels(plant.grid());
    const WeightMatrix fit = fit_weights_nnls(plant.grid(), forc_data(plant, levels, levels));
    assert_true((fit - W).cwiseAbs().maxCoeff() < 1e-9);
}

}  // namespace

int main() {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(fast_equals_brute),
        cmocka_unit_test(coupled_batch_plant),
        cmocka_unit_test(forc_fit_recovers_weights),
    };
    return cmocka_run_group_tests(tests, nullptr, nullptr);
}
