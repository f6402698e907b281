/* Driver for bench/firmware/callgrind.sh: runs a fixed workload so callgrind can count the
 * instructions of one function (--toggle-collect) and divide by the number of calls, printed
 * here. Modes:
 *   segment  rm_model_apply: 256 channels x K iterations x 4 segments (reset, 0, A, 0)
 *   law L    rm_law_update for law L (0..3) on a mismatched plant (model gain 1.2 as plant)
 *   tick     rm_core_tick on a 256-channel node, 16 amplifiers, model plants (per segment)
 *   node N A one node of N channels and A amplifiers (0: A = N) behind the CAN glue on a simulated
 *            CAN FD bus: the port polls rm_can_poll_tx every 1 ms (each frame takes 130 us of bus
 *            time), a model plant (gain 1.2) answers every DriveSegments frame's measured
 *            segments with one Measurements frame (rm_can_handle_frame), until every channel
 *            stopped; prints the measurements (= channel iterations)
 *   idle N   the same node, every channel IDLE: one poll round (rm_can_poll_tx until nothing) per
 *            1 ms tick for 2 s; prints the ticks
 * Built with RM_MAX_CHANNELS = 1024 (rm_test_support_1024): every N up to 1024 on one binary; the
 * core's scans cover cfg.channels, not RM_MAX_CHANNELS.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "remnant/can/glue.h"
#include "support.h"

static _Alignas(8) uint8_t blob[RM_TABLE_BLOB_BYTES];
static ts_cells_t cells;
static rm_table_t tab;
static rm_model_t models[RM_MAX_CHANNELS];
static rm_can_glue_t glue;
static rm_core_t core;

static uint64_t rs = 12345;
static uint32_t rnd(void)
{
    rs ^= rs << 13;
    rs ^= rs >> 7;
    rs ^= rs << 17;
    return (uint32_t)(rs >> 32);
}

/* The bus: every frame the glue sends is 130 us (a 64-byte CAN FD frame at 1/5 Mbit/s); the plant
 * applies each drive segment and answers the measured ones of a frame at once. */
#define BUS_FRAME_US 130U
#define POLL_US 1000U /* the Linux port's default tick (remnant-node --tick-us) */

static void plant_answer(const rm_can_frame_t *f, uint32_t now, long *meas)
{
    if (rm_can_base(f->id) != RM_WIRE_DRIVE_SEGMENTS_BASE) {
        return;
    }
    rm_wire_drive_segments_t d;
    if (rm_wire_drive_segments_unpack(&d, f->data, f->len) < 0) {
        return;
    }
    rm_wire_measurements_t m;
    memset(&m, 0, sizeof m);
    m.seq = d.seq;
    for (uint8_t k = 0; k < d.count; k++) {
        const uint16_t c = d.slot[k].channel;
        rm_model_apply(&models[c], rm_volt_from_afrac(d.slot[k].voltage, tab.a_max));
        if (d.slot[k].measure) {
            m.slot[m.count].channel = c;
            m.slot[m.count].remnant = rm_model_output(&models[c]);
            m.count++;
        }
    }
    if (m.count > 0U) {
        uint8_t buf[RM_CAN_MAX_DLEN];
        const int len = rm_wire_measurements_pack(buf, sizeof buf, &m);
        if (len > 0) {
            rm_can_handle_frame(&glue, &core, now, rm_can_id(RM_WIRE_MEASUREMENTS_BASE, rm_can_node(f->id)), buf,
                                (uint8_t)len);
            *meas += m.count;
        }
    }
}

static int node_init(uint16_t channels, uint16_t amps)
{
    rm_core_config_t cfg;
    rm_core_config_default(&cfg);
    cfg.table = &tab;
    cfg.channels = channels;
    cfg.n_amp = amps;
    if (rm_core_init(&core, &cfg) != 0 || rm_can_glue_init(&glue, 1, channels, 0) != 0) return 1;
    for (uint16_t i = 0; i < channels; i++) rm_model_init(&models[i], &tab, RM_GAIN_ONE + RM_GAIN_ONE / 5, 0);
    return 0;
}

static int run_node(uint16_t channels, uint16_t amps)
{
    if (node_init(channels, amps) != 0) return 1;
    rm_target_t t[RM_MAX_CHANNELS];
    for (uint16_t i = 0; i < channels; i++) {
        t[i].channel = i;
        t[i].target = (int32_t)(rnd() % (uint32_t)(RM_Y_ONE / 2)) - RM_Y_ONE / 4;
    }
    rm_core_set_targets(&core, t, channels);
    rm_command_t c = {RM_OP_START, 0, 0, 0, 0, 0, 0};
    rm_core_command(&core, &c);
    long meas = 0, frames = 0;
    uint32_t now = 0;
    for (;;) {
        rm_can_frame_t f;
        while (rm_can_poll_tx(&glue, &core, now, &f)) {
            frames++;
            now += BUS_FRAME_US;
            plant_answer(&f, now, &meas);
        }
        rm_node_summary_t sum;
        rm_core_summary(&core, &sum);
        if ((sum.active == 0 && rm_core_dirty_count(&core) == 0) || now > 600000000U) break;
        now += POLL_US;
    }
    printf("calls %ld frames %ld sim_ms %u\n", meas, frames, (unsigned)(now / 1000U));
    return 0;
}

static int run_idle(uint16_t channels)
{
    if (node_init(channels, 8) != 0) return 1;
    long ticks = 0;
    for (uint32_t now = 0; now < 2000000U; now += 1000U) {
        rm_can_frame_t f;
        while (rm_can_poll_tx(&glue, &core, now, &f)) {
        }
        ticks++;
    }
    printf("calls %ld\n", ticks);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: callgrind_driver segment|law L|tick|node N A|idle N\n");
        return 2;
    }
    rs_plant *g = rs_plant_new_gaussian(252, 400.0, 100.0, 80.0, 150.0, 0);
    ts_cells_from_plant(&cells, g);
    rs_plant_free(g);
    ts_write_blob(&cells, 0, 0, blob);
    if (rm_table_from_blob(blob, sizeof(blob), &tab) != 0) return 1;
    if (!strcmp(argv[1], "segment")) {
        long calls = 0;
        for (int i = 0; i < 256; i++) rm_model_init(&models[i], &tab, RM_GAIN_ONE, 0);
        for (int k = 0; k < 20; k++) {
            for (int i = 0; i < 256; i++) {
                const int32_t a = (int32_t)(rnd() % (uint32_t)tab.a_max);
                rm_model_apply(&models[i], -tab.a_max);
                rm_model_apply(&models[i], 0);
                rm_model_apply(&models[i], a);
                rm_model_apply(&models[i], 0);
                calls += 4;
            }
        }
        printf("calls %ld\n", calls);
        return 0;
    }
    if (!strcmp(argv[1], "law") && argc >= 3) {
        const int law = atoi(argv[2]);
        rm_model_t m, plant;
        rm_model_init(&m, &tab, RM_GAIN_ONE, 0);
        rm_model_init(&plant, &tab, RM_GAIN_ONE + RM_GAIN_ONE / 5, 0);
        rm_law_params_t p;
        rm_law_params_default(&p);
        p.max_iter = 100;
        p.lambda = 60 * RM_GAIN_ONE;
        long calls = 0;
        for (int k = 0; k < 400; k++) {
            const int32_t target = (int32_t)(rnd() % (uint32_t)RM_Y_ONE) - RM_Y_ONE / 2;
            rm_law_state_t s;
            int32_t a;
            if (rm_law_begin(&s, (rm_law_id_t)law, &p, &m, target, &a) != 0) return 1;
            for (int it = 0; it < 100; it++) {
                /* the law's model follows the drive, as a core channel's does (scheduler.c) */
                rm_model_apply(&m, s.reset_sign * tab.a_max);
                rm_model_apply(&m, 0);
                rm_model_apply(&m, s.a);
                rm_model_apply(&m, 0);
                int32_t y;
                rm_model_rho(&plant, s.a, s.reset_sign, &y);
                rm_law_step_t st;
                rm_law_update(&s, &p, &m, y, &st);
                calls++;
                if (st.stop_reason != RM_STOP_NONE) break;
            }
        }
        printf("calls %ld\n", calls);
        return 0;
    }
    if (!strcmp(argv[1], "tick")) {
        rm_core_config_t cfg;
        rm_core_config_default(&cfg);
        cfg.table = &tab;
        cfg.channels = 256;
        cfg.n_amp = 16;
        cfg.slew = 1000;
        if (rm_core_init(&core, &cfg) != 0) return 1;
        for (int i = 0; i < 256; i++) rm_model_init(&models[i], &tab, RM_GAIN_ONE + RM_GAIN_ONE / 5, 0);
        rm_command_t c = {RM_OP_SET_TARGET_ALL, 0, 0, 0, 0, 0, RM_Y_ONE / 10};
        rm_core_command(&core, &c);
        c.opcode = RM_OP_START;
        rm_core_command(&core, &c);
        rm_segment_t segs[64];
        long segments = 0, ticks = 0;
        for (uint32_t now = 0; now < 2000000U; now += 200) {
            const int n = rm_core_tick(&core, now, segs, 64);
            ticks++;
            for (int k = 0; k < n; k++) {
                rm_model_apply(&models[segs[k].channel], segs[k].voltage);
                if (segs[k].measure) {
                    rm_core_on_measurement(&core, now, segs[k].channel, rm_model_output(&models[segs[k].channel]));
                }
            }
            segments += n;
            rm_node_summary_t sum;
            rm_core_summary(&core, &sum);
            if (sum.active == 0) break;
        }
        printf("calls %ld segments %ld\n", ticks, segments);
        return 0;
    }
    if (!strcmp(argv[1], "node") && argc >= 4) {
        const int n = atoi(argv[2]), a = atoi(argv[3]);
        if (n < 1 || n > RM_MAX_CHANNELS || a < 0 || a > n) return 2;
        return run_node((uint16_t)n, (uint16_t)(a == 0 ? n : a));
    }
    if (!strcmp(argv[1], "idle") && argc >= 3) {
        const int n = atoi(argv[2]);
        if (n < 1 || n > RM_MAX_CHANNELS) return 2;
        return run_idle((uint16_t)n);
    }
    fprintf(stderr, "unknown mode\n");
    return 2;
}
