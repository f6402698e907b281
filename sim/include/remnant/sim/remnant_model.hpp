// The view of one channel that the update laws need: its remnant curve after a reset.
//
// Conventions (shared by the sim, the update laws and, in fixed point, the firmware):
//  * amplitudes A in volts, in [-a_max, a_max]; remnants y in normalized output units
//    (a plant whose weights sum to W has outputs in [-W, W]; the paper's plant has W = 1);
//  * reset_sign = -1: reset pulse to -a_max, then the pulse 0 -> A -> 0 with A >= 0;
//    reset_sign = +1: the mirrored reset to +a_max, then the pulse 0 -> A -> 0 with A <= 0;
//  * rho(A, s) is the remnant after that reset and pulse, from the channel's current
//    interface, without changing it. It is non-decreasing in A for non-negative weights.
#pragma once

namespace remnant::sim {

class RemnantModel {
public:
    virtual ~RemnantModel() = default;
    virtual double a_max() const = 0;
    // Remnant after the reset with sign reset_sign and a pulse to A.
    virtual double rho(double A, int reset_sign) const = 0;
    // The model's slope d rho / dA in 1/V (upper-right derivative at interface vertices).
    virtual double drho(double A, int reset_sign) const = 0;
    // The amplitude whose remnant is y, clamped to the reachable side [0, a_max] for
    // reset_sign = -1 and [-a_max, 0] for +1 (the smallest |A| on a flat piece).
    virtual double rho_inv(double y, int reset_sign) const = 0;
};

}  // namespace remnant::sim
