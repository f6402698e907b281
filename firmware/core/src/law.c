/* remnant core: the parts every update law shares (law.h) and the table of laws. Each law's own
 * step is in law_<name>.c (law_internal.h: how to add one). */
#include "law_internal.h"
#include "remnant_wire.h"

/* Indexed by rm_law_id_t. */
static const rm_law_ops_t *const laws[] = {
    [RM_LAW_BASELINE] = &rm_law_baseline_ops,
    [RM_LAW_NEWTON] = &rm_law_newton_ops,
    [RM_LAW_SECANT] = &rm_law_secant_ops,
    [RM_LAW_SAFE_SECANT] = &rm_law_safe_secant_ops,
};
_Static_assert(sizeof laws / sizeof laws[0] == RM_LAW_COUNT, "one law table entry per RM_LAW_*");

void rm_law_params_default(rm_law_params_t *p)
{
    if (p == NULL) {
        return;
    }
    p->tol = RM_WIRE_PARAM_TOL_DEFAULT;
    p->reengage = RM_WIRE_PARAM_REENGAGE_DEFAULT;
    p->noise_floor = RM_WIRE_PARAM_NOISE_FLOOR_DEFAULT;
    p->lambda = RM_WIRE_PARAM_LAMBDA_DEFAULT;
    p->a0 = RM_WIRE_PARAM_A0_DEFAULT;
    p->a1 = RM_WIRE_PARAM_A1_DEFAULT;
    p->max_iter = RM_WIRE_PARAM_MAX_ITER_DEFAULT;
    p->fallback = RM_WIRE_PARAM_FALLBACK_DEFAULT;
}

#define IN_RANGE(v, NAME) ((v) >= RM_WIRE_PARAM_##NAME##_MIN && (v) <= RM_WIRE_PARAM_##NAME##_MAX)

int rm_law_params_check(const rm_law_params_t *p, int32_t a_max)
{
    if (p == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    if (!IN_RANGE(p->tol, TOL) || !IN_RANGE(p->reengage, REENGAGE) || !IN_RANGE(p->noise_floor, NOISE_FLOOR) ||
        !IN_RANGE(p->lambda, LAMBDA) || !IN_RANGE(p->a0, A0) || p->a0 > a_max || !IN_RANGE(p->a1, A1) ||
        p->a1 > a_max || !IN_RANGE(p->max_iter, MAX_ITER) || !IN_RANGE(p->fallback, FALLBACK)) {
        return -RM_ERR_BAD_PARAM;
    }
    return 0;
}

int rm_law_first_a0(const rm_law_state_t *s, const rm_law_params_t *p, const rm_model_t *m, int32_t *a)
{
    (void)m;
    *a = s->reset_sign < 0 ? p->a0 : -p->a0;
    return 0;
}

int rm_law_slope_step(const rm_law_state_t *s, const rm_model_t *m, int64_t *cand)
{
    int32_t slope = 0;
    if (rm_model_drho(m, s->a, s->reset_sign, &slope) < 0 || slope <= 0) {
        return -1;
    }
    int32_t da = 0;
    /* e Q11.20 / slope Q8.24 per volt -> Q20.11 */
    if (rm_div_round((int64_t)s->e * ((int64_t)1 << (RM_SLOPE_FRAC_BITS - RM_Y_FRAC_BITS + RM_VOLT_FRAC_BITS)), slope, 1,
                     &da) < 0) {
        return -1;
    }
    *cand = (int64_t)s->a - da;
    return 0;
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
    n.lo = rm_law_side_lo(&n, a_max);
    n.hi = rm_law_side_hi(&n, a_max);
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
    n.hold_n = 0;
    n.hold_sum = 0;
    int32_t a = 0;
    rc = laws[law]->first(&n, p, m, &a);
    if (rc < 0) {
        return rc;
    }
    n.a = rm_law_clamp_side(&n, a_max, a);
    n.best_a = n.a;
    *s = n;
    if (a_first != NULL) {
        *a_first = n.a;
    }
    return 0;
}

/* One law iteration: shared checks, then the law's step. */
static int update(rm_law_state_t *s, const rm_law_params_t *p, rm_model_t *m, int32_t y, rm_law_step_t *out)
{
    if (s == NULL || p == NULL || m == NULL || m->table == NULL || out == NULL || (unsigned)s->law >= RM_LAW_COUNT) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    const rm_law_ops_t *ops = laws[s->law];
    const int32_t a_max = m->table->a_max;
    (void)rm_learn_observe(m, s->a, s->reset_sign, y); /* refuses only what it cannot learn */
    const int32_t e = rm_sub_sat(y, s->target);
    s->e = e;
    s->y = y;
    out->e = e;
    out->a_next = s->a;
    out->stop_reason = RM_STOP_NONE;
    if ((s->flags & RM_LAW_FL_PARK) != 0U) { /* the parking pulse: report the pending reason */
        out->stop_reason = s->park_reason;
        return 0;
    }
    if (rm_abs32_sat(e) <= p->tol) {
        out->stop_reason = RM_STOP_CONVERGED;
        s->hold_n = 1; /* the converging reading is the first of the hold's average */
        s->hold_sum = e;
        return 0;
    }
    if (rm_abs32_sat(e) < s->best_e) {
        s->best_e = rm_abs32_sat(e);
        s->best_a = s->a;
        s->best_sign = s->reset_sign;
    }
    if (ops->observe != NULL) {
        ops->observe(s, p);
    }
    if (s->k >= p->max_iter) {
        out->stop_reason = RM_STOP_ITERATION_CAP;
        return 0;
    }
    int64_t cand = s->a;
    const uint8_t r = ops->step(s, p, m, &cand);
    if (r == RM_LAW_STEP_FRESH) {
        s->a = rm_law_clamp_side(s, a_max, cand);
        s->k++;
        out->a_next = s->a;
        return 0;
    }
    if (r != RM_STOP_NONE) {
        out->stop_reason = r;
        return 0;
    }
    if (ops->guard && cand == s->a) {
        cand += e > 0 ? -1 : 1;
    }
    if (ops->guard && (s->flags & RM_LAW_FL_LOCAL) != 0U) {
        /* re-engaged: steps stay in the local window; pinned at its edge, that edge moves out
         * by the window's width (so the window doubles while the law keeps pushing there) */
        const int32_t width = s->hi - s->lo;
        if (cand < s->lo) {
            if (s->a == s->lo) {
                s->lo = rm_law_clamp_side(s, a_max, (int64_t)s->lo - width);
            }
            cand = s->lo;
        } else if (cand > s->hi) {
            if (s->a == s->hi) {
                s->hi = rm_law_clamp_side(s, a_max, (int64_t)s->hi + width);
            }
            cand = s->hi;
        }
    }
    const int32_t next = rm_law_clamp_side(s, a_max, cand);
    if (ops->guard && next == s->a && (next == rm_law_side_lo(s, a_max) || next == rm_law_side_hi(s, a_max))) {
        out->stop_reason = RM_STOP_UNREACHABLE; /* pinned at the end, error pointing outwards */
        return 0;
    }
    s->a_prev = s->a;
    s->y_prev = y;
    s->flags |= RM_LAW_FL_PREV;
    s->a = next;
    s->k++;
    out->a_next = next;
    return 0;
}

int rm_law_update(rm_law_state_t *s, const rm_law_params_t *p, rm_model_t *m, int32_t y, rm_law_step_t *out)
{
    const int rc = update(s, p, m, y, out);
    if (rc == 0 && (out->stop_reason == RM_STOP_ITERATION_CAP || out->stop_reason == RM_STOP_UNREACHABLE) &&
        (s->flags & RM_LAW_FL_PARK) == 0U && (s->best_a != s->a || s->best_sign != s->reset_sign)) {
        /* park at the best amplitude seen, then report */
        s->park_reason = out->stop_reason;
        s->flags |= RM_LAW_FL_PARK;
        s->a = s->best_a;
        s->reset_sign = s->best_sign;
        /* k is not incremented: the parking pulse is not an iteration of the law, so the
         * reported count never exceeds max_iter */
        out->a_next = s->a;
        out->stop_reason = RM_STOP_NONE;
    }
    return rc;
}

/* The local window A +- w of a re-engaged sequence (law.h), into s->lo / s->hi. */
static void local_window(rm_law_state_t *s, const rm_model_t *m)
{
    const int32_t a_max = m->table->a_max;
    int32_t w = a_max / 16; /* a flat model says nothing about the distance */
    int32_t slope = 0;
    if (rm_model_drho(m, s->a, s->reset_sign, &slope) == 0 && slope > 0) {
        int32_t d = 0;
        /* |e| Q11.20 / slope Q8.24 per volt -> Q20.11 (as rm_law_slope_step) */
        if (rm_div_round((int64_t)rm_abs32_sat(s->e) * ((int64_t)1 << (RM_SLOPE_FRAC_BITS - RM_Y_FRAC_BITS + RM_VOLT_FRAC_BITS)),
                         slope, 1, &d) == 0) {
            w = d > a_max / 2 ? a_max : 2 * d;
        }
    }
    if (w < 8) {
        w = 8;
    }
    s->lo = rm_law_clamp_side(s, a_max, (int64_t)s->a - w);
    s->hi = rm_law_clamp_side(s, a_max, (int64_t)s->a + w);
    s->flags |= RM_LAW_FL_LOCAL;
}

int rm_law_reengage(rm_law_state_t *s, const rm_law_params_t *p, rm_model_t *m, int32_t e_est,
                    rm_law_step_t *out)
{
    if (s == NULL || p == NULL || m == NULL || m->table == NULL || out == NULL || (unsigned)s->law >= RM_LAW_COUNT) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    s->k = 0; /* the re-engaged pulse is the sequence's first (k = 1 after the step) */
    s->flags &= (uint8_t)~RM_LAW_FL_PARK;
    s->best_e = INT32_MAX; /* the held point becomes the best one (update) */
    s->best_sign = s->reset_sign;
    s->hold_n = 0;
    s->hold_sum = 0;
    s->e = e_est;
    local_window(s, m);
    if (laws[s->law]->reengage != NULL) {
        laws[s->law]->reengage(s, p, m);
    }
    return rm_law_update(s, p, m, rm_add_sat(s->target, e_est), out);
}
