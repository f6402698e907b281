/* remnant core: the iterative remnant update laws (integer only), one state per channel.
 *
 * The iteration (paper, eq. (general_iterative_remnant_input)): reset to reset_sign * A_max,
 * pulse to A_k, measure the remnant y_k, e_k = y_k - y_d, choose A_{k+1}. Amplitudes are
 * Q20.11 = the wire LSB, so a law always uses exactly the amplitude that was applied.
 *
 * Reset sign: -1 (reset to -A_max, A in [0, A_max]) unless the target is below the model's
 * post-reset remnant rho(0, -1); then +1 (mirrored: reset to +A_max, A in [-A_max, 0]).
 * The remnant curve is non-decreasing in A on both sides.
 *
 * Laws (RM_LAW_*, the wire enum):
 *  BASELINE    A_1 = a0 (mirrored), A_{k+1} = A_k - lambda e_k            (Vasquez et al.)
 *  NEWTON      A_1 = a0, A_{k+1} = A_k - e_k / rho'_model(A_k)
 *  SECANT      A_1 = a0, A_2 = a1, A_{k+1} = A_k - (A_k - A_{k-1}) e_k / (y_k - y_{k-1})
 *              (the paper's; stops with FAULT when y_k == y_{k-1})
 *  SAFE_SECANT (default) A_1 = rho_model^-1(y_d); a bracket [lo, hi] on the reachable side
 *              (a measurement below target raises lo, above lowers hi); step: secant through
 *              the last two points, else (no second point, |y_k - y_{k-1}| <= noise_floor,
 *              non-positive slope, or the step leaves the open bracket) the fallback: the
 *              model-slope step if it lands strictly inside the bracket, else bisection.
 * All laws: amplitudes clamped to the reachable side (within +-A_max); a rounded step of 0
 * moves 1 LSB against the error.
 * Stop reasons (RM_STOP_*): CONVERGED once |e_k| <= tol; ITERATION_CAP after max_iter pulses;
 * UNREACHABLE when the bracket has collapsed to 1 LSB on both reset signs (SAFE_SECANT: after a
 * collapse on the first side it switches the reset sign once, since a staircase plant's levels
 * differ between the sides and the model may misjudge the side) or the amplitude is pinned
 * at the end of the side with the error pointing outwards twice (other laws); FAULT on a
 * numerical failure (division by zero in SECANT / NEWTON with a zero model slope).
 * Parking: when a law stops with ITERATION_CAP or UNREACHABLE and its last pulse was not the
 * best one seen (smallest |e|), it asks for one more pulse at the best amplitude (and reset
 * sign), so the mirror is left at the best reachable remnant; the stop reason is reported after
 * that pulse's measurement (unchanged even if noise puts that one within tol). The parking
 * pulse is not counted in k (the reported iteration): k counts the law's iterations and never
 * exceeds max_iter; a parked channel applied at most one pulse more (k + 1).
 * Implementation: one file per law (src/law_<name>.c) behind a table in src/law.c; see
 * src/law_internal.h for how to add one.
 * Hold and re-engage: after CONVERGED the channel holds; its readings are averaged and it
 * re-engages (rm_law_reengage) when the mean is beyond tol by more than the noise explains, or a
 * single reading leaves reengage + 5 sigma (src/hold.c; docs/control-laws.md). */
#ifndef REMNANT_LAW_H
#define REMNANT_LAW_H

#include <stdint.h>
#include "remnant/fixed.h"
#include "remnant/model.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Update laws (wire enum). */
typedef enum {
    RM_LAW_BASELINE = 0,
    RM_LAW_NEWTON = 1,
    RM_LAW_SECANT = 2,
    RM_LAW_SAFE_SECANT = 3
} rm_law_id_t;
#define RM_LAW_COUNT 4

/* Stop reasons (wire enum). */
typedef enum {
    RM_STOP_NONE = 0,
    RM_STOP_CONVERGED = 1,
    RM_STOP_ITERATION_CAP = 2,
    RM_STOP_UNREACHABLE = 3,
    RM_STOP_FAULT = 4,
    RM_STOP_STOPPED = 5
} rm_stop_reason_t;

/* Fallback of SAFE_SECANT. */
#define RM_FALLBACK_SLOPE 0U  /* model-slope step if inside the bracket, else bisection */
#define RM_FALLBACK_BISECT 1U /* always bisection */

/* Law parameters (per channel). rm_law_params_default() gives the defaults in brackets. */
typedef struct rm_law_params {
    int32_t tol;         /* Q11.20, > 0 [1e-3] */
    int32_t reengage;    /* Q11.20, >= tol [2 * tol] */
    int32_t noise_floor; /* Q11.20, >= 0: smallest |y_k - y_{k-1}| a secant may divide by [2e-4] */
    int32_t lambda;      /* Q16.16 volts per output unit, > 0 (BASELINE) [200 V] */
    int32_t a0;          /* Q20.11, > 0 (first pulse of BASELINE/NEWTON/SECANT; mirrored) [50 V] */
    int32_t a1;          /* Q20.11, > 0 (second pulse of SECANT) [100 V] */
    uint8_t max_iter;    /* pulses, 1..255 [20] */
    uint8_t fallback;    /* RM_FALLBACK_* [RM_FALLBACK_SLOPE] */
} rm_law_params_t;

/* One channel's law state (caller owned). */
typedef struct rm_law_state {
    int32_t target;  /* y_d, Q11.20 */
    int32_t a;       /* A_k: the amplitude being / last applied, Q20.11 */
    int32_t y;       /* y_k (valid when k >= 1 and an update ran) */
    int32_t a_prev;  /* A_{k-1} */
    int32_t y_prev;  /* y_{k-1} */
    int32_t lo, hi;  /* bracket (amplitudes), lo <= hi, on the reachable side */
    int32_t e;       /* last error e_k, Q11.20 */
    uint8_t law;     /* rm_law_id_t */
    int8_t reset_sign; /* -1 or +1 */
    uint8_t k;       /* iterations (pulses) so far, <= max_iter; the parking pulse is not counted */
    uint8_t flags;   /* internal */
    int32_t best_a;  /* amplitude with the smallest |e| so far (for parking) */
    int32_t best_e;  /* its |e| */
    int8_t best_sign; /* its reset sign */
    uint8_t park_reason; /* stop reason pending behind the parking pulse */
    uint8_t hold_n;  /* HOLD after CONVERGED: readings averaged in hold_sum (src/hold.c) */
    int32_t hold_sum; /* their errors summed, Q11.20 */
} rm_law_state_t;

/* The result of one update. */
typedef struct rm_law_step {
    int32_t a_next;      /* next amplitude (valid when stop_reason == RM_STOP_NONE) */
    int32_t e;           /* e_k of the measurement just processed */
    uint8_t stop_reason; /* RM_STOP_NONE: pulse a_next next; otherwise stop and hold */
} rm_law_step_t;

/* The defaults, for a table / node with the given A_max (a0, a1 are clamped to it). */
void rm_law_params_default(rm_law_params_t *p);

/* Check parameters against A_max (Q20.11). 0 or -RM_ERR_BAD_PARAM. */
int rm_law_params_check(const rm_law_params_t *p, int32_t a_max);

/* Begin an iteration sequence: picks the reset sign and A_1 (written to s->a and *a_first).
 * target must be inside the wire range. s is fully (re)initialized. */
int rm_law_begin(rm_law_state_t *s, rm_law_id_t law, const rm_law_params_t *p, const rm_model_t *m,
                 int32_t target, int32_t *a_first);

/* Process the measurement y (Q11.20) of the pulse s->a: updates s, fills *out. On
 * RM_STOP_NONE, s->a is the next amplitude (== out->a_next) and s->k was incremented. The
 * model learns the point (A_k, y) first (learn.h), so this step already uses it. */
int rm_law_update(rm_law_state_t *s, const rm_law_params_t *p, rm_model_t *m, int32_t y,
                  rm_law_step_t *out);

/* Re-engage a converged, holding channel from its held amplitude s->a (never from scratch):
 * e_est (Q11.20) is the held remnant's estimated error (the mean of the hold readings). The
 * law's iteration count restarts (the re-engaged pulse is k = 1), the best point is the held one, and the
 * law takes its next step from there as if e_est had been measured, inside a LOCAL window
 * A +- w, w = 2 |e_est| / rho'_model(A) (at least 8 LSB, A_max / 16 on a flat model):
 * BASELINE / NEWTON / SECANT their formula (SECANT through its last point before convergence)
 * clamped to the window (pinned at an edge, that edge moves out by the width), SAFE_SECANT with the window as its
 * bracket (an end widened to the side only if the bracket collapses against it). Fills *out as
 * rm_law_update (a stop reason if the law refuses to move: then the channel keeps holding). */
int rm_law_reengage(rm_law_state_t *s, const rm_law_params_t *p, rm_model_t *m, int32_t e_est,
                    rm_law_step_t *out);

/* A reading of a channel HOLDing after CONVERGED (no pulse since: the remnant is the held one)
 * (src/hold.c). The readings' errors are averaged (hold_n, hold_sum; a window of 16..31) and
 * the channel re-engages (rm_law_reengage from the held amplitude) when
 *   the mean is beyond tol by more than the noise explains: |sum| - n tol > 2 sigma sqrt(n)
 *     (sigma = noise_floor / 3, the noise floor being 3 sigma), e_est = the mean; or
 *   one reading leaves max(reengage, tol) + 5 sigma (a disturbance), e_est = that reading.
 * Converging takes |e| <= tol, re-engaging more: that gap is the hysteresis. out->stop_reason:
 * RM_STOP_CONVERGED: keep holding; RM_STOP_NONE: pulse out->a_next (s re-engaged); another
 * stop reason: the law refused to move (keep holding, s says why). */
int rm_law_hold_reading(rm_law_state_t *s, const rm_law_params_t *p, rm_model_t *m, int32_t y,
                        rm_law_step_t *out);

#ifdef __cplusplus
}
#endif
#endif
