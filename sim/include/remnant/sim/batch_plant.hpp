// Many channels of the plant at once (a mirror of >= 1024 actuators): each channel a fast
// Preisach operator with its own interface, its weights one of a small list of shared Everett
// tables, with a per-channel output gain and offset.
//
// Optional neighbour coupling on a rows x cols layout (channel = r * cols + c): channel i sees
// the effective input u_i = v_i + coupling * (sum of its 4-neighbours' drive voltages v_j).
// A batch of segments is simultaneous: every listed channel ramps linearly from its voltage to
// its target over the same interval. Each u_i is then a linear function of that one time
// parameter, hence monotone, so applying the end value of u_i is exact (rate independence).
#pragma once
#include <cstdint>
#include <random>
#include <vector>

#include "remnant/sim/fast_preisach.hpp"

namespace remnant::sim {

struct BatchPlantConfig {
    int channels = 1024;
    std::vector<EverettPtr> tables;   // at least one, all of the grid's n
    std::vector<int> table_index;     // per channel; empty -> every channel uses table 0
    std::vector<double> gain;         // per channel; empty -> 1
    std::vector<double> offset;       // per channel; empty -> 0
    double a_max = 1.0;               // V
    Thresholds placement = Thresholds::centres;
    double noise_sigma = 0.0;         // sensor noise (output units), added by measure()
    uint64_t seed = 0;                // of the sensor noise
    double coupling = 0.0;            // fraction of a neighbour's drive voltage seen
    int rows = 0, cols = 0;           // layout; 0 x 0 -> 1 x channels
};

class BatchPlant {
public:
    // Throws std::invalid_argument on inconsistent configuration (sizes, indices, NaN, ...).
    explicit BatchPlant(const BatchPlantConfig &config);

    int channels() const { return static_cast<int>(ops_.size()); }
    const Grid &grid() const { return grid_; }

    // One batch of simultaneous ramp segments: channel channels[k] ramps to volts[k] (V).
    // Validated before anything changes (index range, NaN/inf, duplicates).
    void apply(const int32_t *channels, const double *volts, size_t count);
    // True outputs plus seeded Gaussian sensor noise (reproducible for a given seed and call
    // sequence).
    void measure(const int32_t *channels, size_t count, double *out);

    double output(int channel) const { return ops_[checked(channel)].output(); }
    const std::vector<double> &voltages() const { return volts_; }
    const FastPreisach &channel(int channel) const { return ops_[checked(channel)]; }

    // Every channel: negative saturation, then its own seeded random history (the channel
    // seeds derive from seed); drive voltages back to 0.
    void set_random_interfaces(uint64_t seed, int depth);
    void set_negative_saturation();

    // The channel's remnant curve on its own (neighbours at 0 V), state unchanged.
    double remnant(int channel, double A, int reset_sign) const;

private:
    size_t checked(int channel) const;  // throws std::out_of_range-like invalid_argument
    double effective_input(size_t ch) const;
    uint32_t next_stamp();

    Grid grid_;
    std::vector<FastPreisach> ops_;
    std::vector<double> volts_;
    double coupling_;
    int rows_, cols_;
    double noise_sigma_;
    std::mt19937_64 noise_rng_;
    std::normal_distribution<double> normal_{0.0, 1.0};
    std::vector<uint32_t> stamp_;  // duplicate / affected-channel detection per batch
    uint32_t batch_ = 0;
};

}  // namespace remnant::sim
