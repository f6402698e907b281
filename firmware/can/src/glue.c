/* remnant CAN glue: set-up, clock, shutdown. */
#include <string.h>

#include "glue_internal.h"

int rm_can_glue_init(rm_can_glue_t *g, uint8_t node, uint16_t channels, uint32_t now_us)
{
    if (g == NULL || node > RM_CAN_MAX_NODE || channels == 0U || channels > RM_MAX_CHANNELS) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    memset(g, 0, sizeof *g);
    g->node = node;
    g->channels = channels;
    g->last_now = now_us;
    g->next_heartbeat = now_us; /* the first heartbeat goes out at once */
    rm_can_bases_init(g);
    return 0;
}

size_t rm_can_rx_ids(const rm_can_glue_t *g, uint32_t *ids, size_t cap)
{
    const uint32_t bases[RM_CAN_RX_IDS] = {RM_WIRE_NODE_COMMAND_BASE, RM_WIRE_SET_TARGETS_BASE,
                                           RM_WIRE_MEASUREMENTS_BASE, RM_WIRE_HEARTBEAT_BASE,
                                           RM_WIRE_SECURED_COMMAND_BASE, RM_WIRE_SECURED_TARGETS_BASE};
    size_t n = 0;
    if (g == NULL || ids == NULL) {
        return 0;
    }
    for (; n < RM_CAN_RX_IDS && n < cap; n++) {
        ids[n] = rm_can_to_wire(g, rm_can_id(bases[n], g->node));
    }
    return n;
}

void rm_can_clock(rm_can_glue_t *g, uint32_t now_us)
{
    const uint32_t dt = now_us - g->last_now;
    /* time never runs backwards: a "negative" step (callers out of order) is ignored */
    if ((int32_t)dt > 0) {
        g->uptime_us += dt;
        g->last_now = now_us;
    }
}

int rm_can_duplicate(const rm_can_glue_t *g)
{
    return g != NULL && g->dup_on && (uint32_t)(g->last_now - g->dup_seen) < RM_CAN_DUPLICATE_HOLD_US;
}

void rm_can_get_counters(const rm_can_glue_t *g, rm_can_counters_t *out)
{
    if (g != NULL && out != NULL) {
        *out = g->count;
    }
}

void rm_can_note_dropped(rm_can_glue_t *g, uint32_t n)
{
    if (g == NULL) {
        return;
    }
    g->count.dropped = (UINT32_MAX - g->count.dropped < n) ? UINT32_MAX : g->count.dropped + n;
}

void rm_can_note_rx_dropped(rm_can_glue_t *g, uint32_t n)
{
    if (g == NULL || n == 0U) {
        return;
    }
    rm_can_note_dropped(g, n);
    (void)rm_can_q_error(g, -RM_CAN_ERR_RX_OVERFLOW, RM_WIRE_CHANNEL_NONE, n);
}

int rm_can_shutdown(rm_can_glue_t *g, rm_core_t *core, uint32_t now_us)
{
    const rm_command_t cmd = {.opcode = RM_OP_ABORT, .channel_count = 0 /* all */};
    if (g == NULL || core == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    rm_can_clock(g, now_us);
    g->shutting_down = 1U;
    g->core_idle = 0;
    /* segments taken from the core but not sent would drive on (a whole pulse): drop them; the
     * abort ramps (core) and safety_ramps (v_last) take every channel from its last sent
     * voltage to 0 V */
    g->seg_len = 0;
    g->hold_drive.on = 0;
    g->hold_meas.on = 0;
    return rm_core_command(core, &cmd);
}

int rm_can_stopped(const rm_can_glue_t *g)
{
    if (g == NULL || !g->shutting_down || g->q_len != 0U || g->seg_len != 0U ||
        !g->core_idle) {
        return 0;
    }
    for (uint16_t c = 0; c < g->channels; c++) {
        if (g->v_last[c] != 0) {
            return 0;
        }
    }
    return 1;
}
