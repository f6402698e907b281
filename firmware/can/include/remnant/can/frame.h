/* remnant CAN glue: a CAN (FD) frame and the identifier rule, independent of any driver.
 *
 * Identifier = base + node: the low 4 bits carry the node (0..15), the DBC
 * (protocol/remnant.dbc) lists every message at its base (node-0) identifier. */
#ifndef REMNANT_CAN_FRAME_H
#define REMNANT_CAN_FRAME_H

#include <stdint.h>

#include "remnant_can.h" /* generated from protocol/remnant.dbc */

#ifdef __cplusplus
extern "C" {
#endif

#define RM_CAN_MAX_DLEN 64U
#define RM_CAN_NODE_MASK 0x00FU
#define RM_CAN_BASE_MASK 0x7F0U
#define RM_CAN_MAX_NODE 15U

/* One frame, 11-bit identifier. `fd` = send as CAN FD with bit-rate switch (every remnant
 * message is FD; a received classic frame has fd = 0). */
typedef struct rm_can_frame {
    uint32_t id;
    uint8_t len;
    uint8_t fd;
    uint8_t data[RM_CAN_MAX_DLEN];
} rm_can_frame_t;

static inline uint32_t rm_can_base(uint32_t id) { return id & RM_CAN_BASE_MASK; }
static inline uint8_t rm_can_node(uint32_t id) { return (uint8_t)(id & RM_CAN_NODE_MASK); }
static inline uint32_t rm_can_id(uint32_t base, uint8_t node)
{
    return (base & RM_CAN_BASE_MASK) | ((uint32_t)node & RM_CAN_NODE_MASK);
}

#ifdef __cplusplus
}
#endif
#endif
