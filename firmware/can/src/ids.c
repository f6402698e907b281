/* remnant CAN glue: the identifier layout (glue.h, rm_can_set_bases). Inside, the glue works
 * with the schema's bases; identifiers are translated where frames enter and leave. */
#include "glue_internal.h"

static const uint16_t schema_bases[RM_CAN_MSGS] = {
    [RM_CAN_MSG_NODE_COMMAND] = RM_WIRE_NODE_COMMAND_BASE,
    [RM_CAN_MSG_COMMAND_ACK] = RM_WIRE_COMMAND_ACK_BASE,
    [RM_CAN_MSG_SET_TARGETS] = RM_WIRE_SET_TARGETS_BASE,
    [RM_CAN_MSG_SECURED_COMMAND] = RM_WIRE_SECURED_COMMAND_BASE,
    [RM_CAN_MSG_SECURED_TARGETS] = RM_WIRE_SECURED_TARGETS_BASE,
    [RM_CAN_MSG_DRIVE_SEGMENTS] = RM_WIRE_DRIVE_SEGMENTS_BASE,
    [RM_CAN_MSG_MEASUREMENTS] = RM_WIRE_MEASUREMENTS_BASE,
    [RM_CAN_MSG_CHANNEL_STATUS] = RM_WIRE_CHANNEL_STATUS_BASE,
    [RM_CAN_MSG_NODE_ERROR] = RM_WIRE_NODE_ERROR_BASE,
    [RM_CAN_MSG_HEARTBEAT] = RM_WIRE_HEARTBEAT_BASE,
};

/* Clear of CANopen's predefined connection set (NMT 0x000, SYNC / EMCY 0x080-0x0FF, TIME 0x100,
 * PDOs 0x180-0x57F, SDOs 0x580-0x67F, heartbeat 0x700-0x77F, LSS 0x7E4 / 0x7E5), NodeError
 * first of all (an error outranks routine traffic). */
static const uint16_t canopen_bases[RM_CAN_MSGS] = {
    [RM_CAN_MSG_NODE_ERROR] = 0x010,
    [RM_CAN_MSG_NODE_COMMAND] = 0x020,
    [RM_CAN_MSG_COMMAND_ACK] = 0x030,
    [RM_CAN_MSG_SET_TARGETS] = 0x040,
    [RM_CAN_MSG_SECURED_COMMAND] = 0x050,
    [RM_CAN_MSG_SECURED_TARGETS] = 0x060,
    [RM_CAN_MSG_DRIVE_SEGMENTS] = 0x680,
    [RM_CAN_MSG_MEASUREMENTS] = 0x690,
    [RM_CAN_MSG_CHANNEL_STATUS] = 0x6A0,
    [RM_CAN_MSG_HEARTBEAT] = 0x780,
};

const uint16_t *rm_can_bases_schema(void) { return schema_bases; }

const uint16_t *rm_can_bases_canopen(void) { return canopen_bases; }

int rm_can_set_bases(rm_can_glue_t *g, const uint16_t *bases)
{
    if (g == NULL || bases == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    for (unsigned k = 0; k < RM_CAN_MSGS; k++) {
        if ((bases[k] & ~(uint16_t)RM_WIRE_BASE_MASK) != 0U || bases[k] > 0x7F0U) {
            return -RM_ERR_INVALID_ARGUMENT; /* node in the low bits, 11-bit identifiers */
        }
        for (unsigned j = 0; j < k; j++) {
            if (bases[j] == bases[k]) {
                return -RM_ERR_INVALID_ARGUMENT;
            }
        }
    }
    for (unsigned k = 0; k < RM_CAN_MSGS; k++) {
        g->bases[k] = bases[k];
    }
    return 0;
}

void rm_can_bases_init(rm_can_glue_t *g)
{
    for (unsigned k = 0; k < RM_CAN_MSGS; k++) {
        g->bases[k] = schema_bases[k];
    }
}

uint32_t rm_can_to_schema(const rm_can_glue_t *g, uint32_t id)
{
    for (unsigned k = 0; k < RM_CAN_MSGS; k++) {
        if (g->bases[k] == rm_can_base(id)) {
            return schema_bases[k] | rm_can_node(id);
        }
    }
    return RM_CAN_ID_UNKNOWN;
}

uint32_t rm_can_to_wire(const rm_can_glue_t *g, uint32_t id)
{
    for (unsigned k = 0; k < RM_CAN_MSGS; k++) {
        if (schema_bases[k] == rm_can_base(id)) {
            return (uint32_t)g->bases[k] | rm_can_node(id);
        }
    }
    return id;
}
