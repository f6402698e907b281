/* remnant core: the MIRROR drive (core.h, docs/coupling.md). One group of channels goes through
 * the phases of an iteration together, each phase starting when every channel of the group
 * finished the last (a barrier), so that within a phase all drive voltages move the same way and
 * every channel's coupled input u_i = v_i + c * sum of its neighbours' v_j is monotone, peaking
 * at (I + c L) A. The drive A solves (I + c L) A = A_eff, A_eff being what each channel's own law
 * asks for: the laws run as if the mirror were uncoupled. Phases: 1 all to -A_max, 2 all to 0 V,
 * 3 all pulses, 4 all to 0 V, 5 the readings (a 0 V segment with measure = 1). The readings have
 * a phase of their own: a reading taken at the end of a channel's own return to 0 V would see
 * the neighbours still on their way down (u_i > 0, off by c times their remaining volts). */
#include "core_internal.h"

/* Gauss-Seidel sweeps of the inversion at most: the error shrinks at least by 4c a sweep (16 at
 * c = 0.15 for the 2^22 LSB of +-A_max; 4c close to 1 needs the cap). */
#define RM_MIRROR_SWEEPS 512U
#define RM_MIRROR_PHASES 5U

static int member(const rm_core_t *c, uint16_t i) { return (c->ch[i].flags & RM_FL_MIRROR) != 0U; }

/* Drive amplitudes are kept per channel in 16 bits, as fractions of A_max (rm_channel_t.mirror_a:
 * the struct's padding; an int32 array would cost 1 KiB at 256 channels). Resolution A_max / 65535
 * (3 mV at 200 V), far below a remnant tolerance. */
static uint16_t to_frac(const rm_core_t *c, int32_t a)
{
    return (uint16_t)(((int64_t)a * 65535 + c->a_max / 2) / c->a_max); /* 0 <= a <= A_max */
}

/* Volts (Q20.11) of a sum of fractions, rounded. */
static int32_t of_frac(const rm_core_t *c, uint32_t f)
{
    return (int32_t)(((int64_t)f * c->a_max + 32767) / 65535);
}

/* The group's channels are the layout's, row-major: the sum of the up/down/left/right
 * neighbours' drive amplitudes in volts (non-members are at 0 V: their mirror_a is 0). */
static int64_t neighbour_sum(const rm_core_t *c, uint16_t i)
{
    const rm_mirror_t *m = &c->mirror;
    const uint16_t cols = m->cols, r = (uint16_t)(i / cols), q = (uint16_t)(i % cols);
    uint32_t s = 0;
    if (r > 0U) {
        s += c->ch[i - cols].mirror_a;
    }
    if (r + 1U < m->rows) {
        s += c->ch[i + cols].mirror_a;
    }
    if (q > 0U) {
        s += c->ch[i - 1U].mirror_a;
    }
    if (q + 1U < cols) {
        s += c->ch[i + 1U].mirror_a;
    }
    return of_frac(c, s);
}

/* c * s in Q20.11 (c Q16.16), rounded half away from zero. */
static int64_t coupled(const rm_core_t *c, int64_t s)
{
    const int64_t p = (int64_t)c->cfg.coupling * s;
    return p >= 0 ? (p + 32768) >> 16 : -((-p + 32768) >> 16);
}

/* What channel i's law asks for as its effective pulse (a mirrored-reset amplitude is not part
 * of the synchronised drive: such a channel is stopped UNREACHABLE and pulses 0). */
static int32_t a_eff(const rm_core_t *c, uint16_t i)
{
    const rm_channel_t *ch = &c->ch[i];
    return ch->ls.reset_sign > 0 ? 0 : rm_clamp32(ch->ls.a, 0, c->a_max);
}

/* A = (I + c L)^-1 A_eff, projected on [0, A_max] at every step (every pulse ramp must go up);
 * counts the channels whose unconstrained amplitude is outside that range. */
static void invert(rm_core_t *c)
{
    rm_mirror_t *m = &c->mirror;
    const uint16_t nch = c->cfg.channels;
    for (uint16_t i = 0; i < nch; i++) {
        c->ch[i].mirror_a = member(c, i) ? to_frac(c, a_eff(c, i)) : 0U;
    }
    for (uint32_t sweep = 0; sweep < RM_MIRROR_SWEEPS; sweep++) {
        int changed = 0;
        for (uint16_t i = 0; i < nch; i++) {
            if (member(c, i)) {
                const int64_t x = (int64_t)a_eff(c, i) - coupled(c, neighbour_sum(c, i));
                const uint16_t v = to_frac(c, (int32_t)(x < 0 ? 0 : (x > c->a_max ? c->a_max : x)));
                changed |= v != c->ch[i].mirror_a;
                c->ch[i].mirror_a = v;
            }
        }
        if (!changed) {
            break;
        }
    }
    for (uint16_t i = 0; i < nch; i++) {
        if (member(c, i)) {
            const int64_t x = (int64_t)a_eff(c, i) - coupled(c, neighbour_sum(c, i));
            m->clamped += (x < 0 || x > c->a_max) ? 1U : 0U;
        }
    }
}

/* Channel i leaves the group (stopped, aborted, faulted): back to 0 V if it is not there. */
static void leave(rm_core_t *c, uint16_t i)
{
    rm_channel_t *ch = &c->ch[i];
    ch->flags &= (uint8_t)~RM_FL_MIRROR;
    if (ch->v_now != 0 && ch->state != RM_STATE_FAULT) {
        ch->flags |= RM_FL_RAMP0; /* (a fault has asked for it already) */
    }
    rm_ix_sync(c, i);
}

/* A stop reason now for a channel whose target needs the mirrored reset. */
static void unreachable(rm_core_t *c, uint16_t i)
{
    rm_channel_t *ch = &c->ch[i];
    ch->ls.e = rm_sub_sat(ch->y_meas, ch->target);
    rm_ch_set_state(c, i, RM_STATE_HOLD, RM_STOP_UNREACHABLE);
}

/* Members wait in RESET at a segment index > 0: outside the scheduler's amplifier queue. */
static void to_reset(rm_core_t *c, uint16_t i)
{
    c->ch[i].seg = 1;
    rm_ch_set_state(c, i, RM_STATE_RESET, c->ch[i].stop_reason);
}

int rm_mirror_start(rm_core_t *c, uint16_t first, uint16_t end, uint16_t *affected)
{
    const uint16_t nch = c->cfg.channels;
    const uint32_t active = (uint32_t)c->state_count[RM_STATE_RESET] + c->state_count[RM_STATE_PULSE] +
                            c->state_count[RM_STATE_AWAIT_MEASUREMENT] + c->state_count[RM_STATE_UPDATE];
    if (c->mirror.active || active > 0U) {
        return -RM_ERR_STATE; /* independent pulses would disturb the group, and a second group too */
    }
    if (c->cfg.n_amp < nch) {
        return -RM_ERR_HARD_LIMIT; /* every channel must be driven at once */
    }
    if ((uint32_t)c->cfg.layout_rows * c->cfg.layout_cols != nch) {
        return -RM_ERR_BAD_PARAM; /* the layout is not the node's channels */
    }
    rm_mirror_t *m = &c->mirror;
    m->rows = c->cfg.layout_rows; /* kept for the run: a layout written meanwhile waits for the next */
    m->cols = c->cfg.layout_cols;
    m->iterations = 0;
    m->clamped = 0;
    uint16_t started = 0, members = 0;
    for (uint16_t i = first; i < end; i++) {
        const uint8_t st = c->ch[i].state;
        if (st != RM_STATE_IDLE && st != RM_STATE_HOLD) {
            continue;
        }
        const int rc = rm_ch_begin(c, i);
        if (rc < 0) { /* cannot: targets and parameters are validated on entry */
            rm_ch_fault(c, i, rc);
            continue;
        }
        started++;
        if (c->ch[i].ls.reset_sign > 0) {
            unreachable(c, i); /* below the post-reset remnant */
            continue;
        }
        c->ch[i].flags |= RM_FL_MIRROR;
        to_reset(c, i);
        members++;
    }
    *affected = started;
    if (members > 0U) {
        m->active = 1;
        m->phase = 1;
        m->emitted = 0;
        m->cursor = 0;
        m->iterations = 1;
        invert(c);
    }
    return 0;
}

/* Hand out the phase's segments from the cursor; emitted once every member has its own. */
static void emit_phase(rm_core_t *c, uint32_t now, rm_segment_t *out, size_t cap, size_t *n)
{
    rm_mirror_t *m = &c->mirror;
    const uint16_t nch = c->cfg.channels;
    if (m->cursor == 0U) {
        m->t_end = now;
    }
    for (uint16_t i = m->cursor; i < nch; i++) {
        rm_channel_t *ch = &c->ch[i];
        if (!member(c, i)) {
            continue;
        }
        if (!rm_is_active(ch->state)) {
            leave(c, i);
            continue;
        }
        if (*n >= cap) {
            m->cursor = i;
            return;
        }
        rm_segment_t *seg = &out[(*n)++];
        switch (m->phase) {
        case 1: rm_sched_emit(c, i, now, -c->a_max, 0, seg); break;
        case 2:
        case 4: rm_sched_emit(c, i, now, 0, 0, seg); break;
        case 3: {
            const int32_t a = of_frac(c, ch->mirror_a);
            const int64_t u = (int64_t)a + coupled(c, neighbour_sum(c, i)); /* what the channel sees */
            rm_sched_emit_as(c, i, now, a, (int32_t)(u > c->a_max ? c->a_max : u), 0, seg);
            rm_ch_set_state(c, i, RM_STATE_PULSE, ch->stop_reason);
            break;
        }
        default:
            if (c->state_count[RM_STATE_AWAIT_MEASUREMENT] == 0U) {
                c->meas_clock = now; /* the first measurement due: a quiet spell before is no loss */
            }
            rm_sched_emit(c, i, now, 0, 1, seg);
            rm_ch_set_state(c, i, RM_STATE_AWAIT_MEASUREMENT, ch->stop_reason);
            break;
        }
        ch->seg = m->phase < RM_SEG_DONE ? m->phase : (uint8_t)RM_SEG_DONE;
        if ((int32_t)(ch->t_due - m->t_end) > 0) {
            m->t_end = ch->t_due;
        }
    }
    m->emitted = 1;
    m->cursor = 0;
}

/* One member's law on its measurement; a channel that already has a stop reason keeps its
 * amplitude (it is pulsed again: the reset wiped it). */
static void step(rm_core_t *c, uint16_t i)
{
    rm_channel_t *ch = &c->ch[i];
    ch->ls.e = rm_sub_sat(ch->y_meas, ch->target);
    if (ch->flags & RM_FL_STOP_REQ) {
        ch->flags &= (uint8_t)~(RM_FL_STOP_REQ | RM_FL_RESTART | RM_FL_MIRROR);
        rm_ch_set_state(c, i, RM_STATE_HOLD, RM_STOP_STOPPED);
        return;
    }
    rm_status_mark_iteration(c, i);
    if (ch->flags & RM_FL_RESTART) {
        const int rc = rm_ch_begin(c, i); /* the new target, from the law's first amplitude */
        if (rc < 0) {
            rm_ch_fault(c, i, rc);
        } else if (ch->ls.reset_sign > 0) {
            ch->flags &= (uint8_t)~RM_FL_MIRROR;
            unreachable(c, i);
        }
        return;
    }
    if (ch->stop_reason != RM_STOP_NONE) {
        return;
    }
    rm_law_step_t st;
    const int rc = rm_law_update(&ch->ls, &ch->lp, &ch->model, ch->y_meas, &st);
    if (rc < 0 || st.stop_reason == RM_STOP_FAULT) {
        rm_ch_fault(c, i, rc < 0 ? rc : -RM_ERR_LAW_FAULT);
    } else if (st.stop_reason != RM_STOP_NONE) {
        ch->stop_reason = st.stop_reason;
    } else if (ch->ls.reset_sign > 0) {
        ch->stop_reason = RM_STOP_UNREACHABLE; /* the law switched to the mirrored reset */
    }
}

/* Every member measured: the laws, then the next iteration or, when every member has a stop
 * reason, HOLD for all. */
static void laws(rm_core_t *c)
{
    rm_mirror_t *m = &c->mirror;
    const uint16_t nch = c->cfg.channels;
    uint16_t open = 0;
    for (uint16_t i = 0; i < nch; i++) {
        if (!member(c, i)) {
            continue;
        }
        if (c->ch[i].state != RM_STATE_UPDATE) {
            leave(c, i);
            continue;
        }
        step(c, i);
        open = (uint16_t)(open + (member(c, i) && c->ch[i].stop_reason == RM_STOP_NONE ? 1U : 0U));
    }
    for (uint16_t i = 0; i < nch; i++) {
        if (!member(c, i)) {
            continue;
        }
        if (open == 0U) {
            c->ch[i].flags &= (uint8_t)~RM_FL_MIRROR;
            rm_ch_set_state(c, i, RM_STATE_HOLD, c->ch[i].stop_reason);
        } else {
            to_reset(c, i);
        }
    }
    m->phase = 1;
    m->emitted = 0;
    m->cursor = 0;
    if (open == 0U) {
        m->active = 0;
        return;
    }
    m->iterations++;
    invert(c);
}

void rm_mirror_tick(rm_core_t *c, uint32_t now, rm_segment_t *out, size_t cap, size_t *n)
{
    rm_mirror_t *m = &c->mirror;
    const uint16_t nch = c->cfg.channels;
    for (;;) {
        if (!m->emitted) {
            emit_phase(c, now, out, cap, n);
            if (!m->emitted) {
                return; /* cap reached: the rest in the next tick */
            }
        }
        if (m->phase < RM_MIRROR_PHASES) {
            if (!rm_time_reached(now, m->t_end)) {
                return; /* barrier: every segment of the phase done first */
            }
            m->phase++;
            m->emitted = 0;
            continue;
        }
        /* the readings: wait for every one (a channel timing out faults and leaves) */
        while (m->cursor < nch && !(member(c, m->cursor) && c->ch[m->cursor].state == RM_STATE_AWAIT_MEASUREMENT)) {
            m->cursor++;
        }
        if (m->cursor < nch) {
            return;
        }
        laws(c);
        if (!m->active) {
            return;
        }
    }
}

uint32_t rm_mirror_next_due(const rm_core_t *c, uint32_t now)
{
    const rm_mirror_t *m = &c->mirror;
    if (!m->active || (m->emitted && m->phase >= RM_MIRROR_PHASES)) {
        return UINT32_MAX; /* nothing runs, or the measurements come first */
    }
    if (!m->emitted || rm_time_reached(now, m->t_end)) {
        return 0;
    }
    return m->t_end - now;
}
