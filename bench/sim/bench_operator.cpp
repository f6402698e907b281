// Fast (memory stack + Everett table) vs brute-force (relay grid) Preisach operator, per input
// sample, at the paper's resolution N = 500500 (n = 1000), on the same random input sequence in
// the same run. Usage: bench_operator [samples=2000] [fast_repeats=200] [seed=1]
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

int main(int argc, char **argv) {
    const int samples = argc > 1 ? std::atoi(argv[1]) : 2000;
    const int repeats = argc > 2 ? std::atoi(argv[2]) : 200;
    const unsigned seed = argc > 3 ? static_cast<unsigned>(std::atoi(argv[3])) : 1u;
    const int n = 1000;
    const double a_max = 400.0;
    const WeightMatrix W = weights_uniform(n);

    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> volts(-a_max, a_max);
    std::vector<double> u(samples);
    for (double &x : u) x = volts(rng);

    FastPreisach fast(W, a_max, Thresholds::centres);
    BrutePreisach brute(W, a_max, Thresholds::centres);
    fast.set_random_interface(seed, 10);
    brute.set_random_interface(seed, 10);
    const FastPreisach fast_start = fast;

    std::vector<double> y_brute(samples), y_fast(samples);
    auto t0 = Clock::now();
    for (int k = 0; k < samples; ++k) y_brute[k] = brute.apply(u[k]);
    const double brute_ns = std::chrono::duration<double, std::nano>(Clock::now() - t0).count() / samples;

    double depth_sum = 0.0, checksum = 0.0;
    t0 = Clock::now();
    for (int r = 0; r < repeats; ++r) {
        fast = fast_start;
        for (int k = 0; k < samples; ++k) y_fast[k] = fast.apply(u[k]);
        checksum += y_fast[samples - 1];
    }
    const double fast_ns = std::chrono::duration<double, std::nano>(Clock::now() - t0).count() / (double(samples) * repeats);
    fast = fast_start;  // stack-depth statistics, outside the timed loop
    for (int k = 0; k < samples; ++k) {
        fast.apply(u[k]);
        depth_sum += static_cast<double>(fast.staircase().depth());
    }

    double max_diff = 0.0;
    for (int k = 0; k < samples; ++k) max_diff = std::fmax(max_diff, std::fabs(y_fast[k] - y_brute[k]));

    std::printf("Preisach operator, n = %d (N = %d relays), uniform weights, centres, a_max = %.0f V\n", n,
                n * (n + 1) / 2, a_max);
    std::printf("input: %d uniform random samples in [-a_max, a_max] (seed %u), from a random interface\n", samples, seed);
    std::printf("brute force : %12.1f ns/sample (%d samples)\n", brute_ns, samples);
    std::printf("fast        : %12.1f ns/sample (%d samples x %d repeats)\n", fast_ns, samples, repeats);
    std::printf("ratio       : %12.0fx\n", brute_ns / fast_ns);
    std::printf("mean stack depth %.2f corners; max |y_fast - y_brute| = %.3g (checksum %.6f)\n",
                depth_sum / samples, max_diff, checksum / repeats);
    return 0;
}
