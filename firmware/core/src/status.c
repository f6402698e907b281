/* remnant core: status marks (a dirty bit per channel), pop, channel status, summary. The
 * status policy (what marks a channel) is in core.h; the marks are set by channel.c and QUERY:
 * a stop and QUERY always, a completed iteration only under cfg.status_each_iteration (its
 * data is on the bus anyway: the drive and the measurement frames). */
#include <string.h>
#include "core_internal.h"

void rm_status_mark(rm_core_t *c, uint16_t i)
{
    c->dirty[i >> 5] |= (uint32_t)1U << (i & 31U);
    rm_ix_sync(c, i);
}

void rm_status_mark_iteration(rm_core_t *c, uint16_t i)
{
    if (c->cfg.status_each_iteration != 0U) {
        rm_status_mark(c, i);
    }
}

static void fill_status(const rm_core_t *c, uint16_t i, rm_channel_status_t *s)
{
    const rm_channel_t *ch = &c->ch[i];
    s->channel = i;
    s->state = ch->state;
    s->stop_reason = ch->stop_reason;
    s->law = ch->law;
    s->iteration = ch->ls.k;
    s->amplitude = ch->ls.a;
    s->error = ch->ls.e;
    s->target = ch->target;
}

int rm_core_channel_status(const rm_core_t *core, uint16_t channel, rm_channel_status_t *out)
{
    if (core == NULL || out == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    if (channel >= core->cfg.channels) {
        return -RM_ERR_BAD_CHANNEL;
    }
    fill_status(core, channel, out);
    return 0;
}

int rm_core_pop_status(rm_core_t *core, rm_channel_status_t *out, size_t cap)
{
    if (core == NULL || (out == NULL && cap > 0U)) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    const uint16_t nch = core->cfg.channels;
    const uint16_t base = core->rr_status;
    size_t n = 0;
    /* the marked channels from the cursor round robin; the cursor moves past the last one taken
     * when cap is reached, else (every mark taken) it stays */
    for (int pass = 0; pass < 2 && n < cap && core->ix_count[RM_IX_DIRTY] > 0U; pass++) {
        const uint16_t from = pass == 0 ? base : 0U;
        const uint16_t end = pass == 0 ? nch : base;
        for (uint16_t i = rm_ix_next(core, RM_IX_SET(RM_IX_DIRTY), from, end); i < end && n < cap;
             i = rm_ix_next(core, RM_IX_SET(RM_IX_DIRTY), (uint16_t)(i + 1U), end)) {
            core->dirty[i >> 5] &= ~((uint32_t)1U << (i & 31U));
            rm_ix_sync(core, i);
            fill_status(core, i, &out[n++]);
            if (n == cap) {
                core->rr_status = (uint16_t)((i + 1U) % nch);
            }
        }
    }
    return (int)n;
}

int rm_core_dirty_count(const rm_core_t *core)
{
    if (core == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    return (int)core->ix_count[RM_IX_DIRTY];
}

int rm_core_status_urgent(const rm_core_t *core)
{
    if (core == NULL) {
        return 0;
    }
    return core->ix_count[RM_IX_URGENT] > 0U ? 1 : 0;
}

int rm_core_summary(const rm_core_t *core, rm_node_summary_t *out)
{
    if (core == NULL || out == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    rm_node_summary_t s;
    memset(&s, 0, sizeof(s));
    s.channels = core->cfg.channels;
    s.idle = core->state_count[RM_STATE_IDLE];
    s.holding = core->state_count[RM_STATE_HOLD];
    s.faulted = core->state_count[RM_STATE_FAULT];
    s.active = (uint16_t)(s.channels - s.idle - s.holding - s.faulted);
    s.amps_in_use = core->amps_in_use;
    *out = s;
    return 0;
}
