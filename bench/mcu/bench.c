/* Instructions per channel per iteration of core + CAN glue on an emulated Cortex-M
 * (qemu-system-arm -M mps2-an500 -icount shift=0: one instruction = 1 ns of virtual time;
 * the CMSDK timer 0 at 25 MHz then ticks once per 40 instructions). Every channel of the node
 * (RM_MAX_CHANNELS of them, 8 amplifiers) converges on a toy plant (one model per channel);
 * only the node's calls (rm_can_handle_frame, rm_can_poll_tx) are timed, not the plant.
 * Printed apart: the START command (each channel's law begins: the safeguarded secant's first
 * amplitude rho^-1(target), a bisection on the model, once per target) and the iterations after
 * it. Also the idle cost: one poll of a node whose channels all hold. Key value lines:
 * bench.* with the default status policy, bench.stops_only.* with status_each_iteration = 0. */
#include <stdint.h>
#include <string.h>

#include "remnant/can/glue.h"
#include "remnant/remnant_core.h"
#include "toy_plant.h"
#include "vec_out.h"

#define TIMER0_CTRL (*(volatile uint32_t *)0x40000000U)
#define TIMER0_VALUE (*(volatile uint32_t *)0x40000004U)
#define TIMER0_RELOAD (*(volatile uint32_t *)0x40000008U)
#define INSNS_PER_TICK 40U /* 1 GHz of icount / 25 MHz timer */
#define STEP_US 100U
#define RUN_MS 20000U

static rm_core_t g_core;
static rm_can_glue_t g_glue;
static rm_model_t g_model[RM_MAX_CHANNELS];
static toy_plant_t g_plant = {.model = g_model, .channels = RM_MAX_CHANNELS};
static rm_table_t g_table;
static _Alignas(4) uint8_t g_blob[RM_TABLE_BLOB_BYTES];
static uint64_t g_ticks; /* timer ticks spent in the node */
static uint32_t g_now;

static uint32_t ticks(void) { return TIMER0_VALUE; } /* counts down */

static void node_rx(uint32_t base, const uint8_t *data, uint8_t len)
{
    const uint32_t t0 = ticks();
    (void)rm_can_handle_frame(&g_glue, &g_core, g_now, rm_can_id(base, 0), data, len);
    g_ticks += (uint32_t)(t0 - ticks());
}

static void plant(const rm_can_frame_t *f)
{
    uint8_t buf[RM_WIRE_MEASUREMENTS_LENGTH];
    if (toy_plant_frame(&g_plant, f, buf) == 1) {
        node_rx(RM_WIRE_MEASUREMENTS_BASE, buf, sizeof buf);
    }
}

static unsigned poll(void)
{
    rm_can_frame_t f;
    unsigned n = 0;
    for (;;) {
        const uint32_t t0 = ticks();
        const int r = rm_can_poll_tx(&g_glue, &g_core, g_now, &f);
        g_ticks += (uint32_t)(t0 - ticks());
        if (r != 1) {
            return n;
        }
        n++;
        if (rm_can_base(f.id) == RM_WIRE_DRIVE_SEGMENTS_BASE) {
            plant(&f);
        }
    }
}

/* One run: a fresh node (status_each_iteration = each) and plant, every channel converging;
 * prints its figures under prefix. Returns 0, or 1 if the node did not start. */
static int run(uint8_t each, const char *prefix)
{
    rm_core_config_t cfg;
    rm_node_summary_t sum;
    uint8_t buf[RM_WIRE_NODE_COMMAND_LENGTH];
    char key[64];
    rm_core_config_default(&cfg);
    cfg.table = &g_table;
    cfg.channels = RM_MAX_CHANNELS;
    cfg.slew = 4000; /* fast ramps: the node, not the ramps, sets the pace */
    cfg.status_each_iteration = each;
    if (rm_core_init(&g_core, &cfg) != 0 || rm_can_glue_init(&g_glue, 0, RM_MAX_CHANNELS, g_now) != 0) {
        return 1;
    }
    for (unsigned c = 0; c < RM_MAX_CHANNELS; c++) {
        (void)rm_model_init(&g_model[c], &g_table, 65536 - 3000 + (int32_t)(c % 64U) * 100, 0);
    }
    g_plant.measured = g_plant.segments = g_plant.faults = 0;
    g_ticks = 0;
    const rm_wire_node_command_t tgt = {.opcode = RM_OP_SET_TARGET_ALL, .seq = 1, .value = 300000};
    const rm_wire_node_command_t go = {.opcode = RM_OP_START, .seq = 2};
    (void)rm_wire_node_command_pack(buf, sizeof buf, &tgt);
    node_rx(RM_WIRE_NODE_COMMAND_BASE, buf, sizeof buf);
    (void)rm_wire_node_command_pack(buf, sizeof buf, &go);
    const uint64_t before_start = g_ticks;
    node_rx(RM_WIRE_NODE_COMMAND_BASE, buf, sizeof buf);
    const uint64_t start = (g_ticks - before_start) * INSNS_PER_TICK;
    memset(&sum, 0, sizeof sum);
    for (unsigned t = 0; t < RUN_MS * 1000U / STEP_US; t++) {
        g_now += STEP_US;
        (void)poll();
        (void)rm_core_summary(&g_core, &sum);
        if (sum.active == 0U && t > 10U) {
            break;
        }
    }
    const uint64_t busy = g_ticks * INSNS_PER_TICK;
    const uint32_t m = g_plant.measured;
#define KEY(name) (strcpy(key, prefix), strcat(key, name), key)
    vec_int(KEY("channels"), RM_MAX_CHANNELS);
    vec_int(KEY("measurements"), m);
    vec_int(KEY("holding"), sum.holding);
    vec_int(KEY("node_insns"), (int64_t)busy);
    vec_int(KEY("insns_per_channel_iteration"), m ? (int64_t)(busy / m) : -1);
    vec_int(KEY("start_insns_per_channel"), (int64_t)(start / RM_MAX_CHANNELS));
    vec_int(KEY("insns_per_channel_iteration_after_start"), m ? (int64_t)((busy - start) / m) : -1);
    /* idle: every channel holds; one poll per 1 ms tick (heartbeat excluded: between beats) */
    g_ticks = 0;
    const unsigned idle_polls = 50;
    for (unsigned i = 0; i < idle_polls; i++) {
        g_now += 1000U;
        (void)poll();
    }
    vec_int(KEY("idle_insns_per_1ms_poll"), (int64_t)(g_ticks * INSNS_PER_TICK / idle_polls));
#undef KEY
    return 0;
}

int main(void)
{
    TIMER0_RELOAD = 0xFFFFFFFFU;
    TIMER0_VALUE = 0xFFFFFFFFU;
    TIMER0_CTRL = 1U;
    (void)rm_table_build_uniform(g_blob, sizeof g_blob, 400 * RM_VOLT_ONE, &g_table);
    g_plant.a_max = g_table.a_max;
    /* the default status policy (a ChannelStatus per iteration), then stops and QUERY only */
    return run(1U, "bench.") != 0 || run(0U, "bench.stops_only.") != 0 ? 1 : 0;
}
