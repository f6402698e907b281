// What both Preisach operators (the brute-force oracle and the fast one) share: a grid, the
// relay rule, saturations and interfaces, and the remnant curve of remnant_model.hpp.
//
// Rate independence: the relay rule only looks at where the input is, not how fast it got
// there, so a monotone ramp segment from the current input to u leaves exactly the state that
// applying the single value u leaves. Every "segment" here is therefore applied as its end value.
#pragma once
#include <cstdint>
#include <memory>
#include <vector>

#include "remnant/sim/grid.hpp"
#include "remnant/sim/remnant_model.hpp"
#include "remnant/sim/staircase.hpp"

namespace remnant::sim {

class PreisachOperator : public RemnantModel {
public:
    explicit PreisachOperator(const Grid &grid) : grid_(grid) {}

    const Grid &grid() const { return grid_; }
    int n() const { return grid_.n(); }
    double a_max() const override { return grid_.a_max(); }

    // Apply one input value (V); returns the output after it. Throws on NaN.
    virtual double apply(double u) = 0;
    virtual double output() const = 0;
    virtual void set_negative_saturation() = 0;  // every relay -1
    virtual void set_positive_saturation() = 0;  // every relay +1
    // A given staircase (staircase.hpp); throws std::invalid_argument if it is not one.
    virtual void set_interface(const std::vector<Corner> &corners) = 0;
    // Row-major n x n relay states into out: +1 / -1 for j <= i, 0 above the diagonal.
    virtual void relay_states(int8_t *out) const = 0;
    virtual std::unique_ptr<PreisachOperator> clone() const = 0;

    // Negative saturation, then the seeded random history of random_history(), ending at 0.
    void set_random_interface(uint64_t seed, int depth);

    // RemnantModel (see remnant_model.hpp); reset_sign 0 means no reset: the pulse
    // 0 -> A -> 0 from the current interface (the paper's rho_{L_k}). The state is unchanged.
    double rho(double A, int reset_sign) const override;
    double rho_inv(double y, int reset_sign) const override;

    // The operator after the reset of the remnant curve: reset_sign * a_max then 0, or only 0
    // for reset_sign = 0 (the interface every pulse of rho(., reset_sign) starts from).
    std::unique_ptr<PreisachOperator> after_reset(int reset_sign) const;

protected:
    // Where drho(A, reset_sign) is taken: the pulse's side (A > 0 rows, A < 0 columns; A = 0 is
    // on the side the pulse of reset_sign moves into: columns for +1, rows otherwise) and the
    // cell: the upper-right one (Grid::cell_of); at A = 0 the first threshold the pulse crosses,
    // found by exact threshold counts (0 may be a cell boundary).
    struct SlopeCell {
        bool rows;  // true: a positive pulse switches row `k` up; false: a negative one column `k` down
        int k;
    };
    SlopeCell slope_cell(double A, int reset_sign) const;

private:
    Grid grid_;
};

// Throws std::invalid_argument unless reset_sign is -1, 0 or +1.
void require_reset_sign(int reset_sign);

// Apply the remnant-curve input: reset (reset_sign * a_max, then 0; nothing for 0), then the
// pulse 0 -> A -> 0. Returns the remnant.
double apply_remnant_pulse(PreisachOperator &op, double A, int reset_sign);

// Remnant of the pulse 0 -> A -> 0 applied to a copy of `start` (start unchanged).
double pulse_remnant(const PreisachOperator &start, double A);

// Random decreasing alternating extrema +r1, -r2, +r3, ... (a_max > r1 > r2 > ... > 0, `depth`
// of them, from a portable seeded generator), followed by 0. Throws for depth < 0.
std::vector<double> random_history(uint64_t seed, int depth, double a_max);

}  // namespace remnant::sim
