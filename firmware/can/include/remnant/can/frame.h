/* remnant CAN glue: a CAN (FD) frame and the identifier rule, independent of any driver.
 *
 * Identifier = base + node: the low RM_WIRE_NODE_BITS bits carry the node, the message bases
 * (RM_WIRE_<MSG>_BASE) and lengths come from the generated wire header (protocol/schema.toml). */
#ifndef REMNANT_CAN_FRAME_H
#define REMNANT_CAN_FRAME_H

#include <stdint.h>

#include "remnant_wire.h" /* generated from protocol/schema.toml */

#ifdef __cplusplus
extern "C" {
#endif

#define RM_CAN_MAX_DLEN 64U /* CAN FD payload limit */
#define RM_CAN_MAX_NODE ((uint8_t)RM_WIRE_NODE_MASK)

/* One frame, 11-bit identifier. `fd` = send as CAN FD with bit-rate switch (every remnant
 * message is FD; a received classic frame has fd = 0). */
typedef struct rm_can_frame {
    uint32_t id;
    uint8_t len;
    uint8_t fd;
    uint8_t data[RM_CAN_MAX_DLEN];
} rm_can_frame_t;

static inline uint32_t rm_can_base(uint32_t id) { return id & (uint32_t)RM_WIRE_BASE_MASK; }
static inline uint8_t rm_can_node(uint32_t id) { return (uint8_t)(id & (uint32_t)RM_WIRE_NODE_MASK); }
static inline uint32_t rm_can_id(uint32_t base, uint8_t node)
{
    return (base & (uint32_t)RM_WIRE_BASE_MASK) | ((uint32_t)node & (uint32_t)RM_WIRE_NODE_MASK);
}

#ifdef __cplusplus
}
#endif
#endif
