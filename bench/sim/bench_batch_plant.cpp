// Batch plant throughput at the paper's resolution: 1024 channels sharing one 1000-grid Everett
// table, per-channel gain and offset, random interfaces; full-mirror remnant iterations of 4
// segments per channel (reset to -a_max, 0, pulse to A_k, 0), one core.
// Usage: bench_batch_plant [iterations=1000] [coupling=0]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <numeric>
#include <random>
#include <vector>

#include "remnant/sim/batch_plant.hpp"

using namespace remnant::sim;
using Clock = std::chrono::steady_clock;

int main(int argc, char **argv) {
    const int iterations = argc > 1 ? std::atoi(argv[1]) : 1000;
    const double coupling = argc > 2 ? std::atof(argv[2]) : 0.0;
    const int channels = 1024, n = 1000;
    const double a_max = 400.0;

    BatchPlantConfig cfg;
    cfg.channels = channels;
    cfg.tables = {make_everett(weights_uniform(n))};
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> spread(-0.05, 0.05), amplitude(0.0, a_max);
    for (int c = 0; c < channels; ++c) {
        cfg.gain.push_back(1.0 + 4 * spread(rng));
        cfg.offset.push_back(spread(rng));
    }
    cfg.a_max = a_max;
    cfg.coupling = coupling;
    cfg.rows = 32;
    cfg.cols = 32;
    BatchPlant plant(cfg);
    plant.set_random_interfaces(7, 10);

    std::vector<int32_t> all(channels);
    std::iota(all.begin(), all.end(), 0);
    std::vector<double> reset(channels, -a_max), zero(channels, 0.0), pulse(channels), y(channels);
    std::vector<std::vector<double>> amplitudes(16, std::vector<double>(channels));
    for (auto &a : amplitudes)
        for (double &x : a) x = amplitude(rng);

    double checksum = 0.0;
    const auto t0 = Clock::now();
    for (int it = 0; it < iterations; ++it) {
        plant.apply(all.data(), reset.data(), all.size());
        plant.apply(all.data(), zero.data(), all.size());
        plant.apply(all.data(), amplitudes[it % amplitudes.size()].data(), all.size());
        plant.apply(all.data(), zero.data(), all.size());
        plant.measure(all.data(), all.size(), y.data());
        checksum += y[it % channels];
    }
    const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    const double segments = 4.0 * channels * iterations;
    std::printf("batch plant: %d channels, shared n = %d Everett table (N = %d), per-channel gain/offset, "
                "random interfaces, coupling %.3g (32 x 32)\n", channels, n, n * (n + 1) / 2, coupling);
    std::printf("%d iterations x 4 segments x %d channels (+ 1 measurement each) in %.3f s\n", iterations, channels, seconds);
    std::printf("throughput : %.3g channel-segments/s (%.1f ns/segment, measurements included)\n", segments / seconds,
                1e9 * seconds / segments);
    std::printf("checksum %.6f\n", checksum);
    return 0;
}
