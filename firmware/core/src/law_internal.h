/* remnant core: what the update laws share (not part of the API; see law.h).
 *
 * law.c holds the parts common to every law (begin, convergence and iteration-cap checks,
 * best-point tracking and parking, clamping to the reachable side, the shared step guard) and
 * the table of laws indexed by rm_law_id_t; each law_<name>.c provides one rm_law_ops_t.
 * Adding a law: a schema entry (enum Law), an RM_LAW_* value in law.h (wire_check.c ties it to
 * the schema), a law_<name>.c with its rm_law_ops_t, one line in law.c's table, the file in
 * CMakeLists.txt. */
#ifndef REMNANT_LAW_INTERNAL_H
#define REMNANT_LAW_INTERNAL_H

#include "remnant/law.h"

/* rm_law_state_t.flags */
#define RM_LAW_FL_PREV 0x01U    /* (a_prev, y_prev) valid */
#define RM_LAW_FL_HAVE_LO 0x02U /* lo is a measured point (below target) */
#define RM_LAW_FL_HAVE_HI 0x04U /* hi is a measured point (above target) */
#define RM_LAW_FL_FLIPPED 0x08U /* SAFE_SECANT already switched to the other reset sign once */
#define RM_LAW_FL_PARK 0x10U    /* the pulse in flight parks at the best amplitude */
#define RM_LAW_FL_LOCAL 0x20U   /* SAFE_SECANT: unmeasured bracket ends are local (re-engaged) */

/* step(): *cand starts afresh on the (new) reset side, with no previous point. */
#define RM_LAW_STEP_FRESH 0xFFU

typedef struct rm_law_ops {
    /* A_1 (clamped to the side by the caller); s->target, s->reset_sign are set. */
    int (*first)(const rm_law_state_t *s, const rm_law_params_t *p, const rm_model_t *m, int32_t *a);
    /* NULL, or called with every measurement that did not converge, before the iteration cap
     * (SAFE_SECANT's bracket); s->e, s->y are the measurement's. */
    void (*observe)(rm_law_state_t *s, const rm_law_params_t *p);
    /* The next amplitude, unclamped, into *cand (preset to s->a); s->e, s->y as above, the
     * previous point in a_prev / y_prev if RM_LAW_FL_PREV. Returns RM_STOP_NONE (pulse *cand),
     * a stop reason, or RM_LAW_STEP_FRESH. */
    uint8_t (*step)(rm_law_state_t *s, const rm_law_params_t *p, const rm_model_t *m, int64_t *cand);
    /* 1: the shared guard: a step of 0 moves 1 LSB against the error; pinned at the end of the
     * side twice -> UNREACHABLE. 0: the law keeps its own (SAFE_SECANT's bracket). */
    uint8_t guard;
    /* NULL, or called by rm_law_reengage before the step from the held amplitude (SAFE_SECANT:
     * the local bracket); s->e is the estimated error. */
    void (*reengage)(rm_law_state_t *s, const rm_law_params_t *p, const rm_model_t *m);
} rm_law_ops_t;

extern const rm_law_ops_t rm_law_baseline_ops;
extern const rm_law_ops_t rm_law_newton_ops;
extern const rm_law_ops_t rm_law_secant_ops;
extern const rm_law_ops_t rm_law_safe_secant_ops;

/* Shared helpers (law.c). */
/* The reachable side of the reset sign: [0, A_max] for -1, [-A_max, 0] for +1. */
/* (inline: every law step clamps) */
static inline int32_t rm_law_side_lo(const rm_law_state_t *s, int32_t a_max) { return s->reset_sign < 0 ? 0 : -a_max; }
static inline int32_t rm_law_side_hi(const rm_law_state_t *s, int32_t a_max) { return s->reset_sign < 0 ? a_max : 0; }
static inline int32_t rm_law_clamp_side(const rm_law_state_t *s, int32_t a_max, int64_t a)
{
    const int64_t lo = rm_law_side_lo(s, a_max);
    const int64_t hi = rm_law_side_hi(s, a_max);
    return (int32_t)(a < lo ? lo : (a > hi ? hi : a));
}
/* first(): a0, mirrored for reset sign +1 (BASELINE, NEWTON, SECANT). */
int rm_law_first_a0(const rm_law_state_t *s, const rm_law_params_t *p, const rm_model_t *m, int32_t *a);
/* Model-slope (Newton) candidate A - e / rho'(A); -1 if the slope is not usable. */
int rm_law_slope_step(const rm_law_state_t *s, const rm_model_t *m, int64_t *cand);

#endif
