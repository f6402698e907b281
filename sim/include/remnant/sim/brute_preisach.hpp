// The brute-force Preisach operator: every relay of the grid as an int8 state, O(N) per input
// sample. It shares no code with the fast operator's update and is the oracle it is tested
// against.
#pragma once
#include "remnant/sim/preisach_operator.hpp"
#include "remnant/sim/weights.hpp"

namespace remnant::sim {

class BrutePreisach final : public PreisachOperator {
public:
    BrutePreisach(const WeightRef &W, double a_max, Thresholds placement);

    double apply(double u) override;
    double output() const override { return output_; }
    void set_negative_saturation() override;
    void set_positive_saturation() override;
    void set_interface(const std::vector<Corner> &corners) override;
    void relay_states(int8_t *out) const override;
    std::unique_ptr<PreisachOperator> clone() const override { return std::make_unique<BrutePreisach>(*this); }

    // Slope from the relay states after the reset: 2 * (weight of the cell's row / column whose
    // relays the pulse newly switches and the return to 0 leaves switched) / h.
    double drho(double A, int reset_sign) const override;

    const WeightMatrix &weights() const { return w_; }
    const std::vector<int8_t> &states() const { return r_; }

private:
    double sum_output() const;

    WeightMatrix w_;
    std::vector<int8_t> r_;  // row-major n x n, 0 above the diagonal
    double output_;
};

}  // namespace remnant::sim
