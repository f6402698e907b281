/* remnant core: SAFE_SECANT law (the default; law.h): A_1 = rho_model^-1(y_d); a bracket
 * [lo, hi] of measured points on the reachable side; the secant step if it lands strictly inside
 * the bracket, else the fallback (model slope, or bisection); one switch of the reset sign when
 * the bracket collapses, then UNREACHABLE. */
#include "law_internal.h"

static int first(const rm_law_state_t *s, const rm_law_params_t *p, const rm_model_t *m, int32_t *a)
{
    (void)p;
    return rm_model_rho_inv(m, s->target, s->reset_sign, a);
}

/* A measurement within the noise floor of the target does not move the bracket. */
static void observe(rm_law_state_t *s, const rm_law_params_t *p)
{
    const int32_t e = s->e;
    if (rm_abs32_sat(e) <= p->noise_floor) {
        return;
    }
    if (e < 0 && s->a >= s->lo) {
        s->lo = s->a;
        s->flags |= RM_LAW_FL_HAVE_LO;
    } else if (e > 0 && s->a <= s->hi) {
        s->hi = s->a;
        s->flags |= RM_LAW_FL_HAVE_HI;
    }
}

/* The bisection fallback: halfway from A_k to the bracket end the error points to. It is the
 * bracket's midpoint whenever this measurement moved the other end to A_k; when it did not (a
 * reading within the noise floor, or a wide bracket after re-engaging) it stays near A_k, where
 * (lo + hi) / 2 of a wide bracket would jump far (0.39 FS when holding under noise). Measured
 * against (lo + hi) / 2 under noise: bench/firmware/hold. */
static int64_t halfway(const rm_law_state_t *s, int32_t lo_ok, int32_t hi_ok)
{
    const int64_t end = s->e < 0 ? hi_ok : lo_ok;
    int64_t c = ((int64_t)s->a + end) / 2;
    if (c < lo_ok || c > hi_ok) { /* A_k outside the bracket (a reading noise contradicted) */
        c = ((int64_t)lo_ok + hi_ok) / 2;
    }
    return c;
}

/* Re-engaging from the held amplitude: the local bracket rm_law_reengage set (law.h) has no
 * measured end and no previous point yet. */
static void reengage(rm_law_state_t *s, const rm_law_params_t *p, const rm_model_t *m)
{
    (void)p;
    (void)m;
    s->flags = RM_LAW_FL_LOCAL;
}

static uint8_t step(rm_law_state_t *s, const rm_law_params_t *p, const rm_model_t *m, int64_t *cand)
{
    const int32_t a_max = m->table->a_max;
    const int32_t e = s->e;
    const int32_t lo_ok = s->lo + ((s->flags & RM_LAW_FL_HAVE_LO) ? 1 : 0);
    const int32_t hi_ok = s->hi - ((s->flags & RM_LAW_FL_HAVE_HI) ? 1 : 0);
    if (lo_ok > hi_ok && (s->flags & RM_LAW_FL_LOCAL) != 0U) {
        /* collapsed against a local end of a re-engaged bracket: only that end was a guess */
        s->flags &= (uint8_t)~RM_LAW_FL_LOCAL;
        if ((s->flags & RM_LAW_FL_HAVE_LO) == 0U) {
            s->lo = rm_law_side_lo(s, a_max);
        }
        if ((s->flags & RM_LAW_FL_HAVE_HI) == 0U) {
            s->hi = rm_law_side_hi(s, a_max);
        }
        return step(s, p, m, cand);
    }
    if (lo_ok > hi_ok) {
        /* Collapsed: no amplitude on this side meets the target within tol (between two levels
         * of a staircase plant, beyond the range, or on the wrong side because the model's
         * post-reset remnant misjudged it). The levels of the other reset sign differ, so try
         * that side once before reporting UNREACHABLE. */
        if ((s->flags & RM_LAW_FL_FLIPPED) != 0U) {
            return RM_STOP_UNREACHABLE;
        }
        s->reset_sign = (int8_t)-s->reset_sign;
        s->lo = rm_law_side_lo(s, a_max);
        s->hi = rm_law_side_hi(s, a_max);
        s->flags = RM_LAW_FL_FLIPPED; /* (best_* survive the switch) */
        int32_t a = 0;
        if (rm_model_rho_inv(m, s->target, s->reset_sign, &a) < 0) {
            return RM_STOP_FAULT;
        }
        *cand = a;
        return RM_LAW_STEP_FRESH;
    }
    int ok = 0;
    if ((s->flags & RM_LAW_FL_PREV) != 0U && s->a != s->a_prev) {
        const int64_t dy = (int64_t)s->y - s->y_prev;
        const int64_t da = (int64_t)s->a - s->a_prev;
        if (rm_abs64(dy) > p->noise_floor && ((dy > 0) == (da > 0))) {
            int32_t st = 0;
            if (rm_div_round(da * e, dy, 1, &st) == 0) {
                *cand = (int64_t)s->a - st;
                ok = *cand >= lo_ok && *cand <= hi_ok;
            }
        }
    }
    if (!ok && p->fallback == RM_FALLBACK_SLOPE && rm_law_slope_step(s, m, cand) == 0) {
        ok = *cand >= lo_ok && *cand <= hi_ok;
    }
    if (!ok) {
        *cand = halfway(s, lo_ok, hi_ok);
    }
    if (*cand == s->a) { /* a measured point again: move 1 LSB against the error */
        *cand += e > 0 ? -1 : 1;
        if (*cand < lo_ok || *cand > hi_ok) {
            *cand = halfway(s, lo_ok, hi_ok);
        }
    }
    return RM_STOP_NONE;
}

const rm_law_ops_t rm_law_safe_secant_ops = {first, observe, step, 0U, reengage};
