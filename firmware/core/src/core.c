/* remnant core: node setup (configuration, init, per-channel model). See core.h; the other
 * concerns are in command.c, param.c, channel.c, scheduler.c, status.c (core_internal.h). */
#include <string.h>
#include "core_internal.h"
#include "remnant_wire.h"

void rm_core_config_default(rm_core_config_t *cfg)
{
    if (cfg == NULL) {
        return;
    }
    cfg->table = NULL;
    cfg->channels = RM_MAX_CHANNELS;
    cfg->n_amp = RM_WIRE_PARAM_N_AMP_DEFAULT;
    cfg->slew = RM_WIRE_PARAM_SLEW_DEFAULT;
    cfg->timeout_us = RM_WIRE_PARAM_TIMEOUT_US_DEFAULT;
    cfg->settle_us = RM_WIRE_PARAM_SETTLE_US_DEFAULT;
    cfg->status_each_iteration = RM_WIRE_PARAM_STATUS_EACH_ITERATION_DEFAULT;
    cfg->stall_us = RM_WIRE_PARAM_STALL_US_DEFAULT;
    cfg->hold_needs_start = RM_WIRE_PARAM_HOLD_NEEDS_START_DEFAULT;
    cfg->drive_mode = RM_WIRE_PARAM_DRIVE_MODE_DEFAULT;
    cfg->layout_rows = RM_WIRE_PARAM_LAYOUT_ROWS_DEFAULT;
    cfg->layout_cols = RM_WIRE_PARAM_LAYOUT_COLS_DEFAULT;
    cfg->coupling = RM_WIRE_PARAM_COUPLING_DEFAULT;
}

int rm_core_init(rm_core_t *core, const rm_core_config_t *cfg)
{
    if (core == NULL || cfg == NULL || cfg->table == NULL || cfg->table->everett == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    if (cfg->channels == 0U || cfg->channels > RM_MAX_CHANNELS || rm_param_check_config(cfg) < 0) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    if (cfg->table->a_max < RM_VOLT_ONE || cfg->table->a_max > RM_A_MAX_LIMIT ||
        cfg->table->levels != RM_MODEL_LEVELS) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    memset(core, 0, sizeof(*core));
    core->cfg = *cfg;
    core->a_max = cfg->table->a_max;
    core->n_amp_hw = cfg->n_amp;
    for (uint16_t i = 0; i < cfg->channels; i++) {
        rm_channel_t *ch = &core->ch[i];
        int rc = rm_model_init(&ch->model, cfg->table, RM_GAIN_ONE, 0);
        if (rc < 0) {
            return rc;
        }
        ch->gain = RM_GAIN_ONE;
        ch->offset = 0;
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
    rm_ix_init(core);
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
    if (!rm_is_stop_state(ch->state)) {
        return -RM_ERR_STATE;
    }
    rm_model_t m = ch->model;
    const int rc = rm_model_init(&m, t, gain, offset);
    if (rc < 0) {
        return rc;
    }
    /* keep the interface: replay the stored points on the new table (same A_max) */
    for (unsigned k = 0; k < ch->model.n; k++) {
        if (rm_model_apply(&m, ch->model.pts[k]) < 0) {
            return -RM_ERR_INVALID_ARGUMENT;
        }
    }
    ch->model = m;
    ch->gain = gain;
    ch->offset = offset;
    return 0;
}

int rm_core_engaged(const rm_core_t *core, uint16_t channel)
{
    if (core == NULL || channel >= core->cfg.channels) {
        return 0;
    }
    const rm_channel_t *ch = &core->ch[channel];
    return rm_is_active(ch->state) || ch->state == RM_STATE_HOLD || (ch->flags & RM_FL_RESTORED) != 0U;
}

uint16_t rm_core_command_affected(const rm_core_t *core) { return core != NULL ? core->cmd_affected : 0U; }

const rm_fault_log_t *rm_core_faults(const rm_core_t *core) { return core != NULL ? &core->faults : NULL; }

uint16_t rm_core_slew(const rm_core_t *core) { return core != NULL ? core->cfg.slew : 0U; }

const rm_model_t *rm_core_channel_model(const rm_core_t *core, uint16_t channel)
{
    if (core == NULL || channel >= core->cfg.channels) {
        return NULL;
    }
    return &core->ch[channel].model;
}
