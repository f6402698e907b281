/* remnant-node: the core + CAN glue bound to the event loop (rm_loop_app_t). */
#ifndef REMNANT_PORT_LINUX_NODE_H
#define REMNANT_PORT_LINUX_NODE_H

#include "loop.h"
#include "remnant/can/glue.h"
#include "remnant/core.h"

typedef struct rm_node {
    rm_core_t core;
    rm_can_glue_t glue;
    const char *state_path;  /* --state FILE, or NULL */
    uint32_t state_next_us;  /* next check for a changed state */
    int state_failed;        /* the last write failed (reported once) */
} rm_node_t;

#define RM_NODE_STATE_EVERY_US 200000U /* how often a changed state is written */

/* The loop callbacks for node (ctx = node). */
rm_loop_app_t rm_node_app(rm_node_t *node);

#endif
