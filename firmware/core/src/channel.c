/* remnant core: the per-channel state machine (core.h): begin, targets, measurements, the
 * segments of an iteration, the law's update, stop and fault. */
#include "core_internal.h"
#include "hold.h"

void rm_ch_set_state(rm_core_t *c, uint16_t i, uint8_t state, uint8_t stop)
{
    rm_channel_t *ch = &c->ch[i];
    if (ch->state != state || ch->stop_reason != stop) {
        ch->state = state;
        ch->stop_reason = stop;
        if (rm_is_stop_state(state)) {
            rm_status_mark(c, i); /* status policy: stops are reported, intermediate states not */
        }
    }
    rm_ix_sync(c, i);
}

int rm_ch_begin(rm_core_t *c, uint16_t i)
{
    rm_channel_t *ch = &c->ch[i];
    int32_t a = 0;
    const int rc = rm_law_begin(&ch->ls, (rm_law_id_t)ch->law, &ch->lp, &ch->model, ch->target, &a);
    if (rc < 0) {
        return rc;
    }
    ch->seg = 0;
    ch->flags &= (uint8_t)~(RM_FL_STOP_REQ | RM_FL_RESTART);
    rm_ch_set_state(c, i, RM_STATE_RESET, RM_STOP_NONE);
    return 0;
}

/* begin, or FAULT if the law refuses (it cannot with validated targets and parameters). */
static void begin_or_fault(rm_core_t *c, uint16_t i)
{
    if (rm_ch_begin(c, i) < 0) {
        rm_ch_fault(c, i);
    }
}

void rm_ch_apply_target(rm_core_t *c, uint16_t i, int32_t target)
{
    rm_channel_t *ch = &c->ch[i];
    const int changed = ch->target != target;
    ch->target = target;
    if (!changed) {
        return;
    }
    if (ch->state == RM_STATE_HOLD && ch->stop_reason != RM_STOP_STOPPED) {
        begin_or_fault(c, i);
    } else if (ch->state == RM_STATE_RESET && ch->seg == 0U && (ch->flags & RM_FL_AMP) == 0U) {
        begin_or_fault(c, i); /* not driven yet: start over with the new target at once */
    } else if (rm_is_active(ch->state)) {
        ch->flags |= RM_FL_RESTART;
    }
}

int rm_core_set_targets(rm_core_t *core, const rm_target_t *targets, size_t count)
{
    if (core == NULL || (targets == NULL && count > 0U)) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    for (size_t k = 0; k < count; k++) {
        if (targets[k].channel >= core->cfg.channels) {
            return -RM_ERR_BAD_CHANNEL;
        }
        if (!rm_target_ok(targets[k].target)) {
            return -RM_ERR_INVALID_ARGUMENT;
        }
    }
    for (size_t k = 0; k < count; k++) {
        rm_ch_apply_target(core, targets[k].channel, targets[k].target);
    }
    return 0;
}

void rm_ch_fault(rm_core_t *c, uint16_t i)
{
    rm_channel_t *ch = &c->ch[i];
    ch->flags &= (uint8_t)~(RM_FL_STOP_REQ | RM_FL_RESTART);
    if (ch->v_now != 0) {
        ch->flags |= RM_FL_RAMP0;
    }
    rm_ch_set_state(c, i, RM_STATE_FAULT, RM_STOP_FAULT);
}

int rm_core_on_measurement(rm_core_t *core, uint32_t now_us, uint16_t channel, int32_t y)
{
    (void)now_us;
    if (core == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    if (channel >= core->cfg.channels) {
        return -RM_ERR_BAD_CHANNEL;
    }
    rm_channel_t *ch = &core->ch[channel];
    if (y == RM_SENSOR_LOST) {
        rm_ch_fault(core, channel);
        return 0;
    }
    if (y < RM_Y_WIRE_MIN || y > RM_Y_WIRE_MAX) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    if (ch->state == RM_STATE_AWAIT_MEASUREMENT) {
        ch->y_meas = y;
        rm_ch_set_state(core, channel, RM_STATE_UPDATE, RM_STOP_NONE);
        return 0;
    }
    if (ch->state == RM_STATE_HOLD) {
        rm_ch_hold_reading(core, channel, y); /* src/hold.c */
        return 0;
    }
    return -RM_ERR_STATE;
}

void rm_ch_next_segment(rm_core_t *c, uint16_t i, uint32_t now, rm_segment_t *out)
{
    rm_channel_t *ch = &c->ch[i];
    const uint8_t seg = ch->seg++; /* before the state change: its rm_ix_sync sees both */
    switch (seg) {
    case 0:
        rm_sched_emit(c, i, now, ch->ls.reset_sign < 0 ? -c->a_max : c->a_max, 0, out);
        rm_ix_sync(c, i);
        break;
    case 1: rm_sched_emit(c, i, now, 0, 0, out); break; /* nothing indexed changes from seg 1 on */
    case 2:
        rm_sched_emit(c, i, now, ch->ls.a, 0, out);
        rm_ch_set_state(c, i, RM_STATE_PULSE, RM_STOP_NONE);
        break;
    default:
        rm_sched_emit(c, i, now, 0, 1, out);
        rm_ch_set_state(c, i, RM_STATE_AWAIT_MEASUREMENT, RM_STOP_NONE);
        break;
    }
}

void rm_ch_run_update(rm_core_t *c, uint16_t i)
{
    rm_channel_t *ch = &c->ch[i];
    if (ch->flags & RM_FL_STOP_REQ) {
        ch->ls.e = rm_sub_sat(ch->y_meas, ch->target);
        ch->flags &= (uint8_t)~(RM_FL_STOP_REQ | RM_FL_RESTART);
        rm_ch_set_state(c, i, RM_STATE_HOLD, RM_STOP_STOPPED);
        return;
    }
    if (ch->flags & RM_FL_RESTART) {
        ch->ls.e = rm_sub_sat(ch->y_meas, ch->target);
        begin_or_fault(c, i);
        rm_status_mark(c, i); /* the iteration completed (the law restarts with the new target) */
        return;
    }
    rm_law_step_t st;
    if (rm_law_update(&ch->ls, &ch->lp, &ch->model, ch->y_meas, &st) < 0) {
        rm_ch_fault(c, i);
        return;
    }
    rm_status_mark(c, i);
    if (st.stop_reason == RM_STOP_NONE) {
        ch->seg = 0;
        rm_ch_set_state(c, i, RM_STATE_RESET, RM_STOP_NONE);
    } else if (st.stop_reason == RM_STOP_FAULT) {
        rm_ch_fault(c, i);
    } else {
        rm_ch_set_state(c, i, RM_STATE_HOLD, st.stop_reason);
    }
}
