/* remnant-node: the core + CAN glue bound to the event loop. */
#include "node.h"

#include <stdio.h>

#include "state.h"

static void on_tick(void *ctx, uint32_t now_us)
{
    /* The control work is not here: the loop flushes the transmit side after every wake-up
     * (this tick included), and rm_can_poll_tx() ticks the core (rm_core_tick) for as many
     * segments as its buffer has room for. Here: the state file, when it changed. */
    rm_node_t *n = (rm_node_t *)ctx;
    char msg[512];
    if (n->state_path == NULL || (int32_t)(now_us - n->state_next_us) < 0) {
        return;
    }
    n->state_next_us = now_us + RM_NODE_STATE_EVERY_US;
    const int r = rm_state_save(n->state_path, n, msg, sizeof msg);
    if (r < 0 && !n->state_failed) {
        fprintf(stderr, "remnant-node: %s (the node runs on, unsaved)\n", msg);
    }
    n->state_failed = r < 0;
}

static void on_rx(void *ctx, uint32_t now_us, const rm_can_frame_t *f)
{
    rm_node_t *n = (rm_node_t *)ctx;
    (void)rm_can_handle_frame(&n->glue, &n->core, now_us, f->id, f->data, f->len);
}

static int on_rx_ready(void *ctx)
{
    rm_node_t *n = (rm_node_t *)ctx;
    return rm_can_rx_ready(&n->glue);
}

static int on_poll_tx(void *ctx, uint32_t now_us, rm_can_frame_t *out)
{
    rm_node_t *n = (rm_node_t *)ctx;
    return rm_can_poll_tx(&n->glue, &n->core, now_us, out);
}

static void on_rx_dropped(void *ctx, uint32_t now_us, uint32_t n)
{
    rm_node_t *node = (rm_node_t *)ctx;
    (void)now_us;
    rm_can_note_rx_dropped(&node->glue, n);
}

static void on_stop(void *ctx, uint32_t now_us)
{
    rm_node_t *n = (rm_node_t *)ctx;
    (void)rm_can_shutdown(&n->glue, &n->core, now_us);
}

static int on_stopped(void *ctx, uint32_t now_us)
{
    rm_node_t *n = (rm_node_t *)ctx;
    (void)now_us;
    return rm_can_stopped(&n->glue);
}

rm_loop_app_t rm_node_app(rm_node_t *node)
{
    rm_loop_app_t app;
    app.ctx = node;
    app.tick = on_tick;
    app.rx = on_rx;
    app.rx_ready = on_rx_ready;
    app.poll_tx = on_poll_tx;
    app.rx_dropped = on_rx_dropped;
    app.stop = on_stop;
    app.stopped = on_stopped;
    return app;
}
