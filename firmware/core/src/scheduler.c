/* remnant core: the amplifier scheduler (rm_core_tick): urgent ramps to 0 V, timeouts, law
 * updates, due segments round robin, free amplifiers granted round robin; rm_core_next_due. */
#include "core_internal.h"

/* ceil(|to - from| / slew) + settle_us, in us (64-bit: |to - from| * 1000 exceeds 32 bits). */
static uint32_t seg_duration(const rm_core_t *c, int32_t from, int32_t to)
{
    const uint64_t dv = (uint64_t)(from > to ? (int64_t)from - to : (int64_t)to - from);
    const uint64_t den = (uint64_t)RM_VOLT_ONE * c->cfg.slew;
    return (uint32_t)((dv * 1000U + den - 1U) / den) + c->cfg.settle_us;
}

void rm_sched_emit(rm_core_t *c, uint16_t i, uint32_t now, int32_t v, uint8_t measure, rm_segment_t *out)
{
    rm_channel_t *ch = &c->ch[i];
    v = rm_clamp32(v, -c->a_max, c->a_max); /* never outside +-A_max */
    out->channel = i;
    out->voltage = v;
    out->slew = c->cfg.slew;
    out->measure = measure;
    ch->t_due = now + seg_duration(c, ch->v_now, v);
    ch->v_now = v;
    (void)rm_model_apply(&ch->model, v); /* cannot fail: v is within +-A_max of the model's table */
}

int rm_core_tick(rm_core_t *core, uint32_t now_us, rm_segment_t *out, size_t cap)
{
    if (core == NULL || (out == NULL && cap > 0U)) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    const uint16_t nch = core->cfg.channels;
    size_t n = 0;
    /* 1. urgent ramps to 0 V (abort, fault): before everything, regardless of the amp budget */
    for (uint16_t i = 0; i < nch && n < cap; i++) {
        rm_channel_t *ch = &core->ch[i];
        if (ch->flags & RM_FL_RAMP0) {
            ch->flags &= (uint8_t)~RM_FL_RAMP0;
            rm_sched_emit(core, i, now_us, 0, 0, &out[n++]);
            if (!rm_is_active(ch->state)) {
                ch->seg = RM_SEG_DONE; /* a channel restarted since (START after ABORT) keeps seg 0 */
            }
        }
    }
    /* 2. per channel, round robin from rr_seg: timeouts, law updates, due segments */
    uint16_t resume = core->rr_seg;
    int stalled = 0;
    for (uint16_t k = 0; k < nch; k++) {
        uint16_t i = (uint16_t)(core->rr_seg + k);
        if (i >= nch) {
            i = (uint16_t)(i - nch);
        }
        rm_channel_t *ch = &core->ch[i];
        if (ch->state == RM_STATE_UPDATE) {
            rm_ch_run_update(core, i);
        }
        if ((ch->flags & RM_FL_AMP) && rm_time_reached(now_us, ch->t_due)) {
            /* seg 0 is never continued: a new iteration competes for an amplifier again */
            const int driving = (ch->state == RM_STATE_RESET || ch->state == RM_STATE_PULSE) && ch->seg > 0U &&
                                ch->seg < RM_SEG_DONE;
            if (driving && (ch->flags & RM_FL_RAMP0) == 0U) {
                if (n < cap) {
                    rm_ch_next_segment(core, i, now_us, &out[n++]);
                } else if (!stalled) {
                    stalled = 1;
                    resume = i;
                }
            } else if ((ch->flags & RM_FL_RAMP0) == 0U) {
                ch->flags &= (uint8_t)~RM_FL_AMP; /* drive done: release the amplifier */
                core->amps_in_use--;
            }
        }
        if (ch->state == RM_STATE_AWAIT_MEASUREMENT && (ch->flags & RM_FL_AMP) == 0U &&
            (uint32_t)(now_us - ch->t_due) > core->cfg.timeout_us && rm_time_reached(now_us, ch->t_due)) {
            rm_ch_fault(core, i);
        }
    }
    core->rr_seg = (uint16_t)(stalled ? resume : (core->rr_seg + 1U) % nch);
    /* 3. grant free amplifiers round robin to channels waiting in RESET */
    const uint16_t base = core->rr_amp;
    for (uint16_t k = 0; k < nch && core->amps_in_use < core->cfg.n_amp && n < cap; k++) {
        uint16_t i = (uint16_t)(base + k);
        if (i >= nch) {
            i = (uint16_t)(i - nch);
        }
        rm_channel_t *ch = &core->ch[i];
        if (ch->state == RM_STATE_RESET && ch->seg == 0U && (ch->flags & (RM_FL_AMP | RM_FL_RAMP0)) == 0U) {
            ch->flags |= RM_FL_AMP;
            core->amps_in_use++;
            rm_ch_next_segment(core, i, now_us, &out[n++]);
            core->rr_amp = (uint16_t)((i + 1U) % nch);
        }
    }
    return (int)n;
}

uint32_t rm_core_next_due(const rm_core_t *core, uint32_t now_us)
{
    uint32_t best = UINT32_MAX;
    if (core == NULL) {
        return best;
    }
    for (uint16_t i = 0; i < core->cfg.channels; i++) {
        const rm_channel_t *ch = &core->ch[i];
        if ((ch->flags & RM_FL_AMP) == 0U || (ch->state != RM_STATE_RESET && ch->state != RM_STATE_PULSE) ||
            ch->seg == 0U || ch->seg >= RM_SEG_DONE) {
            continue;
        }
        const uint32_t d = rm_time_reached(now_us, ch->t_due) ? 0U : ch->t_due - now_us;
        if (d < best) {
            best = d;
        }
    }
    return best;
}
