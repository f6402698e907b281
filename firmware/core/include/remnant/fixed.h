/* remnant core: fixed-point formats and helpers (integer only, no floating point).
 *
 * Formats (Qm.f = signed, f fractional bits; all int32_t unless noted):
 *
 * | quantity                          | format | LSB            | notes                           |
 * |-----------------------------------|--------|----------------|---------------------------------|
 * | voltage, amplitude A              | Q20.11 | 1/2048 V       | |A| <= A_max <= 2000 V          |
 * | drive voltage on the wire         | Q0.19  | A_max / 2^19   | fraction of A_max, |f| <= 2^19  |
 * | remnant y, target y_d, error e    | Q11.20 | 2^-20          | wire format; [-2, 2)            |
 * | Everett value E, model output     | Q1.30  | 2^-30          | normalized: table total mass 1.0|
 * | slope d rho / dA                  | Q8.24  | 2^-24 per volt | output units per volt           |
 * | gain (table, channel), lambda     | Q16.16 | 2^-16          | lambda in volts per output unit |
 * | grid position (model internal)    | Q16.16 | 2^-16 cell     | 0 .. (RM_MODEL_LEVELS-1) << 16  |
 * | slew                              | uint16 | 1 V/ms         | 1..65535                        |
 * | time                              | uint32 | 1 us           | wraps; compare by unsigned diff |
 *
 * Rounding: every right shift and division that drops bits rounds half away from zero
 * (also for negative values: -2.5 LSB -> -3 LSB). Intermediates are int64_t.
 * Saturation: the *_sat helpers clamp to INT32_MIN..INT32_MAX instead of wrapping.
 * Division helpers never trap: they refuse a zero or tiny denominator with an error. */
#ifndef REMNANT_FIXED_H
#define REMNANT_FIXED_H

#include <stdint.h>
#include "remnant/error.h"

#ifdef __cplusplus
extern "C" {
#endif

#define RM_VOLT_FRAC_BITS 11  /* Q20.11 */
#define RM_Y_FRAC_BITS 20     /* Q11.20 */
#define RM_EV_FRAC_BITS 30    /* Q1.30 */
#define RM_SLOPE_FRAC_BITS 24 /* Q8.24 */
#define RM_GAIN_FRAC_BITS 16  /* Q16.16 */
#define RM_POS_FRAC_BITS 16   /* Q16.16 */

#define RM_VOLT_ONE ((int32_t)1 << RM_VOLT_FRAC_BITS) /* 1 V */
#define RM_Y_ONE ((int32_t)1 << RM_Y_FRAC_BITS)       /* 1.0 output unit */
#define RM_EV_ONE ((int32_t)1 << RM_EV_FRAC_BITS)     /* 1.0 (normalized total mass) */
#define RM_GAIN_ONE ((int32_t)1 << RM_GAIN_FRAC_BITS) /* gain 1.0 */

/* A_max: at most RM_A_MAX_LIMIT_V (the schema's a_max_limit_v, asserted in wire_check.c); the
 * wire carries drive voltages as fractions of it (rm_afrac_from_volt). */
#define RM_A_MAX_LIMIT_V 2000
#define RM_A_MAX_LIMIT ((int32_t)RM_A_MAX_LIMIT_V * RM_VOLT_ONE)
#define RM_AFRAC_FRAC_BITS 19                            /* drive voltage / A_max, Q0.19 */
#define RM_AFRAC_ONE ((int32_t)1 << RM_AFRAC_FRAC_BITS)  /* +A_max */
/* Remnants: 22-bit signed on the wire, [-2, 2); raw -2^21 means "sensor lost". */
#define RM_Y_WIRE_MIN (-((int32_t)1 << 21))
#define RM_Y_WIRE_MAX (((int32_t)1 << 21) - 1)
#define RM_SENSOR_LOST RM_Y_WIRE_MIN

/* Integer volts / micro-units to the formats (compile-time constants, no floating point). */
#define RM_VOLTS(v) ((int32_t)((v) * RM_VOLT_ONE))
#define RM_Y_MICRO(u) ((int32_t)(((int64_t)(u) * RM_Y_ONE + ((u) >= 0 ? 500000 : -500000)) / 1000000))

/* Clamp a 64-bit value to int32. */
static inline int32_t rm_sat32(int64_t x)
{
    if (x > INT32_MAX) {
        return INT32_MAX;
    }
    if (x < INT32_MIN) {
        return INT32_MIN;
    }
    return (int32_t)x;
}

static inline int32_t rm_add_sat(int32_t a, int32_t b) { return rm_sat32((int64_t)a + b); }
static inline int32_t rm_sub_sat(int32_t a, int32_t b) { return rm_sat32((int64_t)a - b); }
static inline int32_t rm_clamp32(int32_t x, int32_t lo, int32_t hi)
{
    return x < lo ? lo : (x > hi ? hi : x);
}
static inline int32_t rm_abs32_sat(int32_t x) { return x == INT32_MIN ? INT32_MAX : (x < 0 ? -x : x); }
static inline int64_t rm_abs64(int64_t x) { return x < 0 ? -x : x; }

/* x / 2^shift rounded half away from zero; valid for |x| < 2^62, shift 0..62. */
static inline int64_t rm_shr_round64(int64_t x, unsigned shift)
{
    if (shift == 0U) {
        return x;
    }
    const int64_t half = (int64_t)1 << (shift - 1U);
    return x >= 0 ? (x + half) >> shift : -((-x + half) >> shift);
}

/* (a * b) / 2^shift, rounded half away from zero, saturated to int32. */
static inline int32_t rm_mul_q(int32_t a, int32_t b, unsigned shift)
{
    return rm_sat32(rm_shr_round64((int64_t)a * (int64_t)b, shift));
}

/* Rounded division num / den (half away from zero) into *out, for |num| < 2^62.
 * Refuses den == 0 (-RM_ERR_DIV_ZERO) and |den| < min_abs_den (-RM_ERR_TINY_DENOMINATOR; pass
 * 1 for "only refuse zero"); a quotient outside int32 gives -RM_ERR_OVERFLOW. *out is written
 * only on success. */
static inline int rm_div_round(int64_t num, int64_t den, int64_t min_abs_den, int32_t *out)
{
    if (out == 0) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    if (den == 0) {
        return -RM_ERR_DIV_ZERO;
    }
    const int64_t an = rm_abs64(num);
    const int64_t ad = rm_abs64(den);
    if (ad < min_abs_den) {
        return -RM_ERR_TINY_DENOMINATOR;
    }
    if (an > ((int64_t)1 << 62)) {
        return -RM_ERR_OVERFLOW;
    }
    const int64_t q = (an + ad / 2) / ad;
    const int64_t r = ((num < 0) != (den < 0)) ? -q : q;
    if (r > INT32_MAX || r < INT32_MIN) {
        return -RM_ERR_OVERFLOW;
    }
    *out = (int32_t)r;
    return 0;
}

/* Drive voltage v (Q20.11) as a fraction of A_max (Q0.19): round(v * 2^19 / a_max), half away
 * from zero, saturated to +-2^19 (so |v| > A_max never leaves the range); exact at 0 and
 * +-A_max. a_max_q11 <= 0: 0. */
static inline int32_t rm_afrac_from_volt(int32_t v_q11, int32_t a_max_q11)
{
    if (a_max_q11 <= 0) {
        return 0;
    }
    const int64_t num = rm_abs64((int64_t)v_q11) << RM_AFRAC_FRAC_BITS; /* < 2^51 */
    int64_t q = (num + a_max_q11 / 2) / a_max_q11;
    if (q > RM_AFRAC_ONE) {
        q = RM_AFRAC_ONE;
    }
    return (int32_t)(v_q11 < 0 ? -q : q);
}

/* A fraction f of A_max (Q0.19, saturated to +-2^19) as a voltage (Q20.11): round(f * a_max /
 * 2^19), half away from zero, so |result| <= A_max; exact at 0 and +-2^19. */
static inline int32_t rm_volt_from_afrac(int32_t f, int32_t a_max_q11)
{
    if (a_max_q11 <= 0) {
        return 0;
    }
    const int32_t fc = rm_clamp32(f, -RM_AFRAC_ONE, RM_AFRAC_ONE);
    return (int32_t)rm_shr_round64((int64_t)fc * a_max_q11, RM_AFRAC_FRAC_BITS);
}

/* Format conversions (rounded half away from zero, saturated). */
static inline int32_t rm_ev_to_y(int32_t ev) { return (int32_t)rm_shr_round64(ev, RM_EV_FRAC_BITS - RM_Y_FRAC_BITS); }
static inline int32_t rm_y_to_ev(int32_t y) { return rm_sat32((int64_t)y * ((int64_t)1 << (RM_EV_FRAC_BITS - RM_Y_FRAC_BITS))); }

#ifdef __cplusplus
}
#endif
#endif
