// Many channels of the plant at once (a mirror of >= 1024 actuators): each channel a fast
// Preisach operator with its own interface, its weights one of a small list of shared Everett
// tables, with a per-channel output gain and offset.
//
// Optional neighbour coupling on a rows x cols layout (channel = r * cols + c): channel i sees
// the effective input u_i = v_i + coupling * (sum of its 4-neighbours' drive voltages v_j).
//
// Two ways to drive it:
// * apply(): one batch of simultaneous segments (every listed channel ramps linearly from its
//   voltage to its target over the same interval). Each u_i is then a linear function of that
//   one time parameter, hence monotone, so applying the end value of u_i is exact.
// * schedule() + advance() (time-true): every segment is a ramp in time. It starts at the time
//   it is scheduled, or when the channel's previous ramp ends if that is later, and runs at its
//   slew to its voltage. Every v_j is then piecewise linear in time, so u_i is piecewise linear
//   with breakpoints at the ramp starts and ends of channel i and its neighbours; advance()
//   applies u_i at each of those breakpoints in time order, which hits every extremum of u_i
//   exactly (the Preisach operator is rate-independent: only the sequence of extrema counts).
//   A measured ramp is measured at its end. With coupling 0 only the ramp ends count.
#pragma once
#include <cstdint>
#include <deque>
#include <queue>
#include <random>
#include <unordered_map>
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
    // Throws if timed ramps are still pending (schedule() and apply() do not mix in time).
    // True outputs plus seeded Gaussian sensor noise (reproducible for a given seed and call
    // sequence).
    void measure(const int32_t *channels, size_t count, double *out);

    // Time-true drive (times in seconds >= 0 on any monotone clock). Segment k: channel channels[k]
    // ramps to volts[k] at slews[k] (V/s, > 0), starting at max(t, now(), end of the channel's
    // previous ramp); a channel may appear several times (its ramps queue in order). end[k]
    // receives the ramp's end time; if measure[k] != 0 a measurement (with noise) is taken at that
    // end and tickets[k] receives its ticket for take(), else -1. measure and tickets may be null.
    // Validated before anything changes (range, NaN/inf, slew <= 0).
    void schedule(const int32_t *channels, const double *volts, const double *slews, const uint8_t *measure,
                  size_t count, double t, double *end, int64_t *tickets);
    // Applies every breakpoint and measurement up to time t (t below now() does nothing).
    void advance(double t);
    double now() const { return now_; }
    // End of the last scheduled ramp (<= now() when nothing is pending).
    double settled_time() const { return settled_; }
    bool pending() const { return !events_.empty(); }
    // The measurement of a ticket, once advance() passed its time: true and *value set, the
    // ticket forgotten; false if it is not (or no longer) known.
    bool take(int64_t ticket, double *value);

    double output(int channel) const { return ops_[checked(channel)].output(); }
    const std::vector<double> &voltages() const { return volts_; }
    const FastPreisach &channel(int channel) const { return ops_[checked(channel)]; }

    // Every channel: negative saturation, then its own seeded random history (the channel
    // seeds derive from seed); drive voltages back to 0, pending ramps and tickets dropped.
    void set_random_interfaces(uint64_t seed, int depth);
    void set_negative_saturation();

    // The channel's remnant curve on its own (neighbours at 0 V), state unchanged.
    double remnant(int channel, double A, int reset_sign) const;

private:
    struct Ramp {
        double t0, t1, v0, v1;
    };
    struct Event {  // a breakpoint (kind 0: ramp start, 1: ramp end) or a measurement (kind 2)
        double t;
        int kind;
        uint64_t order;
        int32_t ch;
        int64_t ticket;
        bool operator>(const Event &o) const {
            if (t != o.t) return t > o.t;
            if (kind != o.kind) return kind > o.kind;  // breakpoints before measurements
            return order > o.order;
        }
    };

    size_t checked(int channel) const;  // throws std::out_of_range-like invalid_argument
    double effective_input(size_t ch) const;
    uint32_t next_stamp();
    template <class F>
    void for_each_neighbour(size_t ch, F f) const;
    double voltage_at(size_t ch, double t);         // retires ramps ended by t (t never decreases)
    double effective_input_at(size_t ch, double t);
    void on_event(const Event &e);
    void clear_timeline();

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

    // timeline of the time-true drive; volts_ holds each channel's voltage after its retired ramps
    std::vector<std::deque<Ramp>> ramps_;
    std::vector<double> last_end_;  // of each channel's last scheduled ramp
    std::priority_queue<Event, std::vector<Event>, std::greater<Event>> events_;
    std::unordered_map<int64_t, double> results_;
    double now_ = 0.0, settled_ = 0.0;  // the clock starts at 0 s
    uint64_t order_ = 0;
    int64_t next_ticket_ = 0;
};

}  // namespace remnant::sim
