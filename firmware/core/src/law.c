/* remnant core: update laws (integer only). See law.h. */
#include "remnant/law.h"

#define FL_PREV 0x01U   /* (a_prev, y_prev) valid */
#define FL_HAVE_LO 0x02U /* lo is a measured point (below target) */
#define FL_HAVE_HI 0x04U /* hi is a measured point (above target) */
#define FL_FLIPPED 0x08U /* SAFE_SECANT already switched to the other reset sign once */
#define FL_PARK 0x10U    /* the pulse in flight parks at the best amplitude */

void rm_law_params_default(rm_law_params_t *p)
{
    if (p == NULL) {
        return;
    }
    p->tol = RM_Y_MICRO(1000);
    p->reengage = RM_Y_MICRO(2000);
    p->noise_floor = RM_Y_MICRO(200);
    p->lambda = 200 * RM_GAIN_ONE;
    p->a0 = RM_VOLTS(50);
    p->a1 = RM_VOLTS(100);
    p->max_iter = 20;
    p->fallback = RM_FALLBACK_SLOPE;
}

int rm_law_params_check(const rm_law_params_t *p, int32_t a_max)
{
    if (p == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    if (p->tol <= 0 || p->tol > RM_Y_WIRE_MAX || p->reengage < 0 || p->reengage > RM_Y_WIRE_MAX ||
        p->noise_floor < 0 || p->noise_floor > RM_Y_WIRE_MAX || p->lambda <= 0 || p->a0 <= 0 ||
        p->a0 > a_max || p->a1 <= 0 || p->a1 > a_max || p->max_iter == 0U || p->fallback > RM_FALLBACK_BISECT) {
        return -RM_ERR_BAD_PARAM;
    }
    return 0;
}

static int32_t clamp_side(const rm_law_state_t *s, int32_t a_max, int64_t a)
{
    const int64_t lo = s->reset_sign < 0 ? 0 : -(int64_t)a_max;
    const int64_t hi = s->reset_sign < 0 ? (int64_t)a_max : 0;
    return (int32_t)(a < lo ? lo : (a > hi ? hi : a));
}

int rm_law_begin(rm_law_state_t *s, rm_law_id_t law, const rm_law_params_t *p, const rm_model_t *m,
                 int32_t target, int32_t *a_first)
{
    if (s == NULL || p == NULL || m == NULL || m->table == NULL || (unsigned)law >= RM_LAW_COUNT ||
        target < RM_Y_WIRE_MIN || target > RM_Y_WIRE_MAX) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    const int32_t a_max = m->table->a_max;
    int32_t rho0 = 0;
    int rc = rm_model_rho(m, 0, -1, &rho0);
    if (rc < 0) {
        return rc;
    }
    rm_law_state_t n;
    n.target = target;
    n.law = (uint8_t)law;
    n.reset_sign = (int8_t)(target < rho0 ? 1 : -1);
    n.lo = n.reset_sign < 0 ? 0 : -a_max;
    n.hi = n.reset_sign < 0 ? a_max : 0;
    n.y = 0;
    n.a_prev = 0;
    n.y_prev = 0;
    n.e = 0;
    n.flags = 0;
    n.k = 1;
    n.best_e = INT32_MAX;
    n.best_a = 0;
    n.best_sign = n.reset_sign;
    n.park_reason = RM_STOP_NONE;
    int32_t a = 0;
    if (law == RM_LAW_SAFE_SECANT) {
        rc = rm_model_rho_inv(m, target, n.reset_sign, &a);
        if (rc < 0) {
            return rc;
        }
    } else {
        a = n.reset_sign < 0 ? p->a0 : -p->a0;
    }
    n.a = clamp_side(&n, a_max, a);
    n.best_a = n.a;
    *s = n;
    if (a_first != NULL) {
        *a_first = n.a;
    }
    return 0;
}

/* Model-slope (Newton) candidate; -1 if the slope is not usable. */
static int slope_step(const rm_law_state_t *s, const rm_model_t *m, int64_t *cand)
{
    int32_t slope = 0;
    if (rm_model_drho(m, s->a, s->reset_sign, &slope) < 0 || slope <= 0) {
        return -1;
    }
    int32_t da = 0;
    if (rm_div_round((int64_t)s->e * ((int64_t)1 << (RM_SLOPE_FRAC_BITS - RM_Y_FRAC_BITS + RM_VOLT_FRAC_BITS)), slope, 1,
                     &da) < 0) {
        return -1;
    }
    *cand = (int64_t)s->a - da;
    return 0;
}

static int update(rm_law_state_t *s, const rm_law_params_t *p, const rm_model_t *m, int32_t y, rm_law_step_t *out);

int rm_law_update(rm_law_state_t *s, const rm_law_params_t *p, const rm_model_t *m, int32_t y, rm_law_step_t *out)
{
    const int rc = update(s, p, m, y, out);
    if (rc == 0 && (out->stop_reason == RM_STOP_ITERATION_CAP || out->stop_reason == RM_STOP_UNREACHABLE) &&
        (s->flags & FL_PARK) == 0U && (s->best_a != s->a || s->best_sign != s->reset_sign)) {
        /* park at the best amplitude seen, then report */
        s->park_reason = out->stop_reason;
        s->flags |= FL_PARK;
        s->a = s->best_a;
        s->reset_sign = s->best_sign;
        /* k is not incremented: the parking pulse is not an iteration of the law, so the
         * reported count never exceeds max_iter */
        out->a_next = s->a;
        out->stop_reason = RM_STOP_NONE;
    }
    return rc;
}

static int update(rm_law_state_t *s, const rm_law_params_t *p, const rm_model_t *m, int32_t y, rm_law_step_t *out)
{
    if (s == NULL || p == NULL || m == NULL || m->table == NULL || out == NULL || (unsigned)s->law >= RM_LAW_COUNT) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    const int32_t a_max = m->table->a_max;
    const int32_t e = rm_sub_sat(y, s->target);
    s->e = e;
    s->y = y;
    out->e = e;
    out->a_next = s->a;
    out->stop_reason = RM_STOP_NONE;
    if ((s->flags & FL_PARK) != 0U) { /* the parking pulse: report the pending reason */
        out->stop_reason = s->park_reason;
        return 0;
    }
    if (rm_abs32_sat(e) <= p->tol) {
        out->stop_reason = RM_STOP_CONVERGED;
        return 0;
    }
    if (rm_abs32_sat(e) < s->best_e) {
        s->best_e = rm_abs32_sat(e);
        s->best_a = s->a;
        s->best_sign = s->reset_sign;
    }
    const int32_t side_lo = s->reset_sign < 0 ? 0 : -a_max;
    const int32_t side_hi = s->reset_sign < 0 ? a_max : 0;
    if (s->law == RM_LAW_SAFE_SECANT && rm_abs32_sat(e) > p->noise_floor) {
        /* a measurement within the noise floor of the target does not move the bracket */
        if (e < 0 && s->a >= s->lo) {
            s->lo = s->a;
            s->flags |= FL_HAVE_LO;
        } else if (e > 0 && s->a <= s->hi) {
            s->hi = s->a;
            s->flags |= FL_HAVE_HI;
        }
    }
    if (s->k >= p->max_iter) {
        out->stop_reason = RM_STOP_ITERATION_CAP;
        return 0;
    }
    int64_t cand = s->a;
    switch (s->law) {
    case RM_LAW_BASELINE:
        cand = (int64_t)s->a -
               rm_shr_round64((int64_t)p->lambda * e, RM_GAIN_FRAC_BITS + RM_Y_FRAC_BITS - RM_VOLT_FRAC_BITS);
        break;
    case RM_LAW_NEWTON:
        if (slope_step(s, m, &cand) < 0) {
            out->stop_reason = RM_STOP_FAULT;
            return 0;
        }
        break;
    case RM_LAW_SECANT:
        if ((s->flags & FL_PREV) == 0U) {
            cand = s->reset_sign < 0 ? p->a1 : -p->a1;
        } else {
            int32_t da = 0;
            if (rm_div_round((int64_t)(s->a - s->a_prev) * e, (int64_t)y - s->y_prev, 1, &da) < 0) {
                out->stop_reason = RM_STOP_FAULT;
                return 0;
            }
            cand = (int64_t)s->a - da;
        }
        break;
    default: { /* SAFE_SECANT */
        const int32_t lo_ok = s->lo + ((s->flags & FL_HAVE_LO) ? 1 : 0);
        const int32_t hi_ok = s->hi - ((s->flags & FL_HAVE_HI) ? 1 : 0);
        if (lo_ok > hi_ok) {
            /* Collapsed: no amplitude on this side meets the target within tol (between two
             * levels of a staircase plant, beyond the range, or on the wrong side because the
             * model's post-reset remnant misjudged it). The levels of the other reset sign differ,
             * so try that side once before reporting UNREACHABLE. */
            if ((s->flags & FL_FLIPPED) != 0U) {
                out->stop_reason = RM_STOP_UNREACHABLE;
                return 0;
            }
            s->reset_sign = (int8_t)-s->reset_sign;
            s->lo = s->reset_sign < 0 ? 0 : -a_max;
            s->hi = s->reset_sign < 0 ? a_max : 0;
            s->flags = FL_FLIPPED; /* (best_* survive the switch) */
            int32_t a = 0;
            if (rm_model_rho_inv(m, s->target, s->reset_sign, &a) < 0) {
                out->stop_reason = RM_STOP_FAULT;
                return 0;
            }
            s->a = clamp_side(s, a_max, a);
            s->k++;
            out->a_next = s->a;
            return 0;
        }
        int ok = 0;
        if ((s->flags & FL_PREV) != 0U && s->a != s->a_prev) {
            const int64_t dy = (int64_t)y - s->y_prev;
            const int64_t da = (int64_t)s->a - s->a_prev;
            if (rm_abs64(dy) > p->noise_floor && ((dy > 0) == (da > 0))) {
                int32_t step = 0;
                if (rm_div_round(da * e, dy, 1, &step) == 0) {
                    cand = (int64_t)s->a - step;
                    ok = cand >= lo_ok && cand <= hi_ok;
                }
            }
        }
        if (!ok && p->fallback == RM_FALLBACK_SLOPE && slope_step(s, m, &cand) == 0) {
            ok = cand >= lo_ok && cand <= hi_ok;
        }
        if (!ok) {
            cand = ((int64_t)lo_ok + hi_ok) / 2;
        }
        if (cand == s->a) { /* a measured point again: move 1 LSB against the error */
            cand += e > 0 ? -1 : 1;
            if (cand < lo_ok || cand > hi_ok) {
                cand = ((int64_t)lo_ok + hi_ok) / 2;
            }
        }
        break;
    }
    }
    if (s->law != RM_LAW_SAFE_SECANT && cand == s->a) {
        cand += e > 0 ? -1 : 1;
    }
    const int32_t next = clamp_side(s, a_max, cand);
    if (s->law != RM_LAW_SAFE_SECANT && next == s->a && (next == side_lo || next == side_hi)) {
        out->stop_reason = RM_STOP_UNREACHABLE; /* pinned at the end, error pointing outwards */
        return 0;
    }
    s->a_prev = s->a;
    s->y_prev = y;
    s->flags |= FL_PREV;
    s->a = next;
    s->k++;
    out->a_next = next;
    return 0;
}
