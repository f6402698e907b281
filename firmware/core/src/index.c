/* remnant core: the running indexes (core_internal.h). Each channel records which indexes it is
 * counted in (ch->ix) and under which state (ch->ix_state); rm_ix_sync compares that with what
 * the channel is now and updates bitmaps and counts by the difference, so a call costs O(1) and
 * the tick, the status pops and the summary visit only the channels concerned. */
#include "core_internal.h"

/* The indexes channel i belongs in now. */
static uint8_t membership(const rm_core_t *c, uint16_t i)
{
    const rm_channel_t *ch = &c->ch[i];
    const int amp = (ch->flags & RM_FL_AMP) != 0U;
    const int dirty = (c->dirty[i >> 5] & ((uint32_t)1U << (i & 31U))) != 0U;
    uint8_t m = 0;
    if (ch->state == RM_STATE_UPDATE) {
        m |= 1U << RM_IX_UPDATE;
        if (dirty) {
            m |= 1U << RM_IX_URGENT;
        }
    }
    if (amp) {
        m |= 1U << RM_IX_AMP;
    }
    if (ch->state == RM_STATE_AWAIT_MEASUREMENT && !amp) {
        m |= 1U << RM_IX_AWAIT;
    }
    if (ch->state == RM_STATE_RESET && ch->seg == 0U && (ch->flags & (RM_FL_AMP | RM_FL_RAMP0)) == 0U) {
        m |= 1U << RM_IX_WAIT;
    }
    if (ch->flags & RM_FL_RAMP0) {
        m |= 1U << RM_IX_RAMP0;
    }
    if (dirty) {
        m |= 1U << RM_IX_DIRTY;
    }
    return m;
}

void rm_ix_sync(rm_core_t *c, uint16_t i)
{
    rm_channel_t *ch = &c->ch[i];
    const uint8_t now = membership(c, i);
    const uint8_t was = ch->ix;
    if (now == was && ch->ix_state == ch->state) {
        return; /* the common case: nothing the indexes count changed */
    }
    const uint16_t w = (uint16_t)(i >> 5);
    const uint32_t bit = (uint32_t)1U << (i & 31U);
    const uint32_t wbit = (uint32_t)1U << w;
    /* entered: count up, set the bit and its word's summary bit (no test needed) */
    for (uint8_t x = (uint8_t)(now & ~was); x != 0U; x = (uint8_t)(x & (x - 1U))) {
        const unsigned k = rm_ctz32(x);
        c->ix_count[k]++;
        if (k < RM_IX_BITMAPS) {
            c->ix_bm[k][w] |= bit;
            c->ix_sum[k] |= wbit;
        } else if (k == RM_IX_DIRTY) {
            c->ix_sum[k] |= wbit; /* the bit itself: set by the caller */
        }
    }
    /* left: count down, clear the bit; the summary bit only when its word emptied */
    for (uint8_t x = (uint8_t)(was & ~now); x != 0U; x = (uint8_t)(x & (x - 1U))) {
        const unsigned k = rm_ctz32(x);
        c->ix_count[k]--;
        if (k < RM_IX_BITMAPS) {
            const uint32_t left = c->ix_bm[k][w] & ~bit;
            c->ix_bm[k][w] = left;
            if (left == 0U) {
                c->ix_sum[k] &= ~wbit;
            }
        } else if (k == RM_IX_DIRTY && c->dirty[w] == 0U) {
            c->ix_sum[k] &= ~wbit; /* the bit itself: cleared by the caller */
        }
    }
    if ((now & ~was) & (1U << RM_IX_AWAIT)) {
        /* the earliest time any waiting channel can time out (a lower bound once it leaves) */
        const uint32_t t = ch->t_due + c->cfg.timeout_us + 1U;
        if (c->ix_count[RM_IX_AWAIT] == 1U || (int32_t)(t - c->ix_timeout_at) < 0) {
            c->ix_timeout_at = t;
        }
    }
    ch->ix = now;
    if (ch->ix_state != ch->state) {
        c->state_count[ch->ix_state]--;
        c->state_count[ch->state]++;
        ch->ix_state = ch->state;
    }
}

void rm_ix_init(rm_core_t *c)
{
    for (uint16_t i = 0; i < c->cfg.channels; i++) {
        c->ch[i].ix = 0;
        c->ch[i].ix_state = RM_STATE_IDLE;
    }
    c->state_count[RM_STATE_IDLE] = c->cfg.channels;
    c->ix_timeout_us = c->cfg.timeout_us;
}
