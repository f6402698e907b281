/* remnant core: the amplifier scheduler (rm_core_tick): urgent ramps to 0 V, timeouts, law
 * updates, due segments round robin, free amplifiers granted round robin; rm_core_next_due. */
#include "core_internal.h"

/* ceil(|to - from| / slew) + settle_us, in us. |to - from| is in 1/2048 V and slew in V/ms, so
 * the duration is dv * 1000 / (2048 slew) = dv * 125 / (256 slew) exactly: 32 bits suffice for
 * |to - from| <= 2 RM_A_MAX_LIMIT (both ends within +-A_max), with no 64-bit division helper on
 * a 32-bit MCU. */
_Static_assert(RM_VOLT_ONE == 2048, "seg_duration's 125 / 256 is 1000 / RM_VOLT_ONE");
_Static_assert(2ULL * RM_A_MAX_LIMIT * 125U + 256ULL * 65535U < (1ULL << 32), "seg_duration fits 32 bits");
static uint32_t seg_duration(const rm_core_t *c, int32_t from, int32_t to)
{
    const uint32_t dv = (uint32_t)(from > to ? from - to : to - from);
    const uint32_t den = 256U * c->cfg.slew;
    return (dv * 125U + den - 1U) / den + c->cfg.settle_us;
}

void rm_sched_emit(rm_core_t *c, uint16_t i, uint32_t now, int32_t v, uint8_t measure, rm_segment_t *out)
{
    rm_sched_emit_as(c, i, now, v, v, measure, out);
}

void rm_sched_emit_as(rm_core_t *c, uint16_t i, uint32_t now, int32_t v, int32_t v_model, uint8_t measure,
                      rm_segment_t *out)
{
    rm_channel_t *ch = &c->ch[i];
    v = rm_clamp32(v, -c->a_max, c->a_max); /* never outside +-A_max */
    out->channel = i;
    out->voltage = v;
    out->slew = c->cfg.slew;
    out->measure = measure;
    ch->t_due = now + seg_duration(c, ch->v_now, v);
    ch->v_now = v;
    if (c->ix_count[RM_IX_AMP] == 0U || (int32_t)(ch->t_due - c->ix_amp_due) < 0) {
        c->ix_amp_due = ch->t_due; /* (a bound for every holder: the tick visits them from then) */
    }
    /* cannot fail: within +-A_max of the model's table */
    (void)rm_model_apply(&ch->model, rm_clamp32(v_model, -c->a_max, c->a_max));
}

/* Step 2 for channel i: a law update, the next segment when its current one is done (or the
 * amplifier's release), a timeout. Returns 0, or 1 when a segment was due but cap was reached. */
static int visit(rm_core_t *core, uint16_t i, uint32_t now_us, rm_segment_t *out, size_t cap, size_t *n)
{
    rm_channel_t *ch = &core->ch[i];
    int stalled = 0;
    if (ch->flags & RM_FL_MIRROR) {
        /* the group's phases (mirror.c) drive it and run its law; only its timeout is here */
    } else if (ch->state == RM_STATE_UPDATE) {
        rm_ch_run_update(core, i);
    }
    if ((ch->flags & RM_FL_AMP) && rm_time_reached(now_us, ch->t_due)) {
        /* seg 0 is never continued: a new iteration competes for an amplifier again */
        const int driving = (ch->state == RM_STATE_RESET || ch->state == RM_STATE_PULSE) && ch->seg > 0U &&
                            ch->seg < RM_SEG_DONE;
        if (driving && (ch->flags & RM_FL_RAMP0) == 0U) {
            if (*n < cap) {
                rm_ch_next_segment(core, i, now_us, &out[(*n)++]);
            } else {
                stalled = 1;
            }
        } else if ((ch->flags & RM_FL_RAMP0) == 0U) {
            ch->flags &= (uint8_t)~RM_FL_AMP; /* drive done: release the amplifier */
            core->amps_in_use--;
            rm_ix_sync(core, i);
        }
    }
    if (ch->state == RM_STATE_AWAIT_MEASUREMENT && (ch->flags & RM_FL_AMP) == 0U &&
        (uint32_t)(now_us - ch->t_due) > core->cfg.timeout_us && rm_time_reached(now_us, ch->t_due)) {
        rm_ch_timeout(core, i, now_us);
    }
    return stalled;
}

/* The channels step 2 visits, from `from` to `end`: those in UPDATE, those holding an amplifier
 * (when one's segment may be done: `amp`) and those awaiting a measurement (when a timeout may be
 * due: `await`). The others have nothing to do now. */
static uint16_t next_visit(const rm_core_t *core, int amp, int await, uint16_t from, uint16_t end)
{
    const unsigned sets = RM_IX_SET(RM_IX_UPDATE) | (amp ? RM_IX_SET(RM_IX_AMP) : 0U) |
                          (await ? RM_IX_SET(RM_IX_AWAIT) : 0U);
    return rm_ix_next(core, sets, from, end);
}

/* Step 1: urgent ramps to 0 V (abort, fault) and verify readings, regardless of the amp budget. */
static void urgent_ramps(rm_core_t *core, uint32_t now_us, rm_segment_t *out, size_t cap, size_t *np)
{
    const uint16_t nch = core->cfg.channels;
    size_t n = *np;
    if (core->ix_count[RM_IX_RAMP0] > 0U) {
        for (uint16_t i = rm_ix_next(core, RM_IX_SET(RM_IX_RAMP0), 0, nch); i < nch && n < cap;
             i = rm_ix_next(core, RM_IX_SET(RM_IX_RAMP0), (uint16_t)(i + 1U), nch)) {
            rm_channel_t *ch = &core->ch[i];
            ch->flags &= (uint8_t)~RM_FL_RAMP0;
            /* a verify's reading at rest (rm_core_verify) rides on a ramp to 0 V from 0 V */
            const uint8_t measure = (ch->flags & RM_FL_VERIFY) != 0U && ch->v_now == 0 ? 1U : 0U;
            rm_sched_emit(core, i, now_us, 0, measure, &out[n++]);
            if (!rm_is_active(ch->state)) {
                ch->seg = RM_SEG_DONE; /* a channel restarted since (START after ABORT) keeps seg 0 */
            }
            rm_ix_sync(core, i);
        }
    }
    *np = n;
}

int rm_core_tick(rm_core_t *core, uint32_t now_us, rm_segment_t *out, size_t cap)
{
    if (core == NULL || (out == NULL && cap > 0U)) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    const uint16_t nch = core->cfg.channels;
    size_t n = 0;
    /* 1. urgent ramps to 0 V (abort, fault): before everything, regardless of the amp budget */
    urgent_ramps(core, now_us, out, cap, &n);
    const uint32_t faults_before = core->faults.count;
    /* 2. round robin from rr_seg over the channels with something to do: law updates, due
     * segments, timeouts (only once the earliest possible one is reached) */
    const int await = core->ix_count[RM_IX_AWAIT] > 0U &&
                      (rm_time_reached(now_us, core->ix_timeout_at) || core->ix_timeout_us != core->cfg.timeout_us);
    const int amp = core->ix_count[RM_IX_AMP] > 0U && rm_time_reached(now_us, core->ix_amp_due);
    uint16_t resume = core->rr_seg;
    int stalled = 0;
    if (core->ix_count[RM_IX_UPDATE] > 0U || amp || await) {
        uint32_t amp_due = now_us + 0x40000000U; /* the holders' earliest, recomputed below */
        if (await) {
            core->ix_timeout_at = now_us + core->cfg.timeout_us; /* recomputed below */
            core->ix_timeout_us = core->cfg.timeout_us;
        }
        for (int pass = 0; pass < 2; pass++) {
            const uint16_t from = pass == 0 ? core->rr_seg : 0U;
            const uint16_t end = pass == 0 ? nch : core->rr_seg;
            for (uint16_t i = next_visit(core, amp, await, from, end); i < end;
                 i = next_visit(core, amp, await, (uint16_t)(i + 1U), end)) {
                if (visit(core, i, now_us, out, cap, &n) && !stalled) {
                    stalled = 1;
                    resume = i;
                }
                const rm_channel_t *ch = &core->ch[i];
                if (amp && (ch->flags & RM_FL_AMP) != 0U && (int32_t)(ch->t_due - amp_due) < 0) {
                    amp_due = ch->t_due;
                }
                if (await && (ch->ix & (1U << RM_IX_AWAIT)) != 0U) {
                    const uint32_t t = ch->t_due + core->cfg.timeout_us + 1U;
                    if ((int32_t)(t - core->ix_timeout_at) < 0) {
                        core->ix_timeout_at = t;
                    }
                }
            }
        }
        if (amp) {
            core->ix_amp_due = amp_due; /* every holder was visited: the exact earliest */
        }
    }
    core->rr_seg = (uint16_t)(stalled ? resume : (core->rr_seg + 1U) % nch);
    if (core->faults.count != faults_before) {
        urgent_ramps(core, now_us, out, cap, &n); /* channels faulted mid-drive in step 2 */
    }
    if (core->mirror.active) {
        rm_mirror_tick(core, now_us, out, cap, &n); /* the MIRROR group's phases */
    }
    /* 3. grant free amplifiers round robin to channels waiting in RESET, unless the measurements
     * stall (no new pulse while the plant may be gone) */
    if (core->ix_count[RM_IX_WAIT] > 0U && !rm_ch_stalled(core, now_us)) {
        const uint16_t base = core->rr_amp;
        for (int pass = 0; pass < 2; pass++) {
            const uint16_t from = pass == 0 ? base : 0U;
            const uint16_t end = pass == 0 ? nch : base;
            for (uint16_t i = rm_ix_next(core, RM_IX_SET(RM_IX_WAIT), from, end);
                 i < end && core->amps_in_use < core->cfg.n_amp && n < cap;
                 i = rm_ix_next(core, RM_IX_SET(RM_IX_WAIT), (uint16_t)(i + 1U), end)) {
                core->ch[i].flags |= RM_FL_AMP;
                core->amps_in_use++;
                rm_ch_next_segment(core, i, now_us, &out[n++]);
                core->rr_amp = (uint16_t)((i + 1U) % nch);
            }
        }
    }
    return (int)n;
}

uint32_t rm_core_next_due(const rm_core_t *core, uint32_t now_us)
{
    if (core == NULL) {
        return UINT32_MAX;
    }
    uint32_t best = rm_mirror_next_due(core, now_us);
    const uint16_t nch = core->cfg.channels;
    for (uint16_t i = rm_ix_next(core, RM_IX_SET(RM_IX_AMP), 0, nch); i < nch;
         i = rm_ix_next(core, RM_IX_SET(RM_IX_AMP), (uint16_t)(i + 1U), nch)) {
        const rm_channel_t *ch = &core->ch[i];
        if ((ch->state != RM_STATE_RESET && ch->state != RM_STATE_PULSE) || ch->seg == 0U || ch->seg >= RM_SEG_DONE) {
            continue;
        }
        const uint32_t d = rm_time_reached(now_us, ch->t_due) ? 0U : ch->t_due - now_us;
        if (d < best) {
            best = d;
        }
    }
    return best;
}
