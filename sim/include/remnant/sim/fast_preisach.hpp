// The fast Preisach operator: the staircase memory (wiping-out is the popping and clipping of
// corners) plus a shared Everett table. Cost per input sample: amortized O(log depth),
// independent of N. Output = gain * (2 * sum_U w - sum w) + offset.
#pragma once
#include "remnant/sim/everett.hpp"
#include "remnant/sim/preisach_operator.hpp"

namespace remnant::sim {

class FastPreisach final : public PreisachOperator {
public:
    FastPreisach(EverettPtr table, const Grid &grid);  // table->n() must equal grid.n()
    FastPreisach(const WeightRef &W, double a_max, Thresholds placement);

    double apply(double u) override;
    // The input as threshold counts a = a(u), d = d(u) (no checks: the batch plant's path).
    double apply_counts(int a, int d) {
        stair_.apply(a, d, *table_);
        return output();
    }
    double output() const override { return gain_ * (2.0 * stair_.up_weight() - table_->total()) + offset_; }
    void set_negative_saturation() override { stair_.clear(); }
    void set_positive_saturation() override { stair_.set_full(n(), *table_); }
    void set_interface(const std::vector<Corner> &corners) override { stair_.set(corners, *table_); }
    void relay_states(int8_t *out) const override { stair_.relay_states(n(), out); }
    std::unique_ptr<PreisachOperator> clone() const override { return std::make_unique<FastPreisach>(*this); }

    // Upper-right slope of rho from the weights (sim/README.md): 2 * gain * (weight of the
    // cell's row (A > 0) or column (A < 0) that the pulse newly switches) / h, in 1/V; at A = 0
    // the side the pulse of reset_sign moves into (slope_cell()).
    double drho(double A, int reset_sign) const override;

    const Staircase &staircase() const { return stair_; }
    const EverettPtr &table() const { return table_; }
    double gain() const { return gain_; }
    double offset() const { return offset_; }
    void set_gain(double gain);      // throws unless finite
    void set_offset(double offset);  // throws unless finite

private:
    EverettPtr table_;
    Staircase stair_;
    double gain_ = 1.0;
    double offset_ = 0.0;
};

}  // namespace remnant::sim
