/* remnant CAN glue: received frames -> core calls -> CommandAck / NodeError. */
#include <string.h>

#include "glue_internal.h"

/* Validates a channel range (count 0 = every channel, first ignored); *first_out = the first
 * channel of the range. */
static int check_range(const rm_can_glue_t *g, uint16_t first, uint16_t count, uint32_t *n,
                       uint16_t *first_out)
{
    if (count == 0U) {
        *n = g->channels;
        *first_out = 0U;
        return 0;
    }
    if (first >= g->channels || (uint32_t)first + count > g->channels) {
        return -RM_ERR_BAD_CHANNEL;
    }
    *n = count;
    *first_out = first;
    return 0;
}

static int on_command(rm_can_glue_t *g, rm_core_t *core, const uint8_t *data, uint8_t len)
{
    struct remnant_can_node_command_t m;
    rm_command_t cmd;
    uint32_t n = 0;
    uint16_t first = 0;
    int r;

    if (len != REMNANT_CAN_NODE_COMMAND_LENGTH) {
        g->count.rx_malformed++;
        if (len >= 2U) { /* Opcode and Seq are readable: answer with a negative ack */
            (void)rm_can_q_ack(g, data[1], data[0], -RM_CAN_ERR_BAD_LENGTH, len);
        } else {
            (void)rm_can_q_error(g, -RM_CAN_ERR_BAD_LENGTH, RM_CAN_NO_CHANNEL,
                                 rm_can_id(REMNANT_CAN_NODE_COMMAND_FRAME_ID, g->node));
        }
        return -RM_CAN_ERR_BAD_LENGTH;
    }
    (void)remnant_can_node_command_unpack(&m, data, len);
    memset(&cmd, 0, sizeof cmd);
    cmd.opcode = m.opcode;
    cmd.seq = m.seq;
    cmd.channel_first = m.channel_first;
    cmd.channel_count = m.channel_count;
    cmd.law = m.law;
    cmd.param_id = m.param_id;
    cmd.value = m.value;

    if (cmd.opcode == 0U || cmd.opcode > RM_OP_CLEAR_FAULT) {
        r = -RM_ERR_BAD_OPCODE; /* 64 (SET_TARGETS) is reserved for CommandAck */
    } else {
        r = rm_core_command(core, &cmd);
        if (r == 0 && (cmd.opcode == RM_OP_SET_PARAM && cmd.param_id >= RM_PARAM_SLEW)) {
            n = 0; /* node-wide parameter */
        } else if (r == 0 && check_range(g, cmd.channel_first, cmd.channel_count, &n, &first) != 0) {
            n = 0;
        }
    }
    if (r != 0) {
        g->count.rx_malformed++;
        /* detail: the offending value where there is one */
        uint32_t detail = 0;
        if (r == -RM_ERR_BAD_CHANNEL) {
            detail = cmd.channel_first;
        } else if (r == -RM_ERR_BAD_OPCODE) {
            detail = cmd.opcode;
        } else if (r == -RM_ERR_BAD_LAW) {
            detail = cmd.law;
        } else if (r == -RM_ERR_BAD_PARAM) {
            detail = cmd.param_id;
        }
        (void)rm_can_q_ack(g, cmd.seq, cmd.opcode, r, detail);
        return r;
    }
    (void)rm_can_q_ack(g, cmd.seq, cmd.opcode, 0, n);
    return 0;
}

static void unpack_targets(const struct remnant_can_set_targets_t *m, rm_target_t *t)
{
    /* the generated struct has numbered fields: list them once here */
#define RM_TGT(k) t[k].channel = m->tgt##k##_channel; t[k].target = m->tgt##k##_target
    RM_TGT(0); RM_TGT(1); RM_TGT(2); RM_TGT(3); RM_TGT(4);
    RM_TGT(5); RM_TGT(6); RM_TGT(7); RM_TGT(8); RM_TGT(9);
    RM_TGT(10); RM_TGT(11); RM_TGT(12); RM_TGT(13); RM_TGT(14);
#undef RM_TGT
}

static int on_targets(rm_can_glue_t *g, rm_core_t *core, const uint8_t *data, uint8_t len)
{
    struct remnant_can_set_targets_t m;
    rm_target_t t[RM_CAN_TARGETS_PER_FRAME];
    int r;

    if (len != REMNANT_CAN_SET_TARGETS_LENGTH) {
        g->count.rx_malformed++;
        if (len >= 1U) {
            (void)rm_can_q_ack(g, data[0], RM_CAN_OPCODE_SET_TARGETS, -RM_CAN_ERR_BAD_LENGTH, len);
        } else {
            (void)rm_can_q_error(g, -RM_CAN_ERR_BAD_LENGTH, RM_CAN_NO_CHANNEL,
                                 rm_can_id(REMNANT_CAN_SET_TARGETS_FRAME_ID, g->node));
        }
        return -RM_CAN_ERR_BAD_LENGTH;
    }
    (void)remnant_can_set_targets_unpack(&m, data, len);
    if (m.count == 0U || m.count > RM_CAN_TARGETS_PER_FRAME) {
        g->count.rx_malformed++;
        (void)rm_can_q_ack(g, m.seq, RM_CAN_OPCODE_SET_TARGETS, -RM_CAN_ERR_BAD_COUNT, m.count);
        return -RM_CAN_ERR_BAD_COUNT;
    }
    unpack_targets(&m, t);
    for (size_t k = 0; k < m.count; k++) {
        if (t[k].channel >= g->channels) {
            g->count.rx_malformed++;
            (void)rm_can_q_ack(g, m.seq, RM_CAN_OPCODE_SET_TARGETS, -RM_ERR_BAD_CHANNEL,
                               t[k].channel);
            return -RM_ERR_BAD_CHANNEL;
        }
    }
    r = rm_core_set_targets(core, t, m.count);
    if (r != 0) {
        g->count.rx_malformed++;
    }
    (void)rm_can_q_ack(g, m.seq, RM_CAN_OPCODE_SET_TARGETS, r, r == 0 ? m.count : 0U);
    return r;
}

static void unpack_meas(const struct remnant_can_measurements_t *m, uint16_t *ch, int32_t *y)
{
#define RM_MEAS(k) ch[k] = m->meas##k##_channel; y[k] = m->meas##k##_remnant
    RM_MEAS(0); RM_MEAS(1); RM_MEAS(2); RM_MEAS(3); RM_MEAS(4);
    RM_MEAS(5); RM_MEAS(6); RM_MEAS(7); RM_MEAS(8); RM_MEAS(9);
    RM_MEAS(10); RM_MEAS(11); RM_MEAS(12); RM_MEAS(13); RM_MEAS(14);
#undef RM_MEAS
}

static int on_measurements(rm_can_glue_t *g, rm_core_t *core, uint32_t now, uint32_t id,
                           const uint8_t *data, uint8_t len)
{
    struct remnant_can_measurements_t m;
    uint16_t ch[RM_CAN_MEAS_PER_FRAME];
    int32_t y[RM_CAN_MEAS_PER_FRAME];
    int first_err = 0;

    if (len != REMNANT_CAN_MEASUREMENTS_LENGTH) {
        g->count.rx_malformed++;
        (void)rm_can_q_error(g, -RM_CAN_ERR_BAD_LENGTH, RM_CAN_NO_CHANNEL, id);
        return -RM_CAN_ERR_BAD_LENGTH;
    }
    (void)remnant_can_measurements_unpack(&m, data, len);
    if (m.count == 0U || m.count > RM_CAN_MEAS_PER_FRAME) {
        g->count.rx_malformed++;
        (void)rm_can_q_error(g, -RM_CAN_ERR_BAD_COUNT, RM_CAN_NO_CHANNEL, id);
        return -RM_CAN_ERR_BAD_COUNT;
    }
    unpack_meas(&m, ch, y);
    for (size_t k = 0; k < m.count; k++) {
        int r;
        int code = 0;
        if (ch[k] >= g->channels) {
            code = -RM_ERR_BAD_CHANNEL;
            g->count.rx_malformed++;
        } else {
            r = rm_core_on_measurement(core, now, ch[k], y[k]);
            if (y[k] == RM_SENSOR_LOST) {
                code = -RM_CAN_ERR_SENSOR_LOST; /* the core faulted the channel */
            } else if (r == -RM_ERR_STATE) {
                code = -RM_CAN_ERR_UNEXPECTED_MEASUREMENT;
            } else if (r != 0) {
                code = r;
            }
        }
        if (code != 0) {
            (void)rm_can_q_error(g, code, ch[k], id);
            if (first_err == 0) {
                first_err = code;
            }
        }
    }
    return first_err;
}

int rm_can_handle_frame(rm_can_glue_t *g, rm_core_t *core, uint32_t now_us, uint32_t id,
                        const uint8_t *data, uint8_t len)
{
    if (g == NULL || core == NULL || (data == NULL && len != 0U)) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    rm_can_clock(g, now_us);
    if (len > RM_CAN_MAX_DLEN || (id & ~0x7FFU) != 0U || rm_can_node(id) != g->node) {
        g->count.rx_ignored++;
        return 0;
    }
    switch (rm_can_base(id)) {
    case REMNANT_CAN_NODE_COMMAND_FRAME_ID:
        g->count.rx_frames++;
        return on_command(g, core, data, len);
    case REMNANT_CAN_SET_TARGETS_FRAME_ID:
        g->count.rx_frames++;
        return on_targets(g, core, data, len);
    case REMNANT_CAN_MEASUREMENTS_FRAME_ID:
        g->count.rx_frames++;
        return on_measurements(g, core, now_us, id, data, len);
    default:
        g->count.rx_ignored++;
        return 0;
    }
}
