/* remnant CAN glue: the queue of CommandAck / NodeError frames. */
#include <string.h>

#include "glue_internal.h"

_Static_assert(RM_CAN_TXQ_LEN >= RM_CAN_RX_ROOM + 2U && RM_CAN_TXQ_LEN <= 255U,
               "RM_CAN_TXQ_LEN must be in RM_CAN_RX_ROOM + 2 .. 255");
_Static_assert(RM_CAN_SEG_BUF >= RM_WIRE_DRIVE_SEGMENTS_SLOTS && RM_CAN_SEG_BUF <= 0x7FFFU,
               "RM_CAN_SEG_BUF must hold a frame's segments and fit uint16 indices");
_Static_assert(RM_WIRE_COMMAND_ACK_LENGTH <= RM_CAN_MAX_DLEN && RM_WIRE_NODE_ERROR_LENGTH <= RM_CAN_MAX_DLEN,
               "acks and errors fit a CAN FD frame");
/* The glue's own codes are the schema's (negated on the wire). */
_Static_assert(-RM_CAN_ERR_BAD_LENGTH == RM_WIRE_ERROR_BAD_LENGTH, "BAD_LENGTH");
_Static_assert(-RM_CAN_ERR_BAD_COUNT == RM_WIRE_ERROR_BAD_COUNT, "BAD_COUNT");
_Static_assert(-RM_CAN_ERR_TX_OVERFLOW == RM_WIRE_ERROR_TX_OVERFLOW, "TX_OVERFLOW");
_Static_assert(-RM_CAN_ERR_UNEXPECTED_MEASUREMENT == RM_WIRE_ERROR_UNEXPECTED_MEASUREMENT,
               "UNEXPECTED_MEASUREMENT");
_Static_assert(-RM_CAN_ERR_SENSOR_LOST == RM_WIRE_ERROR_SENSOR_LOST, "SENSOR_LOST");
_Static_assert(-RM_CAN_ERR_MEASUREMENT_TIMEOUT == RM_WIRE_ERROR_MEASUREMENT_TIMEOUT,
               "MEASUREMENT_TIMEOUT");
_Static_assert(-RM_CAN_ERR_STALE_MEASUREMENT == RM_WIRE_ERROR_STALE_MEASUREMENT, "STALE_MEASUREMENT");
_Static_assert(-RM_CAN_ERR_DUPLICATE_NODE == RM_WIRE_ERROR_DUPLICATE_NODE, "DUPLICATE_NODE");
_Static_assert(-RM_CAN_ERR_RX_OVERFLOW == RM_WIRE_ERROR_RX_OVERFLOW, "RX_OVERFLOW");
_Static_assert(-RM_CAN_ERR_NOT_AUTHENTICATED == RM_WIRE_ERROR_NOT_AUTHENTICATED, "NOT_AUTHENTICATED");
_Static_assert(-RM_CAN_ERR_BAD_MAC == RM_WIRE_ERROR_BAD_MAC, "BAD_MAC");
_Static_assert(-RM_CAN_ERR_REPLAYED == RM_WIRE_ERROR_REPLAYED, "REPLAYED");
/* every code fits the 16-bit Result / Code fields */
_Static_assert(RM_WIRE_ERROR_MIN >= RM_WIRE_COMMAND_ACK_RESULT_MIN &&
               RM_WIRE_ERROR_MIN >= RM_WIRE_NODE_ERROR_CODE_MIN, "error codes fit the wire");

int rm_can_q_push(rm_can_glue_t *g, const rm_can_frame_t *f)
{
    if (g->q_len >= RM_CAN_TXQ_LEN) {
        if (g->count.dropped < UINT32_MAX) {
            g->count.dropped++;
        }
        if (g->overflow_unreported < UINT32_MAX) {
            g->overflow_unreported++;
        }
        return -RM_CAN_ERR_TX_OVERFLOW;
    }
    size_t tail = (g->q_head + g->q_len) % RM_CAN_TXQ_LEN;
    g->q[tail] = *f;
    g->q_len++;
    return 0;
}

int rm_can_rx_ready(const rm_can_glue_t *g)
{
    return g != NULL && RM_CAN_TXQ_LEN - g->q_len >= RM_CAN_RX_ROOM + 1U; /* + a TX_OVERFLOW report */
}

int rm_can_q_pop(rm_can_glue_t *g, rm_can_frame_t *out)
{
    if (g->q_len == 0U) {
        return 0;
    }
    *out = g->q[g->q_head];
    g->q_head = (uint8_t)((g->q_head + 1U) % RM_CAN_TXQ_LEN);
    g->q_len--;
    return 1;
}

static int16_t code16(int code)
{
    if (code > 0) {
        code = -code; /* always negative on the wire */
    }
    return code < INT16_MIN ? INT16_MIN : (int16_t)code;
}

void rm_can_frame_init(rm_can_frame_t *f, uint32_t base, uint8_t node)
{
    memset(f, 0, sizeof *f);
    f->id = rm_can_id(base, node);
    f->fd = 1U;
}

int rm_can_q_ack(rm_can_glue_t *g, uint8_t seq, uint8_t opcode, int result, int32_t detail)
{
    const rm_wire_command_ack_t a = {
        .seq = seq, .opcode = opcode, .result = code16(result), .detail = detail};
    rm_can_frame_t f;
    rm_can_frame_init(&f, RM_WIRE_COMMAND_ACK_BASE, g->node);
    f.len = (uint8_t)rm_wire_command_ack_pack(f.data, sizeof f.data, &a); /* every value fits */
    return rm_can_q_push(g, &f);
}

int rm_can_q_error(rm_can_glue_t *g, int code, uint16_t channel, uint32_t detail)
{
    const rm_wire_node_error_t e = {.code = code16(code), .channel = channel, .detail = detail};
    rm_can_frame_t f;
    rm_can_frame_init(&f, RM_WIRE_NODE_ERROR_BASE, g->node);
    f.len = (uint8_t)rm_wire_node_error_pack(f.data, sizeof f.data, &e);
    return rm_can_q_push(g, &f);
}
