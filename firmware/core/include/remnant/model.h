/* remnant core: the per-channel Preisach model (fixed point, no heap, no floating point).
 *
 * Continuous model. The weight is taken as a piecewise-constant density on the cells of the
 * RM_MODEL_LEVELS grid (table.h), so the Everett function is known exactly everywhere:
 * for alpha in cell I (fraction fa in [0,1)) and beta in cell J < I (fraction fb),
 *   E(alpha, beta) = bilinear interpolation of F at the corners (I..I+1, J..J+1)
 *                    - d_I fa (1 - fa) - d_J fb (1 - fb),
 * where d_p = F[p+1][p] is the mass of diagonal half-cell p (the correction makes E vanish on
 * the diagonal; off-diagonal cells are exactly bilinear); for alpha, beta in the same cell,
 * E = d_I ((alpha - beta) / h)^2. E is therefore continuous and piecewise smooth, and so are the
 * model output and the remnant curve rho(A); rho' jumps only at grid nodes.
 * The exact reference for this model is a full-precision (host-side) Preisach operator with that same
 * piecewise-constant density (a relay grid refined inside each cell converges to it).
 *
 * State: a bounded stack of the input's dominant alternating extrema p_0 = +-A_max (the last
 * saturation), p_1, ..., and the current input p_last, with |p_k - p_{k-1}| strictly decreasing
 * (the wiping-out property: an input that passes an older extremum removes it and its partner).
 * Output: y = -+E_tot + 2 sum_k (+-) E(segment k); the running output is kept so an input step
 * costs one Everett evaluation (two more per wiped pair).
 * Bound: at most RM_MODEL_DEPTH points (<= RM_MODEL_LEVELS). When a reversal would need one
 * more, the innermost stored pair (P, Q) = (p_{last-2}, p_{last-1}) is merged away, as if the
 * input had gone from R = p_{last-3} straight to U = p_last without the excursion to P and back
 * to Q. The output changes by exactly twice the weight mass of the rectangle between U and P
 * (one axis) and between R and Q (the other), so a merge costs at most
 *   2 * w_max * |P - U| * |Q - R|            (w_max: the largest cell density),
 * i.e. it is small when the innermost loops are small; merges are counted in `merges`. The controller's own drive (reset, 0, A, 0) never needs more than
 * 4 points, so it never merges.
 * Reset: a ramp to -A_max (or +A_max) wipes ALL memory in this model, so the remnant curve
 * after a reset does not depend on the interface before it. */
#ifndef REMNANT_MODEL_H
#define REMNANT_MODEL_H

#include <stdint.h>
#include "remnant/fixed.h"
#include "remnant/learn.h"
#include "remnant/table.h"

#ifdef __cplusplus
extern "C" {
#endif

#ifndef RM_MODEL_DEPTH
#define RM_MODEL_DEPTH 6 /* the controller's drive needs 4; 6 leaves room for a short excursion
                          * and pays for the learned correction (learn.h) in RAM */
#endif
#if RM_MODEL_DEPTH < 4 || RM_MODEL_DEPTH > RM_MODEL_LEVELS + 1
#error "RM_MODEL_DEPTH must be in 4..RM_MODEL_LEVELS+1"
#endif

/* One channel's model. Owned by the caller; initialize with rm_model_init. */
typedef struct rm_model {
    const rm_table_t *table;     /* shared or per channel */
    int32_t gain;                /* combined table * channel gain, Q16.16 */
    int32_t offset;              /* combined table + channel offset, Q11.20 */
    int32_t y_prev;              /* normalized output at pts[n-2] (last stored extremum), Q1.30 */
    int32_t y;                   /* normalized output now, Q1.30 */
    int32_t pts[RM_MODEL_DEPTH]; /* extrema p_0 .. p_{n-2} and the current input p_{n-1}, Q20.11 */
    uint8_t n;                   /* number of points, 1..RM_MODEL_DEPTH */
    uint8_t merges;              /* merges done since init (saturating at 255) */
    rm_learn_t learn;            /* the correction learned from measured points (learn.h): its
                                  * gain multiplies every output and slope below */
} rm_model_t;

/* Bind a model to a table with a channel gain (Q16.16, > 0) and offset (Q11.20), and put it in
 * negative saturation (as after a ramp to -A_max). */
int rm_model_init(rm_model_t *m, const rm_table_t *table, int32_t channel_gain, int32_t channel_offset);

/* The model's calibration from the table's and the channel's: gain = table gain * channel gain
 * (Q16.16, rounded half away from zero), offset = table offset + channel offset (saturated).
 * The one place the gains are combined (rm_model_init, the core's SET_PARAM gain / offset).
 * -RM_ERR_INVALID_ARGUMENT for a NULL argument, channel_gain <= 0 or a combined gain outside
 * 1..INT32_MAX; *gain, *offset are written only on success. */
int rm_model_calibration(const rm_table_t *table, int32_t channel_gain, int32_t channel_offset, int32_t *gain,
                         int32_t *offset);

/* Apply a monotone ramp from the current input to u (Q20.11, |u| <= A_max; the operator is
 * rate independent, so only the endpoint matters). -RM_ERR_INVALID_ARGUMENT if out of range. */
int rm_model_apply(rm_model_t *m, int32_t u);

/* Current model output, Q11.20 (gain and offset applied, saturated to int32). */
int32_t rm_model_output(const rm_model_t *m);

/* Remnant curve after a reset: reset_sign = -1: ramp to -A_max, back to 0, pulse to A >= 0, back
 * to 0; reset_sign = +1: mirrored (reset to +A_max, A <= 0). Writes the remnant (Q11.20). The
 * state is not changed (and, see above, does not matter). A outside the reachable side
 * ([0, A_max] for -1, [-A_max, 0] for +1) or bad sign: -RM_ERR_INVALID_ARGUMENT. */
int rm_model_rho(const rm_model_t *m, int32_t A, int reset_sign, int32_t *y);

/* rho(A) without the learned gain (learn.h's x): the table's model with its calibration. When the
 * state is the drive's own after the pulse (reset_sign * A_max, A, 0; no merge since init), the
 * output already is that value to the bit and no Everett function is evaluated (the core's
 * channels, whose model follows every segment driven); otherwise it is evaluated as rm_model_rho.
 * Errors as rm_model_rho. */
int rm_model_rho_unlearned(const rm_model_t *m, int32_t A, int reset_sign, int32_t *x);

/* rho'(A), the upper-right derivative in A (jumps at grid nodes), Q8.24 output units per volt,
 * gain applied. At A = +-A_max the one-sided derivative inside the range. */
int rm_model_drho(const rm_model_t *m, int32_t A, int reset_sign, int32_t *slope);

/* rho^-1(y): the smallest |A| on the reachable side with rho(A) >= y (reset_sign -1) or
 * rho(A) <= y (+1), to 1 LSB; clamped to the side's end when y is out of the reachable range.
 * The answer of an integer bisection of rho over the side (test_model checks it is the same to
 * the LSB), found from the grid cell holding y (node values from the table alone), linear in
 * the cell, then checked and bracketed on the exact rho: ~6 evaluations of rho instead of ~23. */
int rm_model_rho_inv(const rm_model_t *m, int32_t y, int reset_sign, int32_t *A);

/* The normalized Everett function E(alpha, beta) of the table (Q1.30), alpha >= beta,
 * |alpha|, |beta| <= A_max (clamped). Exposed for tests and benchmarks. */
int32_t rm_everett(const rm_table_t *t, int32_t alpha, int32_t beta);

#ifdef __cplusplus
}
#endif
#endif
