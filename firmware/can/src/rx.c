/* remnant CAN glue: received frames -> core calls -> CommandAck / NodeError. */
#include <string.h>

#include "glue_internal.h"

_Static_assert(RM_SENSOR_LOST == RM_WIRE_REMNANT_SENSOR_LOST, "sensor-lost sentinel");
_Static_assert(RM_WIRE_SET_TARGETS_SLOTS == RM_WIRE_SET_TARGETS_COUNT_MAX &&
               RM_WIRE_MEASUREMENTS_SLOTS == RM_WIRE_MEASUREMENTS_COUNT_MAX,
               "Count ranges over every slot");
_Static_assert(RM_CAN_RX_ROOM >= 1U, "a CommandAck needs room");
_Static_assert(RM_WIRE_SECURED_TARGETS_COUNT_MAX == RM_WIRE_SECURED_TARGETS_SLOTS, "Count ranges over every slot");

/* 1 if the parameter is node wide (SET_PARAM ignores the channel range): the schema's scope. */
static int param_node_wide(uint8_t id)
{
    switch (id) {
#define RM_CAN_PARAM_SCOPE(name, id_, scope, mn, mx, dflt, ro) \
    case id_: return (scope) == RM_WIRE_PARAM_SCOPE_NODE;
        RM_WIRE_PARAMS(RM_CAN_PARAM_SCOPE)
#undef RM_CAN_PARAM_SCOPE
    default: return 0;
    }
}

/* Channels a command's range covers (count 0 = every channel), 0 if the range is bad. */
static int32_t range_size(const rm_can_glue_t *g, uint16_t first, uint16_t count)
{
    if (count == 0U) {
        return (int32_t)g->channels;
    }
    if (first >= g->channels || (uint32_t)first + count > g->channels) {
        return 0;
    }
    return (int32_t)count;
}

/* CommandAck.Detail of a rejected command: the offending value where there is one. */
static int32_t reject_detail(int r, const rm_command_t *cmd)
{
    switch (r) {
    case -RM_ERR_BAD_CHANNEL: return (int32_t)cmd->channel_first;
    case -RM_ERR_BAD_OPCODE: return (int32_t)cmd->opcode;
    case -RM_ERR_BAD_LAW: return (int32_t)cmd->law;
    case -RM_ERR_BAD_PARAM: return (int32_t)cmd->param_id;
    case -RM_ERR_HARD_LIMIT: return cmd->value;
    default: return 0;
    }
}

/* Executes a decoded command; *detail = what the CommandAck reports on success. */
static int run_command(rm_can_glue_t *g, rm_core_t *core, const rm_command_t *cmd, int authenticated,
                       int32_t *detail)
{
    int r;
    if (cmd->opcode == RM_WIRE_OPCODE_SET_TARGETS) {
        return -RM_ERR_BAD_OPCODE; /* reserved for the ack of a SetTargets frame */
    }
    /* after rm_can_shutdown, or while another node has this number, nothing may move the
     * mirror: only reads and ABORT / STOP; with a key, the others must be authenticated */
    const int safe = rm_can_op_safe(cmd->opcode);
    if (!safe && g->auth_on && !authenticated) {
        g->count.rx_unauthenticated++;
        return -RM_CAN_ERR_NOT_AUTHENTICATED;
    }
    if (g->shutting_down && !safe) {
        return -RM_ERR_STATE;
    }
    if (rm_can_duplicate(g) && !safe) {
        return -RM_CAN_ERR_DUPLICATE_NODE;
    }
    if (cmd->opcode == RM_OP_GET_PARAM) {
        return rm_core_get_param(core, cmd->param_id, cmd->channel_first, detail);
    }
    r = rm_core_command(core, cmd);
    if (r == 0) {
        const int node_wide = cmd->opcode == RM_OP_SET_PARAM && param_node_wide(cmd->param_id);
        const int counted = cmd->opcode == RM_OP_START || cmd->opcode == RM_OP_VERIFY;
        *detail = node_wide ? 0
                  : counted ? (int32_t)rm_core_command_affected(core) /* channels started / verified */
                            : range_size(g, cmd->channel_first, cmd->channel_count);
    }
    return r;
}

/* Runs a decoded command and queues its CommandAck. */
static int execute(rm_can_glue_t *g, rm_core_t *core, const rm_command_t *cmd, int authenticated)
{
    int32_t detail = 0;
    const int r = run_command(g, core, cmd, authenticated, &detail);
    if (r == -RM_ERR_CHANNELS_FAULTED) {
        detail = (int32_t)rm_core_command_affected(core); /* how many are in FAULT */
    } else if (r != 0) {
        g->count.rx_malformed++;
        detail = reject_detail(r, cmd);
    }
    (void)rm_can_q_ack(g, cmd->seq, cmd->opcode, r, detail);
    return r;
}

/* A command frame of the wrong length: counted, and answered with a negative ack when Opcode
 * and Seq are readable, else with a NodeError naming the frame's identifier. */
static int command_bad_length(rm_can_glue_t *g, const uint8_t *data, uint8_t len, uint32_t id)
{
    g->count.rx_malformed++;
    if (len >= 2U) {
        (void)rm_can_q_ack(g, data[1], data[0], -RM_CAN_ERR_BAD_LENGTH, len);
    } else {
        (void)rm_can_q_error(g, -RM_CAN_ERR_BAD_LENGTH, RM_WIRE_CHANNEL_NONE, id);
    }
    return -RM_CAN_ERR_BAD_LENGTH;
}

/* The core's command from a NodeCommand or SecuredCommand (the same fields by name). */
#define COMMAND_OF(m)                                                                              \
    ((rm_command_t){.opcode = (m).opcode,                                                          \
                    .seq = (m).seq,                                                                \
                    .channel_first = (m).channel_first,                                            \
                    .channel_count = (m).channel_count,                                            \
                    .law = (m).law,                                                                \
                    .param_id = (m).param_id,                                                      \
                    .value = (m).value})

static int on_command(rm_can_glue_t *g, rm_core_t *core, const uint8_t *data, uint8_t len)
{
    rm_wire_node_command_t m;

    if (len != RM_WIRE_NODE_COMMAND_LENGTH) {
        return command_bad_length(g, data, len, rm_can_id(RM_WIRE_NODE_COMMAND_BASE, g->node));
    }
    (void)rm_wire_node_command_unpack(&m, data, len);
    const rm_command_t cmd = COMMAND_OF(m);
    return execute(g, core, &cmd, 0);
}

/* SecuredCommand: NodeCommand + Freshness + Mac (auth.c checks both), then as NodeCommand. */
static int on_secured_command(rm_can_glue_t *g, rm_core_t *core, uint32_t id, const uint8_t *data, uint8_t len)
{
    rm_wire_secured_command_t m;
    uint8_t frame[RM_WIRE_SECURED_COMMAND_LENGTH];

    if (len != RM_WIRE_SECURED_COMMAND_LENGTH) {
        return command_bad_length(g, data, len, id);
    }
    (void)rm_wire_secured_command_unpack(&m, data, len);
    const uint32_t mac = m.mac;
    m.mac = 0;
    (void)rm_wire_secured_command_pack(frame, sizeof frame, &m);
    const int a = rm_can_auth_check(g, id, frame, len, mac, m.freshness);
    if (a < 0) {
        (void)rm_can_q_ack(g, m.seq, m.opcode, a, a == -RM_CAN_ERR_REPLAYED ? (int32_t)g->freshness : 0);
        return a;
    }
    const rm_command_t cmd = COMMAND_OF(m);
    return execute(g, core, &cmd, 1);
}

/* The targets of a SetTargets / SecuredTargets frame (slots already in t[0 .. count) where
 * count <= max): checked, applied, acked (opcode 64). */
static int apply_targets(rm_can_glue_t *g, rm_core_t *core, uint8_t seq, uint8_t count, uint8_t max,
                         const rm_target_t *t, int authenticated)
{
    int r;
    if (count < 1U || count > max) {
        g->count.rx_malformed++;
        (void)rm_can_q_ack(g, seq, RM_WIRE_OPCODE_ACK_SET_TARGETS, -RM_CAN_ERR_BAD_COUNT, count);
        return -RM_CAN_ERR_BAD_COUNT;
    }
    for (size_t k = 0; k < count; k++) {
        if (t[k].channel >= g->channels) {
            g->count.rx_malformed++;
            (void)rm_can_q_ack(g, seq, RM_WIRE_OPCODE_ACK_SET_TARGETS, -RM_ERR_BAD_CHANNEL, t[k].channel);
            return -RM_ERR_BAD_CHANNEL;
        }
    }
    if (g->auth_on && !authenticated) {
        g->count.rx_unauthenticated++;
        r = -RM_CAN_ERR_NOT_AUTHENTICATED; /* a target is motion */
    } else {
        r = g->shutting_down      ? -RM_ERR_STATE
            : rm_can_duplicate(g) ? -RM_CAN_ERR_DUPLICATE_NODE
                                  : rm_core_set_targets(core, t, count);
    }
    if (r != 0) {
        g->count.rx_malformed++;
    }
    (void)rm_can_q_ack(g, seq, RM_WIRE_OPCODE_ACK_SET_TARGETS, r, r == 0 ? count : 0);
    return r;
}

/* A targets frame of the wrong length: a negative ack if its Seq (byte 0) is readable. */
static int targets_bad_length(rm_can_glue_t *g, uint32_t id, const uint8_t *data, uint8_t len)
{
    g->count.rx_malformed++;
    if (len >= 1U) {
        (void)rm_can_q_ack(g, data[0], RM_WIRE_OPCODE_ACK_SET_TARGETS, -RM_CAN_ERR_BAD_LENGTH, len);
    } else {
        (void)rm_can_q_error(g, -RM_CAN_ERR_BAD_LENGTH, RM_WIRE_CHANNEL_NONE, id);
    }
    return -RM_CAN_ERR_BAD_LENGTH;
}

static int on_targets(rm_can_glue_t *g, rm_core_t *core, const uint8_t *data, uint8_t len)
{
    rm_wire_set_targets_t m;
    rm_target_t t[RM_WIRE_SET_TARGETS_SLOTS];

    if (len != RM_WIRE_SET_TARGETS_LENGTH) {
        return targets_bad_length(g, rm_can_id(RM_WIRE_SET_TARGETS_BASE, g->node), data, len);
    }
    (void)rm_wire_set_targets_unpack(&m, data, len);
    for (size_t k = 0; k < RM_WIRE_SET_TARGETS_SLOTS; k++) {
        t[k].channel = m.slot[k].channel;
        t[k].target = m.slot[k].target;
    }
    return apply_targets(g, core, m.seq, m.count, RM_WIRE_SET_TARGETS_COUNT_MAX, t, 0);
}

static int on_secured_targets(rm_can_glue_t *g, rm_core_t *core, uint32_t id, const uint8_t *data, uint8_t len)
{
    rm_wire_secured_targets_t m;
    rm_target_t t[RM_WIRE_SECURED_TARGETS_SLOTS];
    uint8_t frame[RM_WIRE_SECURED_TARGETS_LENGTH];

    if (len != RM_WIRE_SECURED_TARGETS_LENGTH) {
        return targets_bad_length(g, id, data, len);
    }
    (void)rm_wire_secured_targets_unpack(&m, data, len);
    const uint32_t mac = m.mac;
    m.mac = 0;
    (void)rm_wire_secured_targets_pack(frame, sizeof frame, &m);
    const int a = rm_can_auth_check(g, id, frame, len, mac, m.freshness);
    if (a < 0) {
        (void)rm_can_q_ack(g, m.seq, RM_WIRE_OPCODE_ACK_SET_TARGETS, a,
                           a == -RM_CAN_ERR_REPLAYED ? (int32_t)g->freshness : 0);
        return a;
    }
    for (size_t k = 0; k < RM_WIRE_SECURED_TARGETS_SLOTS; k++) {
        t[k].channel = m.slot[k].channel;
        t[k].target = m.slot[k].target;
    }
    return apply_targets(g, core, m.seq, m.count, RM_WIRE_SECURED_TARGETS_COUNT_MAX, t, 1);
}

/* The NodeError code for one measurement slot (0: accepted). */
static int measurement(rm_can_glue_t *g, rm_core_t *core, uint32_t now, uint8_t seq,
                       const rm_wire_measurements_slot_t *s)
{
    if (s->channel >= g->channels) {
        g->count.rx_malformed++;
        return -RM_ERR_BAD_CHANNEL;
    }
    if (g->shutting_down) {
        return -RM_CAN_ERR_UNEXPECTED_MEASUREMENT; /* a HOLD channel would re-engage: drive again */
    }
    const uint32_t bit = (uint32_t)1U << (s->channel & 31U);
    if ((g->meas_asked[s->channel >> 5] & bit) == 0U || g->meas_seq[s->channel] != seq) {
        g->count.rx_stale++; /* forged, late or duplicated: not the answer to the last request */
        return -RM_CAN_ERR_STALE_MEASUREMENT;
    }
    g->meas_asked[s->channel >> 5] &= ~bit; /* answered: a second copy is stale */
    const int r = rm_core_on_measurement(core, now, s->channel, s->remnant);
    if (r == -RM_ERR_STATE) {
        g->count.rx_unexpected++;
        return -RM_CAN_ERR_UNEXPECTED_MEASUREMENT; /* not asked for: never acted on */
    }
    return r; /* a SENSOR_LOST that faulted the channel is reported with the faults (tx.c) */
}

static int on_measurements(rm_can_glue_t *g, rm_core_t *core, uint32_t now, uint32_t id,
                           const uint8_t *data, uint8_t len)
{
    rm_wire_measurements_t m;
    int first_err = 0;

    if (len != RM_WIRE_MEASUREMENTS_LENGTH) {
        g->count.rx_malformed++;
        (void)rm_can_q_error(g, -RM_CAN_ERR_BAD_LENGTH, RM_WIRE_CHANNEL_NONE, id);
        return -RM_CAN_ERR_BAD_LENGTH;
    }
    (void)rm_wire_measurements_unpack(&m, data, len);
    if (m.count < RM_WIRE_MEASUREMENTS_COUNT_MIN || m.count > RM_WIRE_MEASUREMENTS_COUNT_MAX) {
        g->count.rx_malformed++;
        (void)rm_can_q_error(g, -RM_CAN_ERR_BAD_COUNT, RM_WIRE_CHANNEL_NONE, id);
        return -RM_CAN_ERR_BAD_COUNT;
    }
    for (size_t k = 0; k < m.count; k++) {
        const int code = measurement(g, core, now, m.seq, &m.slot[k]);
        if (code != 0) {
            (void)rm_can_q_error(g, code, m.slot[k].channel, id);
            if (first_err == 0) {
                first_err = code;
            }
        }
    }
    return first_err;
}

/* Another sender uses this node's identifiers: abort everything (safe state), report it, refuse
 * to drive until RM_CAN_DUPLICATE_HOLD_US after its last heartbeat. */
static int on_duplicate(rm_can_glue_t *g, rm_core_t *core, uint32_t now, uint32_t id)
{
    const rm_command_t abort_all = {.opcode = RM_OP_ABORT, .channel_count = 0};
    if (!rm_can_duplicate(g)) {
        (void)rm_can_q_error(g, -RM_CAN_ERR_DUPLICATE_NODE, RM_WIRE_CHANNEL_NONE, id);
        g->count.duplicates++;
    }
    g->dup_on = 1U;
    g->dup_seen = now;
    (void)rm_core_command(core, &abort_all);
    return -RM_CAN_ERR_DUPLICATE_NODE;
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
    id = rm_can_to_schema(g, id); /* from here on the schema's identifiers */
    if (id == RM_CAN_ID_UNKNOWN) {
        g->count.rx_ignored++;
        return 0;
    }
    switch (rm_can_base(id)) {
    case RM_WIRE_HEARTBEAT_BASE: /* ours never comes back to us: another node has our number */
        g->count.rx_frames++;
        return on_duplicate(g, core, now_us, id);
    case RM_WIRE_NODE_COMMAND_BASE:
        g->count.rx_frames++;
        return on_command(g, core, data, len);
    case RM_WIRE_SET_TARGETS_BASE:
        g->count.rx_frames++;
        return on_targets(g, core, data, len);
    case RM_WIRE_SECURED_COMMAND_BASE:
        g->count.rx_frames++;
        return on_secured_command(g, core, id, data, len);
    case RM_WIRE_SECURED_TARGETS_BASE:
        g->count.rx_frames++;
        return on_secured_targets(g, core, id, data, len);
    case RM_WIRE_MEASUREMENTS_BASE:
        g->count.rx_frames++;
        return on_measurements(g, core, now_us, id, data, len);
    default:
        g->count.rx_ignored++;
        return 0;
    }
}
