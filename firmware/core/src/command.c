/* remnant core: NodeCommand dispatch (rm_core_command). SET_PARAM is param.c's; the per-channel
 * effects are channel.c's. */
#include "core_internal.h"

int rm_cmd_range(const rm_core_t *c, const rm_command_t *cmd, uint16_t *first, uint16_t *end)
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

int rm_core_verify(rm_core_t *core, uint16_t first, uint16_t count)
{
    if (core == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    const rm_command_t cmd = {.opcode = RM_OP_VERIFY, .channel_first = first, .channel_count = count};
    uint16_t i = 0, end = 0;
    const int rc = rm_cmd_range(core, &cmd, &i, &end);
    if (rc < 0) {
        return rc;
    }
    int n = 0;
    for (; i < end; i++) {
        rm_channel_t *ch = &core->ch[i];
        /* at rest at 0 V with nothing else due: the reading moves nothing */
        if (rm_is_stop_state(ch->state) && ch->v_now == 0 && (ch->flags & RM_FL_RAMP0) == 0U) {
            ch->flags |= RM_FL_VERIFY | RM_FL_RAMP0;
            rm_ix_sync(core, i);
            n++;
        }
    }
    return n;
}

int rm_core_restore(rm_core_t *core, uint16_t channel)
{
    if (core == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    if (channel >= core->cfg.channels) {
        return -RM_ERR_BAD_CHANNEL;
    }
    rm_channel_t *ch = &core->ch[channel];
    if (ch->state != RM_STATE_IDLE || rm_core_verify(core, channel, 1) != 1) {
        return -RM_ERR_STATE;
    }
    ch->flags |= RM_FL_RESTORED;
    return 0;
}

/* START: every channel of the range IDLE or HOLD begins; refused (nothing starts) when one is in
 * FAULT, so an operator never reads "accepted" for channels that did not start. */
static int start(rm_core_t *core, uint16_t first, uint16_t end, uint16_t *affected)
{
    uint16_t faulted = 0, started = 0;
    for (uint16_t i = first; i < end; i++) {
        faulted = (uint16_t)(faulted + (core->ch[i].state == RM_STATE_FAULT ? 1U : 0U));
    }
    if (faulted > 0U) {
        *affected = faulted;
        return -RM_ERR_CHANNELS_FAULTED;
    }
    if (core->cfg.drive_mode == RM_DRIVE_MIRROR) {
        return rm_mirror_start(core, first, end, affected); /* one synchronised group (mirror.c) */
    }
    for (uint16_t i = first; i < end; i++) {
        const uint8_t st = core->ch[i].state;
        if (st == RM_STATE_IDLE || st == RM_STATE_HOLD) {
            const int rc = rm_ch_begin(core, i);
            if (rc < 0) { /* cannot: targets and parameters are validated on entry */
                rm_ch_fault(core, i, rc);
            } else {
                started++;
            }
        }
    }
    *affected = started;
    return 0;
}

static int dispatch(rm_core_t *core, const rm_command_t *cmd, uint16_t *affected);

int rm_core_command(rm_core_t *core, const rm_command_t *cmd)
{
    if (core == NULL || cmd == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    uint16_t affected = 0;
    const int rc = dispatch(core, cmd, &affected);
    if (rc == 0 || rc == -RM_ERR_CHANNELS_FAULTED) { /* a rejected command changes nothing */
        core->cmd_affected = affected;
    }
    return rc;
}

static int dispatch(rm_core_t *core, const rm_command_t *cmd, uint16_t *affected)
{
    if (cmd->opcode == RM_OP_SET_PARAM) {
        return rm_param_set(core, cmd); /* node parameters ignore the range */
    }
    uint16_t first = 0, end = 0;
    switch (cmd->opcode) {
    case RM_OP_START:
    case RM_OP_STOP:
    case RM_OP_ABORT:
    case RM_OP_QUERY:
    case RM_OP_SELECT_LAW:
    case RM_OP_SET_TARGET_ALL:
    case RM_OP_VERIFY:
    case RM_OP_CLEAR_FAULT: break;
    default: return -RM_ERR_BAD_OPCODE; /* GET_PARAM too: it has a value to answer, rm_core_get_param */
    }
    const int rc = rm_cmd_range(core, cmd, &first, &end);
    if (rc < 0) {
        return rc;
    }
    *affected = (uint16_t)(end - first);
    switch (cmd->opcode) {
    case RM_OP_START: return start(core, first, end, affected);
    case RM_OP_VERIFY: {
        const int n = rm_core_verify(core, cmd->channel_first, cmd->channel_count);
        *affected = n > 0 ? (uint16_t)n : 0U;
        return n < 0 ? n : 0;
    }
    case RM_OP_STOP:
        for (uint16_t i = first; i < end; i++) {
            rm_channel_t *ch = &core->ch[i];
            if (ch->state == RM_STATE_RESET && (ch->flags & RM_FL_AMP) == 0U) {
                rm_ch_set_state(core, i, RM_STATE_HOLD, RM_STOP_STOPPED);
            } else if (rm_is_active(ch->state)) {
                ch->flags |= RM_FL_STOP_REQ;
            }
        }
        return 0;
    case RM_OP_ABORT:
        for (uint16_t i = first; i < end; i++) {
            rm_channel_t *ch = &core->ch[i];
            if (rm_is_active(ch->state)) {
                rm_ch_set_state(core, i, RM_STATE_IDLE, RM_STOP_STOPPED);
            }
            ch->flags &= (uint8_t)~(RM_FL_STOP_REQ | RM_FL_RESTART);
            if (ch->v_now != 0) {
                ch->flags |= RM_FL_RAMP0;
            }
            rm_ix_sync(core, i);
        }
        return 0;
    case RM_OP_QUERY:
        for (uint16_t i = first; i < end; i++) {
            rm_status_mark(core, i);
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
    case RM_OP_SET_TARGET_ALL:
        if (!rm_target_ok(cmd->value)) {
            return -RM_ERR_INVALID_ARGUMENT;
        }
        for (uint16_t i = first; i < end; i++) {
            rm_ch_apply_target(core, i, cmd->value);
        }
        return 0;
    default: /* RM_OP_CLEAR_FAULT */
        for (uint16_t i = first; i < end; i++) {
            if (core->ch[i].state == RM_STATE_FAULT) {
                core->ch[i].fault_cause = 0;
                rm_ch_set_state(core, i, RM_STATE_IDLE, RM_STOP_NONE);
            }
        }
        return 0;
    }
}
