/* STM32H7 FDCAN port: the main loop. It is the template's (firmware/port/template: passes of
 * rm_port_service), plus the local amplifiers and sensors (PORT_HAS_AMPLIFIERS): each
 * DriveSegments frame the glue hands out is applied to the DACs as well as sent (on_take), and
 * the measured segments are answered, once their ramps have ended, with a Measurements frame
 * into rm_can_handle_frame (local_rx). */
#include <stddef.h>
#include <stdint.h>

#include "port_hw.h"
#include "port_stm32h7.h"

/* ---- node configuration: FILL IN (or read from option bytes / DIP switches) */
#ifndef PORT_NODE
#define PORT_NODE 0U
#endif
#ifndef PORT_CHANNELS
#define PORT_CHANNELS RM_MAX_CHANNELS
#endif
#ifndef PORT_AMPLIFIERS
#define PORT_AMPLIFIERS 8U
#endif
/* 1: without a valid table in the flash slot, run on the built-in uniform table (bring-up;
 * costs RM_TABLE_BLOB_BYTES of RAM); 0: refuse to start (HV off) - a mirror is not driven on
 * a model it was not identified with. */
#ifndef PORT_BUILTIN_TABLE
#define PORT_BUILTIN_TABLE 0
#endif
#define PORT_DEFAULT_A_MAX_V 400       /* A_max of the built-in table */
#define PORT_STOP_GRACE_US 5000000U    /* give up the ramp-down after 5 s */

static rm_core_t g_core;
static rm_can_glue_t g_glue;
static rm_table_t g_table;               /* the core keeps a pointer to it */
#if PORT_BUILTIN_TABLE
static _Alignas(4) uint8_t g_builtin_table[RM_TABLE_BLOB_BYTES];
#endif

static int load_table(void)
{
    size_t len = 0;
    const uint8_t *blob = rm_port_table_blob(&len);
    if (blob != NULL) {
        return rm_table_from_blob(blob, len, &g_table);
    }
#if PORT_BUILTIN_TABLE
    return rm_table_build_uniform(g_builtin_table, sizeof g_builtin_table, PORT_DEFAULT_A_MAX_V * RM_VOLT_ONE,
                                  &g_table);
#else
    return -RM_ERR_INVALID_ARGUMENT; /* no table: the node does not start */
#endif
}

static int start(void)
{
    rm_core_config_t cfg;
    uint32_t ids[RM_CAN_RX_IDS];
    int r = load_table();
    if (r != 0) {
        return r;
    }
    rm_core_config_default(&cfg);
    cfg.table = &g_table;
    cfg.channels = PORT_CHANNELS;
    cfg.n_amp = PORT_AMPLIFIERS;
    if ((r = rm_core_init(&g_core, &cfg)) != 0 ||
        (r = rm_can_glue_init(&g_glue, PORT_NODE, PORT_CHANNELS, rm_port_now_us())) != 0) {
        return r;
    }
    port_amp_set_range(g_table.a_max);
    return rm_port_can_open(ids, rm_can_rx_ids(&g_glue, ids, sizeof ids / sizeof ids[0]));
}

/* The local sensors' Measurements, with this node's identifier. */
static int local_rx(uint32_t now_us, rm_can_frame_t *frame)
{
    if (port_local_measurements(now_us, frame) != 1) {
        return 0;
    }
    frame->id = rm_can_id(frame->id, PORT_NODE);
    return 1;
}

int main(void)
{
    static rm_port_service_t loop = {.core = &g_core,
                                     .glue = &g_glue,
                                     .stop_grace_us = PORT_STOP_GRACE_US,
                                     .local_rx = local_rx,
                                     .on_take = port_local_drive}; /* the DACs follow each frame */

    port_init();
    if (start() != 0) {
        port_hw_hv_enable(0);
        for (;;) {
            port_hw_wait_for_interrupt(); /* FILL IN: signal the fault (LED, error register) */
        }
    }
    port_hw_hv_enable(PORT_HAS_AMPLIFIERS);
    for (;;) {
        const uint32_t now = rm_port_now_us();
        const int r = rm_port_service(&loop, now);
        if (r == RM_PORT_STOPPED) {
            port_hw_hv_enable(0); /* every channel is at 0 V */
            for (;;) {
                port_hw_wait_for_interrupt();
            }
        }
        if (r == RM_PORT_STOP_LATE) {
            port_hw_hv_enable(0); /* the ramp-down did not finish: cut the HV supply */
        }
        rm_port_sleep_us(rm_port_service_idle_us(&loop, now));
    }
}
