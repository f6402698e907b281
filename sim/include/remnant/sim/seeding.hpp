// Portable seeded randomness for interfaces: splitmix64 gives the same numbers on every
// platform and standard library (std:: distributions are implementation-defined).
#pragma once
#include <cstdint>

namespace remnant::sim {

inline uint64_t splitmix64(uint64_t &state) {
    uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

// Uniform in (0, 1), 53 random bits.
inline double unit_open(uint64_t &state) { return (static_cast<double>(splitmix64(state) >> 11) + 0.5) * 0x1.0p-53; }

// An independent seed for stream `index` (e.g. a channel) of a seed.
inline uint64_t derive_seed(uint64_t seed, uint64_t index) {
    uint64_t state = seed ^ (0xD1B54A32D192ED03ull * (index + 1));
    return splitmix64(state);
}

}  // namespace remnant::sim
