/* remnant core: the per-channel learned correction of the model (src/learn.c).
 *
 * The reset wipes the memory, so a channel's remnant curve rho(A) is a fixed monotone curve and
 * every measured (A, y) is a point on it. The correction learned from those points is a gain
 * about the model's offset: y - o = g (x - o), x the model's rho(A) with its calibration, o the
 * model's offset, g fitted by least squares over the points (sums halved every 32 points, so
 * the fit follows a slow drift). g multiplies the model's output and slope everywhere, so
 * rho^-1 (the first amplitude), the reset-sign choice, Newton's slope and the safeguarded
 * secant's slope step all use it. Exact for a gain mismatch (a plant g times the model).
 * g is used only while it explains the points (sum of squared residuals <= 1e-3 of sum
 * (y - o)^2): a density of another shape than the model's is not a gain, and a gain fitted to
 * it misleads Newton's slope (measured: bench/firmware/learn). Points with |x - o| < 1/16 FS say
 * little about a gain and are left out; g is used once sum (x - o)^2 >= 1/256 and stays within
 * [1/2, 2] (a fit outside is not used). rm_model_init clears it. */
#ifndef REMNANT_LEARN_H
#define REMNANT_LEARN_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Learned state (inside rm_model_t): 32 bytes. */
typedef struct rm_learn {
    int64_t sxy;  /* sum of (x - o)(y - o), Q11.20^2 >> 12 (Q.28: < 2^38 for 32 points) */
    int64_t sxx;  /* sum of (x - o)^2, same format */
    int64_t syy;  /* sum of (y - o)^2, same format */
    int32_t gain; /* learned gain, Q16.16 (RM_GAIN_ONE unless the fit holds) */
    uint8_t n;    /* points in the sums */
} rm_learn_t;

struct rm_model;

/* Forget everything: gain 1. */
void rm_learn_reset(rm_learn_t *l);

/* One measured point: after a reset to reset_sign * A_max and a pulse to A, the remnant y
 * (Q11.20). Updates the sums and the learned gain. -RM_ERR_INVALID_ARGUMENT for a bad model,
 * A off the side or y outside the wire range (nothing learned). */
int rm_learn_observe(struct rm_model *m, int32_t A, int reset_sign, int32_t y);

#ifdef __cplusplus
}
#endif
#endif
