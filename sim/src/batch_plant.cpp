#include "remnant/sim/batch_plant.hpp"

#include "remnant/sim/seeding.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace remnant::sim {

namespace {

template <class T>
void require_per_channel(const std::vector<T> &v, int channels, const char *name) {
    if (!v.empty() && v.size() != static_cast<size_t>(channels))
        throw std::invalid_argument(std::string("BatchPlant: ") + name + " has " + std::to_string(v.size()) +
                                    " entries, expected one per channel (" + std::to_string(channels) + ")");
}

}  // namespace

BatchPlant::BatchPlant(const BatchPlantConfig &cfg)
    : grid_(cfg.tables.empty() || !cfg.tables[0] ? 1 : cfg.tables[0]->n(), cfg.a_max, cfg.placement),
      coupling_(cfg.coupling),
      rows_(cfg.rows),
      cols_(cfg.cols),
      noise_sigma_(cfg.noise_sigma),
      noise_rng_(cfg.seed) {
    if (cfg.channels < 1) throw std::invalid_argument("BatchPlant: channels must be >= 1");
    if (cfg.tables.empty()) throw std::invalid_argument("BatchPlant: at least one weight table is needed");
    for (const EverettPtr &t : cfg.tables)
        if (!t || t->n() != grid_.n())
            throw std::invalid_argument("BatchPlant: every weight matrix must be " + std::to_string(grid_.n()) +
                                        " x " + std::to_string(grid_.n()));
    require_per_channel(cfg.table_index, cfg.channels, "table_index");
    require_per_channel(cfg.gain, cfg.channels, "gain");
    require_per_channel(cfg.offset, cfg.channels, "offset");
    if (!(noise_sigma_ >= 0.0) || !std::isfinite(noise_sigma_))
        throw std::invalid_argument("BatchPlant: noise_sigma must be finite and >= 0");
    if (!std::isfinite(coupling_)) throw std::invalid_argument("BatchPlant: coupling must be finite");
    if (rows_ == 0 && cols_ == 0) {
        rows_ = 1;
        cols_ = cfg.channels;
    }
    if (rows_ < 1 || cols_ < 1 || static_cast<long long>(rows_) * cols_ != cfg.channels)
        throw std::invalid_argument("BatchPlant: rows x cols (" + std::to_string(rows_) + " x " +
                                    std::to_string(cols_) + ") must equal channels (" +
                                    std::to_string(cfg.channels) + ")");
    ops_.reserve(cfg.channels);
    for (int ch = 0; ch < cfg.channels; ++ch) {
        const int t = cfg.table_index.empty() ? 0 : cfg.table_index[ch];
        if (t < 0 || t >= static_cast<int>(cfg.tables.size()))
            throw std::invalid_argument("BatchPlant: table_index[" + std::to_string(ch) + "] = " + std::to_string(t) +
                                        " is out of range (" + std::to_string(cfg.tables.size()) + " tables)");
        ops_.emplace_back(cfg.tables[t], grid_);
        if (!cfg.gain.empty()) ops_.back().set_gain(cfg.gain[ch]);
        if (!cfg.offset.empty()) ops_.back().set_offset(cfg.offset[ch]);
    }
    volts_.assign(cfg.channels, 0.0);
    stamp_.assign(cfg.channels, 0);
    ramps_.resize(cfg.channels);
    last_end_.assign(cfg.channels, 0.0);
}

size_t BatchPlant::checked(int channel) const {
    if (channel < 0 || channel >= channels())
        throw std::invalid_argument("channel " + std::to_string(channel) + " is out of range [0, " +
                                    std::to_string(channels()) + ")");
    return static_cast<size_t>(channel);
}

uint32_t BatchPlant::next_stamp() {
    if (++batch_ == 0) {  // wrapped: forget every old stamp
        stamp_.assign(stamp_.size(), 0);
        batch_ = 1;
    }
    return batch_;
}

template <class F>
void BatchPlant::for_each_neighbour(size_t ch, F f) const {
    const int r = static_cast<int>(ch) / cols_, c = static_cast<int>(ch) % cols_;
    if (r > 0) f(ch - cols_);
    if (r + 1 < rows_) f(ch + cols_);
    if (c > 0) f(ch - 1);
    if (c + 1 < cols_) f(ch + 1);
}

double BatchPlant::effective_input(size_t ch) const {
    double neighbours = 0.0;
    for_each_neighbour(ch, [&](size_t j) { neighbours += volts_[j]; });
    return volts_[ch] + coupling_ * neighbours;
}

void BatchPlant::apply(const int32_t *channels, const double *volts, size_t count) {
    if (pending()) throw std::invalid_argument("apply: timed ramps are pending (advance() past settled_time() first)");
    // Validate the whole batch first: a rejected batch changes nothing.
    const uint32_t listed = next_stamp();
    for (size_t k = 0; k < count; ++k) {
        const size_t ch = checked(channels[k]);
        if (!std::isfinite(volts[k]))
            throw std::invalid_argument("voltage for channel " + std::to_string(ch) + " is not finite");
        if (stamp_[ch] == listed)
            throw std::invalid_argument("channel " + std::to_string(ch) + " appears twice in one batch");
        stamp_[ch] = listed;
    }
    for (size_t k = 0; k < count; ++k) volts_[channels[k]] = volts[k];
    if (coupling_ == 0.0) {
        for (size_t k = 0; k < count; ++k) ops_[channels[k]].apply(volts[k]);
        return;
    }
    // Coupled: every listed channel and its neighbours see a new (monotone) effective input.
    const uint32_t affected = next_stamp();
    auto visit = [&](size_t ch) {
        if (stamp_[ch] == affected) return;
        stamp_[ch] = affected;
        ops_[ch].apply(effective_input(ch));
    };
    for (size_t k = 0; k < count; ++k) {
        const size_t ch = channels[k];
        visit(ch);
        for_each_neighbour(ch, visit);
    }
}

void BatchPlant::schedule(const int32_t *channels, const double *volts, const double *slews, const uint8_t *measure,
                          size_t count, double t, double *end, int64_t *tickets) {
    if (!std::isfinite(t)) throw std::invalid_argument("schedule: time is not finite");
    for (size_t k = 0; k < count; ++k) {
        const size_t ch = checked(channels[k]);
        if (!std::isfinite(volts[k]))
            throw std::invalid_argument("voltage for channel " + std::to_string(ch) + " is not finite");
        if (!(slews[k] > 0.0) || !std::isfinite(slews[k]))
            throw std::invalid_argument("slew for channel " + std::to_string(ch) + " must be finite and > 0 V/s");
    }
    const double t_in = std::max(t, now_);
    for (size_t k = 0; k < count; ++k) {
        const size_t ch = static_cast<size_t>(channels[k]);
        const double v0 = ramps_[ch].empty() ? volts_[ch] : ramps_[ch].back().v1, v1 = volts[k];
        const double t0 = std::max(t_in, last_end_[ch]);
        const double t1 = t0 + std::fabs(v1 - v0) / slews[k];
        if (t1 > t0) {  // a ramp that moves: its breakpoints
            ramps_[ch].push_back({t0, t1, v0, v1});
            if (coupling_ != 0.0) events_.push({t0, 0, order_++, channels[k], -1});
            events_.push({t1, 1, order_++, channels[k], -1});
        }
        last_end_[ch] = t1;
        settled_ = std::max(settled_, t1);
        if (end) end[k] = t1;
        int64_t ticket = -1;
        if (measure && measure[k]) {
            ticket = next_ticket_++;
            events_.push({t1, 2, order_++, channels[k], ticket});
        }
        if (tickets) tickets[k] = ticket;
    }
}

double BatchPlant::voltage_at(size_t ch, double t) {
    std::deque<Ramp> &q = ramps_[ch];
    while (!q.empty() && q.front().t1 <= t) {
        volts_[ch] = q.front().v1;
        q.pop_front();
    }
    if (q.empty() || q.front().t0 >= t) return volts_[ch];
    const Ramp &r = q.front();
    return r.v0 + (r.v1 - r.v0) * ((t - r.t0) / (r.t1 - r.t0));
}

double BatchPlant::effective_input_at(size_t ch, double t) {
    double neighbours = 0.0;
    for_each_neighbour(ch, [&](size_t j) { neighbours += voltage_at(j, t); });
    return voltage_at(ch, t) + coupling_ * neighbours;
}

void BatchPlant::on_event(const Event &e) {
    const size_t ch = static_cast<size_t>(e.ch);
    if (e.kind == 2) {
        // the neighbours may be mid-ramp: their contribution up to now counts
        if (coupling_ != 0.0) ops_[ch].apply(effective_input_at(ch, e.t));
        double y = ops_[ch].output();
        if (noise_sigma_ > 0.0) y += noise_sigma_ * normal_(noise_rng_);
        results_[e.ticket] = y;
        return;
    }
    if (coupling_ == 0.0) {  // u = v, monotone along its own ramp: its end is its extremum
        ops_[ch].apply(voltage_at(ch, e.t));
        return;
    }
    ops_[ch].apply(effective_input_at(ch, e.t));
    for_each_neighbour(ch, [&](size_t j) { ops_[j].apply(effective_input_at(j, e.t)); });
}

void BatchPlant::advance(double t) {
    if (std::isnan(t)) throw std::invalid_argument("advance: time is NaN");
    while (!events_.empty() && events_.top().t <= t) {
        const Event e = events_.top();
        events_.pop();
        now_ = std::max(now_, e.t);
        on_event(e);
    }
    if (t > now_ && std::isfinite(t)) now_ = t;
}

bool BatchPlant::take(int64_t ticket, double *value) {
    const auto it = results_.find(ticket);
    if (it == results_.end()) return false;
    *value = it->second;
    results_.erase(it);
    return true;
}

void BatchPlant::clear_timeline() {
    for (std::deque<Ramp> &q : ramps_) q.clear();
    events_ = {};
    results_.clear();
    last_end_.assign(last_end_.size(), now_);
}

void BatchPlant::measure(const int32_t *channels, size_t count, double *out) {
    if (pending()) throw std::invalid_argument("measure: timed ramps are pending (use the tickets of schedule())");
    for (size_t k = 0; k < count; ++k) checked(channels[k]);
    for (size_t k = 0; k < count; ++k) {
        out[k] = ops_[channels[k]].output();
        if (noise_sigma_ > 0.0) out[k] += noise_sigma_ * normal_(noise_rng_);
    }
}

void BatchPlant::set_random_interfaces(uint64_t seed, int depth) {
    for (size_t ch = 0; ch < ops_.size(); ++ch) ops_[ch].set_random_interface(derive_seed(seed, ch), depth);
    volts_.assign(volts_.size(), 0.0);
    clear_timeline();
}

void BatchPlant::set_negative_saturation() {
    for (FastPreisach &op : ops_) op.set_negative_saturation();
    volts_.assign(volts_.size(), 0.0);
    clear_timeline();
}

double BatchPlant::remnant(int channel, double A, int reset_sign) const {
    return ops_[checked(channel)].rho(A, reset_sign);
}

}  // namespace remnant::sim
