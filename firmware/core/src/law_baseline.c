/* remnant core: BASELINE law, A_1 = a0 (mirrored), A_{k+1} = A_k - lambda e_k (Vasquez et al.). */
#include "law_internal.h"

static uint8_t step(rm_law_state_t *s, const rm_law_params_t *p, const rm_model_t *m, int64_t *cand)
{
    (void)m;
    /* lambda Q16.16 V per unit * e Q11.20 -> Q20.11 */
    *cand = (int64_t)s->a -
            rm_shr_round64((int64_t)p->lambda * s->e, RM_GAIN_FRAC_BITS + RM_Y_FRAC_BITS - RM_VOLT_FRAC_BITS);
    return RM_STOP_NONE;
}

const rm_law_ops_t rm_law_baseline_ops = {rm_law_first_a0, NULL, step, 1U, NULL};
