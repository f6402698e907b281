/* remnant core: what a reading in HOLD does (law.h: rm_law_hold_reading; hold.h). */
#include "hold.h"
#include "law_internal.h"

#define HOLD_WINDOW 32U /* at this many readings the average is halved to 16: old ones fade */

int rm_law_hold_reading(rm_law_state_t *s, const rm_law_params_t *p, rm_model_t *m, int32_t y,
                        rm_law_step_t *out)
{
    if (s == NULL || p == NULL || m == NULL || m->table == NULL || out == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    const int32_t e = rm_sub_sat(y, s->target);
    s->e = e;
    out->e = e;
    out->a_next = s->a;
    out->stop_reason = RM_STOP_CONVERGED;
    const int64_t sigma = p->noise_floor / 3;
    const int64_t band = (int64_t)(p->reengage > p->tol ? p->reengage : p->tol) + 5 * sigma;
    if (rm_abs32_sat(e) > band) { /* a disturbance, not noise (5 sigma: 1 in 3.5e6 readings) */
        return rm_law_reengage(s, p, m, e, out);
    }
    s->hold_sum = rm_add_sat(s->hold_sum, e);
    s->hold_n++;
    if (s->hold_n >= HOLD_WINDOW) {
        s->hold_n = HOLD_WINDOW / 2U;
        s->hold_sum /= 2;
    }
    const int64_t n = s->hold_n;
    const int64_t excess = rm_abs64(s->hold_sum) - n * p->tol; /* Q11.20, < 2^31 */
    /* excess > 2 sigma sqrt(n), squared: both < 2^62 for |excess|, sigma < 2^30 */
    if (excess > 0 && excess * excess > 4 * sigma * sigma * n) {
        int32_t mean = 0;
        if (rm_div_round(s->hold_sum, n, 1, &mean) < 0) {
            return -RM_ERR_INVALID_ARGUMENT; /* n >= 1: cannot happen */
        }
        return rm_law_reengage(s, p, m, mean, out);
    }
    return 0;
}

void rm_ch_hold_reading(rm_core_t *c, uint16_t i, int32_t y)
{
    rm_channel_t *ch = &c->ch[i];
    ch->y_meas = y;
    ch->ls.e = rm_sub_sat(y, ch->target);
    rm_status_mark(c, i); /* a measurement completed: report the new error */
    if (ch->stop_reason != RM_STOP_CONVERGED) {
        return; /* parked (ITERATION_CAP / UNREACHABLE) or STOPPED: only reported */
    }
    rm_law_step_t st;
    /* an error (none with the core's validated state) keeps holding: no pulse is the safe side */
    if (rm_law_hold_reading(&ch->ls, &ch->lp, &ch->model, y, &st) == 0 && st.stop_reason == RM_STOP_NONE) { /* re-engaged from the held amplitude */
        ch->seg = 0;
        ch->flags &= (uint8_t)~(RM_FL_STOP_REQ | RM_FL_RESTART);
        rm_ch_set_state(c, i, RM_STATE_RESET, RM_STOP_NONE);
    }
}
