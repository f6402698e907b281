/* remnant CAN glue: authenticated commands (SecuredCommand, SecuredTargets; AUTOSAR SecOC
 * style): the key, the truncated CMAC check and the freshness counter. See glue.h and
 * docs/security.md. */
#include <string.h>

#include "glue_internal.h"

int rm_can_op_safe(uint8_t opcode)
{
    return opcode == RM_OP_QUERY || opcode == RM_OP_GET_PARAM || opcode == RM_OP_ABORT || opcode == RM_OP_STOP;
}

void rm_can_set_key(rm_can_glue_t *g, const uint8_t *key)
{
    if (g == NULL) {
        return;
    }
    g->auth_on = key != NULL ? 1U : 0U;
    g->freshness = 0;
    if (key != NULL) {
        rm_cmac_init(&g->key, key);
    } else {
        memset(&g->key, 0, sizeof g->key);
    }
}

int rm_can_auth_check(rm_can_glue_t *g, uint32_t id, const uint8_t *frame, uint8_t len, uint32_t mac,
                      uint32_t freshness)
{
    uint8_t msg[2U + RM_CAN_MAX_DLEN];
    const uint8_t want[4] = {(uint8_t)mac, (uint8_t)(mac >> 8), (uint8_t)(mac >> 16), (uint8_t)(mac >> 24)};
    if (!g->auth_on || len > RM_CAN_MAX_DLEN) {
        g->count.rx_unauthenticated++;
        return -RM_CAN_ERR_BAD_MAC; /* no key: nothing verifies */
    }
    msg[0] = (uint8_t)id;
    msg[1] = (uint8_t)(id >> 8);
    memcpy(&msg[2], frame, len);
    if (!rm_cmac_check(&g->key, msg, 2U + (size_t)len, want, sizeof want)) {
        g->count.rx_unauthenticated++;
        return -RM_CAN_ERR_BAD_MAC;
    }
    if (freshness <= g->freshness) { /* checked after the MAC: a forger cannot move the counter */
        g->count.rx_unauthenticated++;
        return -RM_CAN_ERR_REPLAYED;
    }
    g->freshness = freshness;
    return 0;
}

uint32_t rm_can_freshness(const rm_can_glue_t *g) { return g != NULL ? g->freshness : 0U; }

void rm_can_restore_freshness(rm_can_glue_t *g, uint32_t freshness)
{
    if (g != NULL && freshness > g->freshness) {
        g->freshness = freshness; /* only forward: a restored counter never reopens replays */
    }
}
