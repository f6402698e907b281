/* Learning each channel's curve (issue 9 item 4), through the fixed-point core: 100 channels
 * (10 cores of 10, n_amp 10), each with its own sim plant, get 5 consecutive shapes (targets
 * y_d ~ N(0.1, 0.0878), a new draw per shape) on the same mirror: the core and its models are
 * kept between shapes, so shape 2.. starts from what shape 1 taught (learn.h).
 * Rows: the model mismatches (model gain +-20 %; a plant density of another shape than the
 * model's). Updates = pulses after the first (k - 1) of the converged channels.
 * Goals (sigma 1e-4, tol 1e-3): first shape with +-20 % model gain median <= 2, max <= 4;
 * another density shape max <= 6; later shapes median 0, max <= 2.
 *
 *   learn [--seed N] [--noise S] [--shapes K] */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "support.h"

#define BATCH 10
#define CH 100

typedef struct row {
    const char *name;
    int plant_gauss, model_gauss; /* densities: 0 uniform (the paper's), 1 Gaussian */
    double model_gain;
    uint8_t law;
} row_t;

static rm_core_t cores[CH / BATCH];
static rs_plant *plants[CH];

static int cmp_int(const void *a, const void *b) { return *(const int *)a - *(const int *)b; }

static rs_plant *new_plant(int gauss)
{
    return gauss ? rs_plant_new_gaussian(1000, 400.0, 100.0, 80.0, 150.0, 0) : rs_plant_new_uniform(1000, 400.0, 0);
}

int main(int argc, char **argv)
{
    uint64_t seed = 1;
    double sigma = 1e-4;
    int shapes = 5;
    for (int i = 1; i < argc; i++) {
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(argv[i], "--seed") && v) { seed = strtoull(v, NULL, 0); i++; }
        else if (!strcmp(argv[i], "--noise") && v) { sigma = atof(v); i++; }
        else if (!strcmp(argv[i], "--shapes") && v) { shapes = atoi(v); i++; }
        else { fprintf(stderr, "usage: learn [--seed N] [--noise S] [--shapes K]\n"); return 2; }
    }
    if (shapes < 1 || shapes > 20 || sigma < 0) { fprintf(stderr, "learn: bad --shapes / --noise\n"); return 2; }
    static _Alignas(8) uint8_t blob[2][RM_TABLE_BLOB_BYTES];
    static ts_cells_t cells[2];
    static rm_table_t tables[2];
    for (int g = 0; g < 2; g++) { /* the model tables: the densities resampled to 64 levels */
        rs_plant *p = new_plant(g);
        if (!p) return 1;
        ts_cells_from_plant(&cells[g], p);
        rs_plant_free(p);
        ts_write_blob(&cells[g], 0, 0, blob[g]);
        if (rm_table_from_blob(blob[g], sizeof(blob[g]), &tables[g]) != 0) return 1;
    }
    const row_t rows[] = {
        {"safe secant, model gain 0.8", 0, 0, 0.8, RM_LAW_SAFE_SECANT},
        {"safe secant, model gain 1.2", 0, 0, 1.2, RM_LAW_SAFE_SECANT},
        {"safe secant, Gaussian plant, uniform model", 1, 0, 1.0, RM_LAW_SAFE_SECANT},
        {"safe secant, uniform plant, Gaussian model", 0, 1, 1.0, RM_LAW_SAFE_SECANT},
        {"Newton, model gain 1.2", 0, 0, 1.2, RM_LAW_NEWTON},
        {"Newton, Gaussian plant, uniform model", 1, 0, 1.0, RM_LAW_NEWTON},
    };
    printf("remnant firmware core: learning each channel's curve, %d channels, %d consecutive shapes, sigma %g, tol 1e-3, seed %llu\n",
           CH, shapes, sigma, (unsigned long long)seed);
    printf("updates = pulses after the first, converged channels; fail = not CONVERGED (cap / unreachable / fault)\n");
    printf("| case | shape | converged | fail (cap/unr) | median | mean | max |\n|---|---|---|---|---|---|---|\n");
    for (size_t r = 0; r < sizeof(rows) / sizeof(rows[0]); r++) {
        const row_t *rw = &rows[r];
        for (int k = 0; k < CH; k++) {
            plants[k] = new_plant(rw->plant_gauss);
            if (!plants[k]) return 1;
            rs_plant_set_noise(plants[k], sigma, seed * 1000003ULL + (uint64_t)k);
        }
        for (int b = 0; b < CH / BATCH; b++) {
            rm_core_config_t cfg;
            rm_core_config_default(&cfg);
            cfg.table = &tables[rw->model_gauss];
            cfg.channels = BATCH;
            cfg.n_amp = BATCH;
            cfg.slew = 200;
            cfg.timeout_us = 100000;
            if (rm_core_init(&cores[b], &cfg) != 0) return 1;
            for (uint16_t k = 0; k < BATCH; k++) {
                if (rm_core_set_channel_model(&cores[b], k, NULL, (int32_t)(rw->model_gain * RM_GAIN_ONE + 0.5), 0) != 0) return 1;
                cores[b].ch[k].lp.noise_floor = ts_qy(3 * sigma > 2e-4 ? 3 * sigma : 2e-4);
            }
            rm_command_t cmd = {RM_OP_SELECT_LAW, 0, 0, 0, rw->law, 0, 0};
            if (rm_core_command(&cores[b], &cmd) != 0) return 1;
        }
        for (int sh = 0; sh < shapes; sh++) {
            double tg[CH];
            ts_gauss_targets(tg, CH, 0.1, 0.0878, seed * 7919ULL + (uint64_t)sh);
            int upd[CH], nu = 0, cap = 0, unr = 0;
            double sum = 0;
            for (int b = 0; b < CH / BATCH; b++) {
                rm_target_t t[BATCH];
                for (int k = 0; k < BATCH; k++) {
                    t[k].channel = (uint16_t)k;
                    t[k].target = ts_qy(tg[b * BATCH + k]);
                }
                if (rm_core_set_targets(&cores[b], t, BATCH) != 0) return 1;
                rm_command_t cmd = {RM_OP_START, 0, 0, 0, 0, 0, 0};
                if (rm_core_command(&cores[b], &cmd) < 0) return 1;
                ts_bench_t tb;
                memset(&tb, 0, sizeof(tb));
                tb.core = &cores[b];
                tb.plants = &plants[b * BATCH];
                tb.dt = 250;
                tb.meas_delay = 300;
                if (ts_bench_run(&tb, 60000000U) != 0) return 1;
                for (int k = 0; k < BATCH; k++) {
                    const rm_channel_t *ch = &cores[b].ch[k];
                    if (ch->stop_reason == RM_STOP_CONVERGED) {
                        upd[nu] = ch->ls.k - 1;
                        sum += upd[nu++];
                    } else if (ch->stop_reason == RM_STOP_UNREACHABLE) {
                        unr++;
                    } else {
                        cap++;
                    }
                }
            }
            qsort(upd, (size_t)nu, sizeof(int), cmp_int);
            const double med = nu == 0 ? -1 : ((nu % 2) ? upd[nu / 2] : 0.5 * (upd[nu / 2 - 1] + upd[nu / 2]));
            printf("| %s | %d | %d | %d (%d/%d) | %.1f | %.2f | %d |\n", rw->name, sh + 1, nu, CH - nu, cap, unr, med,
                   nu ? sum / nu : -1.0, nu ? upd[nu - 1] : -1);
        }
        for (int k = 0; k < CH; k++) rs_plant_free(plants[k]);
    }
    return 0;
}
