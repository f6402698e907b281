/* remnant core: the per-channel learned correction (learn.h). */
#include "remnant/learn.h"
#include "remnant/model.h"

#define PROD_SHIFT 12U        /* Q11.20 products -> Q.28 in the sums */
#define WINDOW 32U            /* at this many points the sums are halved */
#define X_MIN (RM_Y_ONE / 16) /* |x - o| below this: no gain information */
#define SPAN_MIN ((int64_t)1 << (2 * RM_Y_FRAC_BITS - PROD_SHIFT - 8)) /* sum (x - o)^2 >= 1/256 */
#define FIT_RATIO 1000        /* residuals <= sum (y - o)^2 / FIT_RATIO: the gain explains them */

void rm_learn_reset(rm_learn_t *l)
{
    if (l == NULL) {
        return;
    }
    l->sxy = 0;
    l->sxx = 0;
    l->syy = 0;
    l->gain = RM_GAIN_ONE;
    l->n = 0;
}

int rm_learn_observe(struct rm_model *m, int32_t A, int reset_sign, int32_t y)
{
    if (m == NULL || m->table == NULL || y < RM_Y_WIRE_MIN || y > RM_Y_WIRE_MAX) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    int32_t x = 0; /* the model without what was learned */
    const int rc = rm_model_rho_unlearned(m, A, reset_sign, &x);
    if (rc < 0) {
        return rc;
    }
    const int64_t xo = (int64_t)x - m->offset;
    const int64_t yo = (int64_t)y - m->offset;
    if (rm_abs64(xo) < X_MIN) {
        return 0;
    }
    rm_learn_t *l = &m->learn;
    if (l->n >= WINDOW) {
        l->sxy /= 2;
        l->sxx /= 2;
        l->syy /= 2;
        l->n = WINDOW / 2U;
    }
    /* |xo|, |yo| < 2^23: products >> 12 < 2^34, 32 of them < 2^39 */
    l->sxy += rm_shr_round64(xo * yo, PROD_SHIFT);
    l->sxx += rm_shr_round64(xo * xo, PROD_SHIFT);
    l->syy += rm_shr_round64(yo * yo, PROD_SHIFT);
    l->n++;
    int32_t g = 0;
    l->gain = RM_GAIN_ONE;
    /* sxy * 2^16 < 2^55 */
    if (l->sxx < SPAN_MIN || rm_div_round(l->sxy * RM_GAIN_ONE, l->sxx, 1, &g) < 0 || g < RM_GAIN_ONE / 2 ||
        g > 2 * RM_GAIN_ONE) {
        return 0;
    }
    /* least squares: the residual sum is syy - g sxy (g <= 2^17: the product < 2^56) */
    const int64_t resid = l->syy - rm_shr_round64((int64_t)g * l->sxy, RM_GAIN_FRAC_BITS);
    /* resid <= syy / FIT_RATIO (syy >= 0, floor) without a 64-bit division: |resid| < 2^42 */
    if (resid * FIT_RATIO <= l->syy) {
        l->gain = g;
    }
    return 0;
}
