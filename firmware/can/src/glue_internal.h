/* remnant CAN glue: internals shared by the glue's source files. */
#ifndef REMNANT_CAN_GLUE_INTERNAL_H
#define REMNANT_CAN_GLUE_INTERNAL_H

#include "remnant/can/glue.h"

/* Queue a frame (ack / error). Returns 0, or -RM_CAN_ERR_TX_OVERFLOW (counted) when full. */
int rm_can_q_push(rm_can_glue_t *g, const rm_can_frame_t *f);
/* Take the oldest queued frame: 1 with *out filled, 0 if empty. */
int rm_can_q_pop(rm_can_glue_t *g, rm_can_frame_t *out);

/* Queue a CommandAck / NodeError. */
int rm_can_q_ack(rm_can_glue_t *g, uint8_t seq, uint8_t opcode, int result, int32_t detail);
int rm_can_q_error(rm_can_glue_t *g, int code, uint16_t channel, uint32_t detail);

/* An empty FD frame of this node with the given message base. */
void rm_can_frame_init(rm_can_frame_t *f, uint32_t base, uint8_t node);

/* auth.c: 1 for the opcodes that never move the mirror (QUERY, GET_PARAM, STOP, ABORT). */
int rm_can_op_safe(uint8_t opcode);
/* auth.c: the truncated CMAC of a secured frame (packed with Mac = 0) and its freshness: 0, or
 * -RM_CAN_ERR_BAD_MAC (also without a key) / -RM_CAN_ERR_REPLAYED (counted). */
int rm_can_auth_check(rm_can_glue_t *g, uint32_t id, const uint8_t *frame, uint8_t len, uint32_t mac,
                      uint32_t freshness);

/* ids.c: the layout's translation (the glue works with the schema's identifiers inside) */
#define RM_CAN_ID_UNKNOWN 0xFFFFFFFFU
void rm_can_bases_init(rm_can_glue_t *g);
/* A received identifier as the schema's, or RM_CAN_ID_UNKNOWN (no message of this layout). */
uint32_t rm_can_to_schema(const rm_can_glue_t *g, uint32_t id);
/* A schema identifier as it goes on this bus. */
uint32_t rm_can_to_wire(const rm_can_glue_t *g, uint32_t id);

/* Advance the glue's clock (uptime accumulates across uint32 wraps). */
void rm_can_clock(rm_can_glue_t *g, uint32_t now_us);

#endif
