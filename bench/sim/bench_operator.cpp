// Fast (memory stack + Everett table) vs brute-force (relay grid) Preisach operator, per input
// sample, at the paper's resolution N = 500500 (n = 1000): both on the same input sequence in the
// same run. Two sequences: uniform random inputs (shallow memory) and a decaying alternating one
// (every extremum nested in the previous: the memory stack grows to hundreds of corners).
// Usage: bench_operator [samples=2000] [fast_repeats=200] [seed=1]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "remnant/sim/brute_preisach.hpp"
#include "remnant/sim/fast_preisach.hpp"

using namespace remnant::sim;
using Clock = std::chrono::steady_clock;

namespace {

void compare(const char *name, const std::vector<double> &u, FastPreisach fast, BrutePreisach brute, int repeats) {
    const size_t samples = u.size();
    std::vector<double> y_brute(samples), y_fast(samples);
    auto t0 = Clock::now();
    for (size_t k = 0; k < samples; ++k) y_brute[k] = brute.apply(u[k]);
    const double brute_ns = std::chrono::duration<double, std::nano>(Clock::now() - t0).count() / samples;

    const FastPreisach start = fast;
    double checksum = 0.0;
    t0 = Clock::now();
    for (int r = 0; r < repeats; ++r) {
        fast = start;
        for (size_t k = 0; k < samples; ++k) y_fast[k] = fast.apply(u[k]);
        checksum += y_fast[samples - 1];
    }
    const double fast_ns = std::chrono::duration<double, std::nano>(Clock::now() - t0).count() / (double(samples) * repeats);

    // stack depth and agreement, outside the timed loops
    fast = start;
    double depth_sum = 0.0, max_diff = 0.0;
    size_t depth_max = 0;
    for (size_t k = 0; k < samples; ++k) {
        max_diff = std::fmax(max_diff, std::fabs(fast.apply(u[k]) - y_brute[k]));
        depth_sum += static_cast<double>(fast.staircase().depth());
        depth_max = std::max(depth_max, fast.staircase().depth());
    }
    std::printf("%s: %zu samples, stack depth mean %.1f max %zu, max |y_fast - y_brute| = %.2g\n", name, samples,
                depth_sum / samples, depth_max, max_diff);
    std::printf("  brute force : %12.1f ns/sample\n", brute_ns);
    std::printf("  fast        : %12.1f ns/sample (x %d repeats; checksum %.6f)\n", fast_ns, repeats, checksum / repeats);
    std::printf("  ratio       : %12.0fx\n", brute_ns / fast_ns);
}

}  // namespace

int main(int argc, char **argv) {
    const int samples = argc > 1 ? std::atoi(argv[1]) : 2000;
    const int repeats = argc > 2 ? std::atoi(argv[2]) : 200;
    const unsigned seed = argc > 3 ? static_cast<unsigned>(std::atoi(argv[3])) : 1u;
    if (samples < 1 || repeats < 1) {
        std::fprintf(stderr, "usage: bench_operator [samples >= 1] [fast_repeats >= 1] [seed]\n");
        return 2;
    }
    const int n = 1000;
    const double a_max = 400.0;
    const WeightMatrix W = weights_uniform(n);
    FastPreisach fast(W, a_max, Thresholds::centres);
    BrutePreisach brute(W, a_max, Thresholds::centres);
    fast.set_random_interface(seed, 10);
    brute.set_random_interface(seed, 10);

    std::printf("Preisach operator, n = %d (N = %d relays), uniform weights, centres, a_max = %.0f V, seed %u\n", n,
                n * (n + 1) / 2, a_max, seed);
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> volts(-a_max, a_max);
    std::vector<double> u(samples);
    for (double &x : u) x = volts(rng);
    compare("uniform random inputs in [-a_max, a_max]", u, fast, brute, repeats);

    for (int k = 0; k < samples; ++k) u[k] = (k % 2 ? -1.0 : 1.0) * a_max * (1.0 - (k + 0.5) / samples);
    compare("decaying alternating inputs (nested extrema)", u, fast, brute, repeats);
    return 0;
}
