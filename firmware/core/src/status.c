/* remnant core: status marks (a dirty bit per channel), pop, channel status, summary. The
 * status policy (what marks a channel) is in core.h; the marks are set by channel.c and QUERY. */
#include <string.h>
#include "core_internal.h"

void rm_status_mark(rm_core_t *c, uint16_t i) { c->dirty[i >> 5] |= (uint32_t)1U << (i & 31U); }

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
    size_t n = 0;
    uint16_t k = 0;
    for (; k < nch && n < cap; k++) {
        uint16_t i = (uint16_t)(core->rr_status + k);
        if (i >= nch) {
            i = (uint16_t)(i - nch);
        }
        const uint32_t bit = (uint32_t)1U << (i & 31U);
        if (core->dirty[i >> 5] & bit) {
            core->dirty[i >> 5] &= ~bit;
            fill_status(core, i, &out[n++]);
        }
    }
    core->rr_status = (uint16_t)((core->rr_status + k) % nch);
    return (int)n;
}

int rm_core_dirty_count(const rm_core_t *core)
{
    if (core == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    int n = 0;
    for (size_t w = 0; w < sizeof core->dirty / sizeof core->dirty[0]; w++) {
        uint32_t x = core->dirty[w]; /* bits of channels >= channels are never set */
        while (x != 0U) {
            x &= x - 1U;
            n++;
        }
    }
    return n;
}

int rm_core_status_urgent(const rm_core_t *core)
{
    if (core == NULL) {
        return 0;
    }
    for (size_t w = 0; w < sizeof core->dirty / sizeof core->dirty[0]; w++) {
        uint32_t x = core->dirty[w];
        while (x != 0U) {
            const uint32_t low = x & (~x + 1U);
            unsigned b = 0;
            while ((low >> b) != 1U) {
                b++;
            }
            if (core->ch[w * 32U + b].state == RM_STATE_UPDATE) {
                return 1;
            }
            x &= x - 1U;
        }
    }
    return 0;
}

int rm_core_summary(const rm_core_t *core, rm_node_summary_t *out)
{
    if (core == NULL || out == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    rm_node_summary_t s;
    memset(&s, 0, sizeof(s));
    s.channels = core->cfg.channels;
    for (uint16_t i = 0; i < core->cfg.channels; i++) {
        const uint8_t st = core->ch[i].state;
        if (st == RM_STATE_HOLD) {
            s.holding++;
        } else if (st == RM_STATE_FAULT) {
            s.faulted++;
        } else if (st == RM_STATE_IDLE) {
            s.idle++;
        } else {
            s.active++;
        }
    }
    s.amps_in_use = core->amps_in_use;
    *out = s;
    return 0;
}
