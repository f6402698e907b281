/* remnant core: channel state machines, amplifier scheduler, commands. See core.h. */
#include <string.h>
#include "remnant/core.h"

#define FL_AMP 0x01U      /* holds an amplifier */
#define FL_STOP_REQ 0x02U /* STOP: hold after the pulse in progress */
#define FL_RAMP0 0x04U    /* a ramp to 0 V must be emitted now (abort / fault) */
#define FL_RESTART 0x08U  /* target changed while active: restart the law at UPDATE */

#define SEG_DONE 4U /* all four segments of an iteration emitted */

static int time_reached(uint32_t now, uint32_t t) { return (int32_t)(now - t) >= 0; }

static void mark(rm_core_t *c, uint16_t ch) { c->dirty[ch >> 5] |= (uint32_t)1U << (ch & 31U); }

static int is_stop_state(uint8_t state)
{
    return state == RM_STATE_IDLE || state == RM_STATE_HOLD || state == RM_STATE_FAULT;
}

/* Status policy: a channel's status is reported (dirty) when it stops (enters IDLE / HOLD /
 * FAULT, or its stop reason changes there), when an iteration completes (run_update, a
 * measurement in HOLD) and on QUERY; the intermediate states RESET / PULSE / AWAIT_MEASUREMENT
 * / UPDATE are not reported by themselves. */
static void set_state(rm_core_t *c, uint16_t i, uint8_t state, uint8_t stop)
{
    rm_channel_t *ch = &c->ch[i];
    if (ch->state != state || ch->stop_reason != stop) {
        ch->state = state;
        ch->stop_reason = stop;
        if (is_stop_state(state)) {
            mark(c, i);
        }
    }
}

void rm_core_config_default(rm_core_config_t *cfg)
{
    if (cfg == NULL) {
        return;
    }
    cfg->table = NULL;
    cfg->channels = RM_MAX_CHANNELS;
    cfg->n_amp = 8;
    cfg->slew = 100;
    cfg->timeout_us = 1000000U;
    cfg->settle_us = 0U;
}

int rm_core_init(rm_core_t *core, const rm_core_config_t *cfg)
{
    if (core == NULL || cfg == NULL || cfg->table == NULL || cfg->table->everett == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    if (cfg->channels == 0U || cfg->channels > RM_MAX_CHANNELS || cfg->n_amp == 0U || cfg->n_amp > cfg->channels ||
        cfg->slew == 0U || cfg->timeout_us == 0U || cfg->timeout_us > 0x7FFFFFFFU || cfg->settle_us > 0x7FFFFFFFU) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    if (cfg->table->a_max < RM_VOLT_ONE || cfg->table->a_max > RM_A_MAX_WIRE ||
        cfg->table->levels != RM_MODEL_LEVELS) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    memset(core, 0, sizeof(*core));
    core->cfg = *cfg;
    core->a_max = cfg->table->a_max;
    for (uint16_t i = 0; i < cfg->channels; i++) {
        rm_channel_t *ch = &core->ch[i];
        int rc = rm_model_init(&ch->model, cfg->table, RM_GAIN_ONE, 0);
        if (rc < 0) {
            return rc;
        }
        rm_law_params_default(&ch->lp);
        if (ch->lp.a0 > core->a_max) {
            ch->lp.a0 = core->a_max;
        }
        if (ch->lp.a1 > core->a_max) {
            ch->lp.a1 = core->a_max;
        }
        ch->law = RM_LAW_SAFE_SECANT;
        ch->ls.law = RM_LAW_SAFE_SECANT;
        ch->ls.reset_sign = -1;
        ch->state = RM_STATE_IDLE;
        ch->stop_reason = RM_STOP_NONE;
    }
    return 0;
}

int rm_core_set_channel_model(rm_core_t *core, uint16_t channel, const rm_table_t *table, int32_t gain,
                              int32_t offset)
{
    if (core == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    if (channel >= core->cfg.channels) {
        return -RM_ERR_BAD_CHANNEL;
    }
    rm_channel_t *ch = &core->ch[channel];
    const rm_table_t *t = table != NULL ? table : ch->model.table;
    if (t->everett == NULL || t->a_max != core->a_max || t->levels != RM_MODEL_LEVELS || gain <= 0 ||
        offset < RM_Y_WIRE_MIN || offset > RM_Y_WIRE_MAX) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    if (ch->state != RM_STATE_IDLE && ch->state != RM_STATE_HOLD && ch->state != RM_STATE_FAULT) {
        return -RM_ERR_STATE;
    }
    rm_model_t m = ch->model;
    const int rc = rm_model_init(&m, t, gain, offset);
    if (rc < 0) {
        return rc;
    }
    /* keep the interface: replay the stored points on the new table */
    for (unsigned k = 0; k < ch->model.n; k++) {
        (void)rm_model_apply(&m, ch->model.pts[k]);
    }
    ch->model = m;
    return 0;
}

/* Start (or restart) the law of channel i with its target: state RESET, waiting for an amplifier. */
static int begin(rm_core_t *c, uint16_t i)
{
    rm_channel_t *ch = &c->ch[i];
    int32_t a = 0;
    const int rc = rm_law_begin(&ch->ls, (rm_law_id_t)ch->law, &ch->lp, &ch->model, ch->target, &a);
    if (rc < 0) {
        return rc;
    }
    ch->seg = 0;
    ch->flags &= (uint8_t)~(FL_STOP_REQ | FL_RESTART);
    set_state(c, i, RM_STATE_RESET, RM_STOP_NONE);
    return 0;
}

static int range(const rm_core_t *c, const rm_command_t *cmd, uint16_t *first, uint16_t *end)
{
    if (cmd->channel_first >= c->cfg.channels) {
        return -RM_ERR_BAD_CHANNEL;
    }
    if (cmd->channel_count == 0U) {
        *first = 0;
        *end = c->cfg.channels;
        return 0;
    }
    if ((uint32_t)cmd->channel_first + cmd->channel_count > c->cfg.channels) {
        return -RM_ERR_BAD_CHANNEL;
    }
    *first = cmd->channel_first;
    *end = (uint16_t)(cmd->channel_first + cmd->channel_count);
    return 0;
}

static int is_active(uint8_t st)
{
    return st == RM_STATE_RESET || st == RM_STATE_PULSE || st == RM_STATE_AWAIT_MEASUREMENT || st == RM_STATE_UPDATE;
}

/* Apply a validated target to channel i (see rm_core_set_targets). */
static void apply_target(rm_core_t *c, uint16_t i, int32_t target)
{
    rm_channel_t *ch = &c->ch[i];
    const int changed = ch->target != target;
    ch->target = target;
    if (!changed) {
        return;
    }
    if (ch->state == RM_STATE_HOLD && ch->stop_reason != RM_STOP_STOPPED) {
        (void)begin(c, i);
    } else if (ch->state == RM_STATE_RESET && ch->seg == 0U && (ch->flags & FL_AMP) == 0U) {
        (void)begin(c, i); /* not driven yet: start over with the new target at once */
    } else if (is_active(ch->state)) {
        ch->flags |= FL_RESTART;
    }
}

static int target_ok(int32_t t) { return t > RM_Y_WIRE_MIN && t <= RM_Y_WIRE_MAX; }

/* Validate a SET_PARAM value for one channel's params; writes the new params to *np. */
static int param_apply(const rm_core_t *c, const rm_channel_t *ch, uint8_t id, int32_t v, rm_law_params_t *np,
                       int32_t *gain, int32_t *offset)
{
    *np = ch->lp;
    switch (id) {
    case RM_PARAM_TOL: np->tol = v; break;
    case RM_PARAM_REENGAGE: np->reengage = v; break;
    case RM_PARAM_NOISE_FLOOR: np->noise_floor = v; break;
    case RM_PARAM_LAMBDA: np->lambda = v; break;
    case RM_PARAM_A0: np->a0 = v; break;
    case RM_PARAM_A1: np->a1 = v; break;
    case RM_PARAM_MAX_ITER:
        if (v < 1 || v > 255) {
            return -RM_ERR_BAD_PARAM;
        }
        np->max_iter = (uint8_t)v;
        break;
    case RM_PARAM_FALLBACK:
        if (v < 0 || v > (int32_t)RM_FALLBACK_BISECT) {
            return -RM_ERR_BAD_PARAM;
        }
        np->fallback = (uint8_t)v;
        break;
    case RM_PARAM_GAIN:
        if (v <= 0 || (((int64_t)ch->model.table->gain * v) >> RM_GAIN_FRAC_BITS) <= 0 ||
            (((int64_t)ch->model.table->gain * v) >> RM_GAIN_FRAC_BITS) > INT32_MAX) {
            return -RM_ERR_BAD_PARAM;
        }
        *gain = v;
        return 0;
    case RM_PARAM_OFFSET:
        if (v < RM_Y_WIRE_MIN || v > RM_Y_WIRE_MAX) {
            return -RM_ERR_BAD_PARAM;
        }
        *offset = v;
        return 0;
    default: return -RM_ERR_BAD_PARAM;
    }
    return rm_law_params_check(np, c->a_max) < 0 ? -RM_ERR_BAD_PARAM : 0;
}

static int node_param(rm_core_t *c, uint8_t id, int32_t v, int dry)
{
    switch (id) {
    case RM_PARAM_SLEW:
        if (v < 1 || v > 65535) {
            return -RM_ERR_BAD_PARAM;
        }
        if (!dry) {
            c->cfg.slew = (uint16_t)v;
        }
        return 0;
    case RM_PARAM_TIMEOUT_US:
        if (v < 1) {
            return -RM_ERR_BAD_PARAM;
        }
        if (!dry) {
            c->cfg.timeout_us = (uint32_t)v;
        }
        return 0;
    case RM_PARAM_N_AMP:
        if (v < 1 || v > (int32_t)c->cfg.channels) {
            return -RM_ERR_BAD_PARAM;
        }
        if (!dry) {
            c->cfg.n_amp = (uint16_t)v;
        }
        return 0;
    case RM_PARAM_SETTLE_US:
        if (v < 0) {
            return -RM_ERR_BAD_PARAM;
        }
        if (!dry) {
            c->cfg.settle_us = (uint32_t)v;
        }
        return 0;
    default: return 1; /* not a node parameter */
    }
}

int rm_core_command(rm_core_t *core, const rm_command_t *cmd)
{
    if (core == NULL || cmd == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    if (cmd->opcode < RM_OP_START || cmd->opcode > RM_OP_CLEAR_FAULT) {
        return -RM_ERR_BAD_OPCODE;
    }
    uint16_t first = 0, end = 0;
    /* node parameters ignore the range */
    if (cmd->opcode == RM_OP_SET_PARAM) {
        const int rc = node_param(core, cmd->param_id, cmd->value, 1);
        if (rc <= 0) {
            return rc < 0 ? rc : node_param(core, cmd->param_id, cmd->value, 0);
        }
    }
    int rc = range(core, cmd, &first, &end);
    if (rc < 0) {
        return rc;
    }
    switch (cmd->opcode) {
    case RM_OP_START:
        /* validate: begin can only fail on an invalid target/params, which are checked on entry */
        for (uint16_t i = first; i < end; i++) {
            rm_channel_t *ch = &core->ch[i];
            if (ch->state == RM_STATE_IDLE || ch->state == RM_STATE_HOLD) {
                (void)begin(core, i);
            }
        }
        return 0;
    case RM_OP_STOP:
        for (uint16_t i = first; i < end; i++) {
            rm_channel_t *ch = &core->ch[i];
            if (ch->state == RM_STATE_RESET && (ch->flags & FL_AMP) == 0U) {
                set_state(core, i, RM_STATE_HOLD, RM_STOP_STOPPED);
            } else if (is_active(ch->state)) {
                ch->flags |= FL_STOP_REQ;
            }
        }
        return 0;
    case RM_OP_ABORT:
        for (uint16_t i = first; i < end; i++) {
            rm_channel_t *ch = &core->ch[i];
            if (is_active(ch->state)) {
                set_state(core, i, RM_STATE_IDLE, RM_STOP_STOPPED);
            }
            ch->flags &= (uint8_t)~(FL_STOP_REQ | FL_RESTART);
            if (ch->v_now != 0) {
                ch->flags |= FL_RAMP0;
            }
        }
        return 0;
    case RM_OP_QUERY:
        for (uint16_t i = first; i < end; i++) {
            mark(core, i);
        }
        return 0;
    case RM_OP_SELECT_LAW:
        if (cmd->law >= RM_LAW_COUNT) {
            return -RM_ERR_BAD_LAW;
        }
        for (uint16_t i = first; i < end; i++) {
            core->ch[i].law = cmd->law; /* reported with the next status (or QUERY) */
        }
        return 0;
    case RM_OP_SET_PARAM: {
        rm_law_params_t np;
        for (uint16_t i = first; i < end; i++) { /* validate everything first */
            int32_t g = 0, o = 0;
            rc = param_apply(core, &core->ch[i], cmd->param_id, cmd->value, &np, &g, &o);
            if (rc < 0) {
                return rc;
            }
        }
        for (uint16_t i = first; i < end; i++) {
            rm_channel_t *ch = &core->ch[i];
            int32_t g = -1, o = INT32_MIN;
            (void)param_apply(core, ch, cmd->param_id, cmd->value, &np, &g, &o);
            if (cmd->param_id == RM_PARAM_GAIN) {
                ch->model.gain = (int32_t)(((int64_t)ch->model.table->gain * g) >> RM_GAIN_FRAC_BITS);
            } else if (cmd->param_id == RM_PARAM_OFFSET) {
                ch->model.offset = rm_sat32((int64_t)ch->model.table->offset + o);
            } else {
                ch->lp = np;
            }
        }
        return 0;
    }
    case RM_OP_SET_TARGET_ALL:
        if (!target_ok(cmd->value)) {
            return -RM_ERR_INVALID_ARGUMENT;
        }
        for (uint16_t i = first; i < end; i++) {
            apply_target(core, i, cmd->value);
        }
        return 0;
    case RM_OP_CLEAR_FAULT:
        for (uint16_t i = first; i < end; i++) {
            if (core->ch[i].state == RM_STATE_FAULT) {
                set_state(core, i, RM_STATE_IDLE, RM_STOP_NONE);
            }
        }
        return 0;
    default: return -RM_ERR_BAD_OPCODE;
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
        if (!target_ok(targets[k].target)) {
            return -RM_ERR_INVALID_ARGUMENT;
        }
    }
    for (size_t k = 0; k < count; k++) {
        apply_target(core, targets[k].channel, targets[k].target);
    }
    return 0;
}

static void fault(rm_core_t *c, uint16_t i)
{
    rm_channel_t *ch = &c->ch[i];
    ch->flags &= (uint8_t)~(FL_STOP_REQ | FL_RESTART);
    if (ch->v_now != 0) {
        ch->flags |= FL_RAMP0;
    }
    set_state(c, i, RM_STATE_FAULT, RM_STOP_FAULT);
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
        fault(core, channel);
        return 0;
    }
    if (y < RM_Y_WIRE_MIN || y > RM_Y_WIRE_MAX) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    if (ch->state == RM_STATE_AWAIT_MEASUREMENT) {
        ch->y_meas = y;
        set_state(core, channel, RM_STATE_UPDATE, RM_STOP_NONE);
        return 0;
    }
    if (ch->state == RM_STATE_HOLD) {
        ch->y_meas = y;
        const int32_t e = rm_sub_sat(y, ch->target);
        const int32_t band = ch->lp.reengage > ch->lp.tol ? ch->lp.reengage : ch->lp.tol;
        ch->ls.e = e;
        mark(core, channel); /* a measurement completed: report the new error */
        if (ch->stop_reason == RM_STOP_CONVERGED && rm_abs32_sat(e) > band) {
            (void)begin(core, channel);
        }
        return 0;
    }
    return -RM_ERR_STATE;
}

static uint32_t seg_duration(const rm_core_t *c, int32_t from, int32_t to)
{
    const uint64_t dv = (uint64_t)(from > to ? (int64_t)from - to : (int64_t)to - from);
    const uint64_t den = (uint64_t)RM_VOLT_ONE * c->cfg.slew;
    return (uint32_t)((dv * 1000U + den - 1U) / den) + c->cfg.settle_us;
}

static void emit(rm_core_t *c, uint16_t i, uint32_t now, int32_t v, uint8_t measure, rm_segment_t *out)
{
    rm_channel_t *ch = &c->ch[i];
    v = rm_clamp32(v, -c->a_max, c->a_max); /* never outside +-A_max */
    out->channel = i;
    out->voltage = v;
    out->slew = c->cfg.slew;
    out->measure = measure;
    ch->t_due = now + seg_duration(c, ch->v_now, v);
    ch->v_now = v;
    (void)rm_model_apply(&ch->model, v);
}

/* The next segment of channel i's iteration. */
static void next_segment(rm_core_t *c, uint16_t i, uint32_t now, rm_segment_t *out)
{
    rm_channel_t *ch = &c->ch[i];
    switch (ch->seg) {
    case 0: emit(c, i, now, ch->ls.reset_sign < 0 ? -c->a_max : c->a_max, 0, out); break;
    case 1: emit(c, i, now, 0, 0, out); break;
    case 2:
        emit(c, i, now, ch->ls.a, 0, out);
        set_state(c, i, RM_STATE_PULSE, RM_STOP_NONE);
        break;
    default:
        emit(c, i, now, 0, 1, out);
        set_state(c, i, RM_STATE_AWAIT_MEASUREMENT, RM_STOP_NONE);
        break;
    }
    ch->seg++;
}

static void run_update(rm_core_t *c, uint16_t i)
{
    rm_channel_t *ch = &c->ch[i];
    if (ch->flags & FL_STOP_REQ) {
        ch->ls.e = rm_sub_sat(ch->y_meas, ch->target);
        ch->flags &= (uint8_t)~(FL_STOP_REQ | FL_RESTART);
        set_state(c, i, RM_STATE_HOLD, RM_STOP_STOPPED);
        return;
    }
    if (ch->flags & FL_RESTART) {
        ch->ls.e = rm_sub_sat(ch->y_meas, ch->target);
        if (begin(c, i) < 0) {
            fault(c, i);
        }
        mark(c, i); /* the iteration completed (the law restarts with the new target) */
        return;
    }
    rm_law_step_t st;
    if (rm_law_update(&ch->ls, &ch->lp, &ch->model, ch->y_meas, &st) < 0) {
        fault(c, i);
        return;
    }
    mark(c, i);
    if (st.stop_reason == RM_STOP_NONE) {
        ch->seg = 0;
        set_state(c, i, RM_STATE_RESET, RM_STOP_NONE);
    } else if (st.stop_reason == RM_STOP_FAULT) {
        fault(c, i);
    } else {
        set_state(c, i, RM_STATE_HOLD, st.stop_reason);
    }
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
        if (ch->flags & FL_RAMP0) {
            ch->flags &= (uint8_t)~FL_RAMP0;
            emit(core, i, now_us, 0, 0, &out[n++]);
            if (!is_active(ch->state)) {
                ch->seg = SEG_DONE; /* a channel restarted since (START after ABORT) keeps seg 0 */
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
            run_update(core, i);
        }
        if ((ch->flags & FL_AMP) && time_reached(now_us, ch->t_due)) {
            /* seg 0 is never continued: a new iteration competes for an amplifier again */
            const int driving = (ch->state == RM_STATE_RESET || ch->state == RM_STATE_PULSE) && ch->seg > 0U &&
                                ch->seg < SEG_DONE;
            if (driving && (ch->flags & FL_RAMP0) == 0U) {
                if (n < cap) {
                    next_segment(core, i, now_us, &out[n++]);
                } else if (!stalled) {
                    stalled = 1;
                    resume = i;
                }
            } else if ((ch->flags & FL_RAMP0) == 0U) {
                ch->flags &= (uint8_t)~FL_AMP; /* drive done: release the amplifier */
                core->amps_in_use--;
            }
        }
        if (ch->state == RM_STATE_AWAIT_MEASUREMENT && (ch->flags & FL_AMP) == 0U &&
            (uint32_t)(now_us - ch->t_due) > core->cfg.timeout_us && time_reached(now_us, ch->t_due)) {
            fault(core, i);
        }
    }
    core->rr_seg = stalled ? resume : (uint16_t)((core->rr_seg + 1U) % nch);
    /* 3. grant free amplifiers round robin to channels waiting in RESET */
    const uint16_t base = core->rr_amp;
    for (uint16_t k = 0; k < nch && core->amps_in_use < core->cfg.n_amp && n < cap; k++) {
        uint16_t i = (uint16_t)(base + k);
        if (i >= nch) {
            i = (uint16_t)(i - nch);
        }
        rm_channel_t *ch = &core->ch[i];
        if (ch->state == RM_STATE_RESET && ch->seg == 0U && (ch->flags & (FL_AMP | FL_RAMP0)) == 0U) {
            ch->flags |= FL_AMP;
            core->amps_in_use++;
            next_segment(core, i, now_us, &out[n++]);
            core->rr_amp = (uint16_t)((i + 1U) % nch);
        }
    }
    return (int)n;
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

uint32_t rm_core_next_due(const rm_core_t *core, uint32_t now_us)
{
    uint32_t best = UINT32_MAX;
    if (core == NULL) {
        return best;
    }
    for (uint16_t i = 0; i < core->cfg.channels; i++) {
        const rm_channel_t *ch = &core->ch[i];
        if ((ch->flags & FL_AMP) == 0U || (ch->state != RM_STATE_RESET && ch->state != RM_STATE_PULSE) ||
            ch->seg == 0U || ch->seg >= SEG_DONE) {
            continue;
        }
        const uint32_t d = time_reached(now_us, ch->t_due) ? 0U : ch->t_due - now_us;
        if (d < best) {
            best = d;
        }
    }
    return best;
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

uint16_t rm_core_slew(const rm_core_t *core) { return core != NULL ? core->cfg.slew : 0U; }

const rm_model_t *rm_core_channel_model(const rm_core_t *core, uint16_t channel)
{
    if (core == NULL || channel >= core->cfg.channels) {
        return NULL;
    }
    return &core->ch[channel].model;
}
