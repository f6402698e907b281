/* remnant core: SECANT law (the paper's), A_1 = a0, A_2 = a1,
 * A_{k+1} = A_k - (A_k - A_{k-1}) e_k / (y_k - y_{k-1}); FAULT when y_k == y_{k-1}. Re-engaged
 * from a hold (law.h), a denominator within the noise floor takes the model slope instead. */
#include "law_internal.h"

static uint8_t step(rm_law_state_t *s, const rm_law_params_t *p, const rm_model_t *m, int64_t *cand)
{
    if ((s->flags & RM_LAW_FL_PREV) == 0U) {
        *cand = s->reset_sign < 0 ? p->a1 : -p->a1;
        return RM_STOP_NONE;
    }
    if ((s->flags & RM_LAW_FL_LOCAL) != 0U && rm_abs64((int64_t)s->y - s->y_prev) <= p->noise_floor &&
        rm_law_slope_step(s, m, cand) == 0) {
        return RM_STOP_NONE; /* re-engaged from a hold: a denominator within the noise is not used */
    }
    int32_t da = 0;
    if (rm_div_round((int64_t)(s->a - s->a_prev) * s->e, (int64_t)s->y - s->y_prev, 1, &da) < 0) {
        return RM_STOP_FAULT;
    }
    *cand = (int64_t)s->a - da;
    return RM_STOP_NONE;
}

const rm_law_ops_t rm_law_secant_ops = {rm_law_first_a0, NULL, step, 1U, NULL};
