/* remnant-node: the core + CAN glue bound to the event loop (rm_loop_app_t). */
#ifndef REMNANT_PORT_LINUX_NODE_H
#define REMNANT_PORT_LINUX_NODE_H

#include "loop.h"
#include "remnant/can/glue.h"
#include "remnant/core.h"

typedef struct rm_node {
    rm_core_t core;
    rm_can_glue_t glue;
} rm_node_t;

/* The loop callbacks for node (ctx = node). */
rm_loop_app_t rm_node_app(rm_node_t *node);

#endif
