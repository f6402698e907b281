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
    ch->flags &= (uint8_t)~(RM_FL_STOP_REQ | RM_FL_RESTART | RM_FL_VERIFY | RM_FL_RESTORED);
    ch->fault_cause = 0;
    rm_ch_set_state(c, i, RM_STATE_RESET, RM_STOP_NONE);
    return 0;
}

/* begin, or FAULT if the law refuses (it cannot with validated targets and parameters). */
static void begin_or_fault(rm_core_t *c, uint16_t i)
{
    const int rc = rm_ch_begin(c, i);
    if (rc < 0) {
        rm_ch_fault(c, i, rc);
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
    if (ch->state == RM_STATE_HOLD && ch->stop_reason != RM_STOP_STOPPED && !c->cfg.hold_needs_start) {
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

void rm_ch_fault(rm_core_t *c, uint16_t i, int cause)
{
    rm_channel_t *ch = &c->ch[i];
    ch->flags &= (uint8_t)~(RM_FL_STOP_REQ | RM_FL_RESTART | RM_FL_VERIFY | RM_FL_RESTORED | RM_FL_MIRROR);
    if (ch->v_now != 0) {
        ch->flags |= RM_FL_RAMP0;
    }
    ch->fault_cause = (int16_t)(cause < INT16_MIN ? INT16_MIN : (cause > 0 ? -cause : cause));
    c->faults.count++;
    c->faults.last_cause = ch->fault_cause;
    c->faults.last_channel = i;
    rm_ch_set_state(c, i, RM_STATE_FAULT, RM_STOP_FAULT);
}

int rm_ch_stalled(const rm_core_t *c, uint32_t now)
{
    return c->state_count[RM_STATE_AWAIT_MEASUREMENT] > 0U && (uint32_t)(now - c->meas_clock) > c->cfg.stall_us;
}

void rm_ch_timeout(rm_core_t *c, uint16_t i, uint32_t now)
{
    if ((uint32_t)(now - c->meas_clock) < c->cfg.timeout_us) {
        rm_ch_fault(c, i, -RM_ERR_MEASUREMENT_TIMEOUT); /* others answered: this one was lost */
        return;
    }
    /* nothing answered for timeout_us: the plant or sensor is gone; nothing may pulse on */
    c->faults.stops++;
    rm_ch_fault(c, i, -RM_ERR_MEASUREMENT_TIMEOUT);
    for (uint16_t k = 0; k < c->cfg.channels; k++) {
        if (rm_is_active(c->ch[k].state)) {
            rm_ch_fault(c, k, -RM_ERR_MEASUREMENTS_STOPPED);
        }
    }
    c->faults.last_cause = -RM_ERR_MEASUREMENTS_STOPPED;
}

/* A verify's reading of a channel at rest: HOLD goes to the HOLD logic, others are reported. */
static void verify_reading(rm_core_t *core, uint16_t channel, int32_t y)
{
    rm_channel_t *ch = &core->ch[channel];
    const int restored = (ch->flags & RM_FL_RESTORED) != 0U;
    ch->flags &= (uint8_t)~(RM_FL_VERIFY | RM_FL_RESTORED);
    if (restored && ch->state == RM_STATE_IDLE) {
        /* the remnant outlives a restart: hold what is within tol, start the others afresh */
        ch->y_meas = y;
        ch->ls.e = rm_sub_sat(y, ch->target);
        int32_t a = 0;
        if (rm_abs32_sat(ch->ls.e) <= ch->lp.tol &&
            rm_law_begin(&ch->ls, (rm_law_id_t)ch->law, &ch->lp, &ch->model, ch->target, &a) == 0) {
            ch->ls.e = rm_sub_sat(y, ch->target); /* the law's state primed, holding this error */
            rm_ch_set_state(core, channel, RM_STATE_HOLD, RM_STOP_CONVERGED);
        } else {
            begin_or_fault(core, channel);
        }
        rm_status_mark(core, channel);
        return;
    }
    if (ch->state == RM_STATE_HOLD) {
        rm_ch_hold_reading(core, channel, y); /* src/hold.c */
        return;
    }
    ch->y_meas = y;
    ch->ls.e = rm_sub_sat(y, ch->target);
    rm_status_mark(core, channel);
}

int rm_core_on_measurement(rm_core_t *core, uint32_t now_us, uint16_t channel, int32_t y)
{
    if (core == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    if (channel >= core->cfg.channels) {
        return -RM_ERR_BAD_CHANNEL;
    }
    rm_channel_t *ch = &core->ch[channel];
    const int asked = ch->state == RM_STATE_AWAIT_MEASUREMENT ||
                      ((ch->flags & RM_FL_VERIFY) != 0U && rm_is_stop_state(ch->state));
    if (!asked) {
        return -RM_ERR_STATE; /* unsolicited: never acted on (the port counts it) */
    }
    if (y != RM_SENSOR_LOST && (y < RM_Y_WIRE_MIN || y > RM_Y_WIRE_MAX)) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    core->meas_clock = now_us; /* the sensor answers */
    if (y == RM_SENSOR_LOST) {
        rm_ch_fault(core, channel, -RM_ERR_SENSOR_LOST);
        return 0;
    }
    if (ch->state == RM_STATE_AWAIT_MEASUREMENT) {
        ch->y_meas = y;
        /* a MIRROR channel keeps the stop reason its law already gave (mirror.c) */
        rm_ch_set_state(core, channel, RM_STATE_UPDATE, (ch->flags & RM_FL_MIRROR) ? ch->stop_reason : RM_STOP_NONE);
        return 0;
    }
    verify_reading(core, channel, y);
    return 0;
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
        if (c->state_count[RM_STATE_AWAIT_MEASUREMENT] == 0U) {
            c->meas_clock = now; /* the first measurement due: a quiet spell before is no loss */
        }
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
        rm_status_mark_iteration(c, i); /* the law restarts with the new target */
        return;
    }
    rm_law_step_t st;
    const int rc = rm_law_update(&ch->ls, &ch->lp, &ch->model, ch->y_meas, &st);
    if (rc < 0) {
        rm_ch_fault(c, i, rc);
        return;
    }
    rm_status_mark_iteration(c, i);
    if (st.stop_reason == RM_STOP_NONE) {
        ch->seg = 0;
        rm_ch_set_state(c, i, RM_STATE_RESET, RM_STOP_NONE);
    } else if (st.stop_reason == RM_STOP_FAULT) {
        rm_ch_fault(c, i, -RM_ERR_LAW_FAULT);
    } else {
        rm_ch_set_state(c, i, RM_STATE_HOLD, st.stop_reason);
    }
}
