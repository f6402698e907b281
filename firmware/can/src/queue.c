/* remnant CAN glue: the queue of CommandAck / NodeError frames. */
#include <string.h>

#include "glue_internal.h"

_Static_assert(RM_CAN_TXQ_LEN >= RM_CAN_RX_ROOM + 2U && RM_CAN_TXQ_LEN <= 255U,
               "RM_CAN_TXQ_LEN must be in RM_CAN_RX_ROOM + 2 .. 255");
_Static_assert(RM_CAN_SEG_BUF >= RM_CAN_SEGS_PER_FRAME && RM_CAN_SEG_BUF <= 0x7FFFU,
               "RM_CAN_SEG_BUF must be in 15..32767");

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

int rm_can_q_ack(rm_can_glue_t *g, uint8_t seq, uint8_t opcode, int result, uint32_t detail)
{
    struct remnant_can_command_ack_t a;
    rm_can_frame_t f;
    memset(&f, 0, sizeof f);
    (void)remnant_can_command_ack_init(&a);
    a.seq = seq;
    a.opcode = opcode;
    a.result = code16(result);
    a.detail = detail;
    f.id = rm_can_id(REMNANT_CAN_COMMAND_ACK_FRAME_ID, g->node);
    f.fd = 1U;
    f.len = (uint8_t)remnant_can_command_ack_pack(f.data, &a, sizeof f.data);
    return rm_can_q_push(g, &f);
}

int rm_can_q_error(rm_can_glue_t *g, int code, uint16_t channel, uint32_t detail)
{
    struct remnant_can_node_error_t e;
    rm_can_frame_t f;
    memset(&f, 0, sizeof f);
    (void)remnant_can_node_error_init(&e);
    e.code = code16(code);
    e.channel = channel;
    e.detail = detail;
    f.id = rm_can_id(REMNANT_CAN_NODE_ERROR_FRAME_ID, g->node);
    f.fd = 1U;
    f.len = (uint8_t)remnant_can_node_error_pack(f.data, &e, sizeof f.data);
    return rm_can_q_push(g, &f);
}
