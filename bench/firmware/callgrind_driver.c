/* Driver for bench/firmware/callgrind.sh: runs a fixed workload so callgrind can count the
 * instructions of one function (--toggle-collect) and divide by the number of calls, printed
 * here. Modes:
 *   segment  rm_model_apply: 256 channels x K iterations x 4 segments (reset, 0, A, 0)
 *   law L    rm_law_update for law L (0..3) on a mismatched plant (model gain 1.2 as plant)
 *   tick     rm_core_tick on a 256-channel node, 16 amplifiers, model plants (per segment)
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "support.h"

static _Alignas(8) uint8_t blob[RM_TABLE_BLOB_BYTES];
static ts_cells_t cells;
static rm_table_t tab;
static rm_model_t models[256];
static rm_core_t core;

static uint64_t rs = 12345;
static uint32_t rnd(void)
{
    rs ^= rs << 13;
    rs ^= rs >> 7;
    rs ^= rs << 17;
    return (uint32_t)(rs >> 32);
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: callgrind_driver segment|law L|tick\n");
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
    fprintf(stderr, "unknown mode\n");
    return 2;
}
