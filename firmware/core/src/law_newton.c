/* remnant core: NEWTON law, A_1 = a0, A_{k+1} = A_k - e_k / rho'_model(A_k). */
#include "law_internal.h"

static uint8_t step(rm_law_state_t *s, const rm_law_params_t *p, const rm_model_t *m, int64_t *cand)
{
    (void)p;
    return rm_law_slope_step(s, m, cand) < 0 ? RM_STOP_FAULT : RM_STOP_NONE; /* zero model slope */
}

const rm_law_ops_t rm_law_newton_ops = {rm_law_first_a0, NULL, step, 1U, NULL};
