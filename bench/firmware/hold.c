/* Holding a shape under noise, through the fixed-point core (issue 9 item 3): every law,
 * 100 targets y_d ~ N(0.1, 0.0878) (seeded) on the paper's uniform plant (n = 1000, the model
 * its weights at 64 levels), each converged channel then gets 100 hold readings (noisy: the
 * sensor's sigma; the law's noise floor is 3 sigma, so the hold's sigma is the true one), each
 * asked for with rm_core_verify (a measure-only segment at 0 V). A re-engaged channel is driven
 * (pulses measured) before the next reading.
 * Printed per law and sigma: converged, re-engagements, pulses while holding, max true |e| over
 * every hold reading (the plant's noise-free remnant), the largest move of the true remnant by
 * one pulse while holding. Goals: max true |e| <= 2.5e-3 (sigma 1e-3), <= 1.2e-3 (sigma 1e-4);
 * no pulse moves the true remnant by more than 2 tol + 3 sigma.
 *
 *   hold [--seed N] [--readings R] [--samples K]
 * Exit 1 when a goal is missed (the figures say which). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "support.h"

#define BATCH 10

typedef struct hold_stats {
    int converged, reengaged, pulses;
    double max_true_e, max_move;
} hold_stats_t;

static rm_core_t core;
static rm_table_t table;
static rs_plant *plants[BATCH];
static double y_true_last[BATCH];
static int moved[BATCH]; /* a segment away from 0 V since the last measured one: a pulse */
static double targets_y[BATCH];

/* Drive until every channel rests; each measured pulse's true remnant is compared with the
 * channel's previous one (moves while holding). */
static int drive(uint32_t *now, hold_stats_t *st, int holding)
{
    rm_segment_t segs[64];
    for (int guard = 0; guard < 400000; guard++) {
        const int n = rm_core_tick(&core, *now, segs, 64);
        if (n < 0) return n;
        for (int k = 0; k < n; k++) {
            const uint16_t c = segs[k].channel;
            rs_plant_apply(plants[c], ts_v(segs[k].voltage));
            moved[c] |= segs[k].voltage != 0;
            if (segs[k].measure) {
                const double yt = rs_plant_output(plants[c]);
                if (holding && moved[c]) {
                    st->pulses++;
                    const double mv = fabs(yt - y_true_last[c]);
                    if (mv > st->max_move) st->max_move = mv;
                }
                if (holding && moved[c] && core.ch[c].ls.k == 1) st->reengaged++; /* its first pulse */
                moved[c] = 0;
                y_true_last[c] = yt;
                int32_t q = ts_qy(rs_plant_measure(plants[c]));
                if (q <= RM_Y_WIRE_MIN) q = RM_Y_WIRE_MIN + 1;
                if (q > RM_Y_WIRE_MAX) q = RM_Y_WIRE_MAX;
                rm_core_on_measurement(&core, *now + 300U, c, q);
            }
        }
        *now += 250U;
        int busy = 0;
        for (uint16_t i = 0; i < core.cfg.channels; i++) {
            const uint8_t s = core.ch[i].state;
            if ((s != RM_STATE_HOLD && s != RM_STATE_IDLE && s != RM_STATE_FAULT) || (core.ch[i].flags & 0x05U)) busy = 1;
        }
        if (!busy) return 0;
    }
    return -100;
}

static int run(uint8_t law, double sigma, const double *targets, int samples, int readings, uint64_t seed,
               double lam, hold_stats_t *st)
{
    memset(st, 0, sizeof(*st));
    for (int t0 = 0; t0 < samples; t0 += BATCH) {
        const int nb = samples - t0 < BATCH ? samples - t0 : BATCH;
        rm_core_config_t cfg;
        rm_core_config_default(&cfg);
        cfg.table = &table;
        cfg.channels = (uint16_t)nb;
        cfg.n_amp = (uint16_t)nb;
        cfg.slew = 200;
        cfg.timeout_us = 100000;
        if (rm_core_init(&core, &cfg) != 0) return -1;
        rm_target_t tg[BATCH];
        for (int k = 0; k < nb; k++) {
            rm_law_params_default(&core.ch[k].lp);
            core.ch[k].lp.noise_floor = ts_qy(3 * sigma);
            core.ch[k].lp.max_iter = 100;
            if (law == RM_LAW_BASELINE) core.ch[k].lp.lambda = (int32_t)(lam * RM_GAIN_ONE + 0.5);
            rs_plant_set_noise(plants[k], sigma, seed * 1000003ULL + (uint64_t)(t0 + k));
            rs_plant_set_negative_saturation(plants[k]);
            tg[k].channel = (uint16_t)k;
            tg[k].target = ts_qy(targets[t0 + k]);
            targets_y[k] = targets[t0 + k];
        }
        rm_command_t cmd = {RM_OP_SELECT_LAW, 0, 0, 0, law, 0, 0};
        if (rm_core_command(&core, &cmd) != 0 || rm_core_set_targets(&core, tg, (size_t)nb) != 0) return -2;
        cmd.opcode = RM_OP_START;
        if (rm_core_command(&core, &cmd) != 0) return -3;
        uint32_t now = 0;
        if (drive(&now, st, 0) != 0) return -4;
        for (int k = 0; k < nb; k++) st->converged += core.ch[k].stop_reason == RM_STOP_CONVERGED;
        for (int r = 0; r < readings; r++) {
            for (uint16_t k = 0; k < nb; k++) {
                if (core.ch[k].state != RM_STATE_HOLD || core.ch[k].stop_reason != RM_STOP_CONVERGED) continue;
                const double te = fabs(rs_plant_output(plants[k]) - targets_y[k]);
                if (te > st->max_true_e) st->max_true_e = te;
                /* issue 10: a HOLD reading is acted on only when the node asks: a verify, whose
                 * measure-only segment drive() answers */
                if (rm_core_verify(&core, k, 1) != 1) return -5;
            }
            if (drive(&now, st, 1) != 0) return -6;
        }
    }
    return 0;
}

int main(int argc, char **argv)
{
    uint64_t seed = 1;
    int readings = 100, samples = 100;
    for (int i = 1; i < argc; i++) {
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(argv[i], "--seed") && v) { seed = strtoull(v, NULL, 0); i++; }
        else if (!strcmp(argv[i], "--readings") && v) { readings = atoi(v); i++; }
        else if (!strcmp(argv[i], "--samples") && v) { samples = atoi(v); i++; }
        else { fprintf(stderr, "usage: hold [--seed N] [--readings R] [--samples K]\n"); return 2; }
    }
    if (samples < 1 || samples > 1024 || readings < 0) { fprintf(stderr, "hold: bad --samples / --readings\n"); return 2; }
    static double targets[1024];
    ts_gauss_targets(targets, samples, 0.1, 0.0878, seed);
    static _Alignas(8) uint8_t blob[RM_TABLE_BLOB_BYTES];
    static ts_cells_t cells;
    rs_plant *p0 = rs_plant_new_uniform(1000, 400.0, 0);
    if (!p0) return 1;
    ts_cells_from_plant(&cells, p0);
    rs_plant_free(p0);
    ts_write_blob(&cells, 0, 0, blob);
    if (rm_table_from_blob(blob, sizeof(blob), &table) != 0) return 1;
    for (int k = 0; k < BATCH; k++) plants[k] = rs_plant_new_uniform(1000, 400.0, 0);
    const double lam = 0.45 * 2.0 / ts_model_max_slope(&table);
    const char *names[] = {"baseline 0.45 lambda_max", "Newton", "paper secant", "safe secant"};
    const double sigmas[] = {1e-3, 1e-4};
    const double goal_e[] = {2.5e-3, 1.2e-3};
    const double tol = 1e-3;
    printf("remnant firmware core: holding under noise, uniform plant n = 1000, %d targets x %d hold readings, seed %llu, tol %g\n",
           samples, readings, (unsigned long long)seed, tol);
    printf("| law | sigma | converged | re-engaged | pulses holding | max true abs(e) | goal | max move / pulse | goal 2tol+3sigma |\n");
    printf("|---|---|---|---|---|---|---|---|---|\n");
    int rc = 0;
    for (int si = 0; si < 2; si++) {
        for (uint8_t law = 0; law < RM_LAW_COUNT; law++) {
            hold_stats_t st;
            const int e = run(law, sigmas[si], targets, samples, readings, seed, lam, &st);
            if (e != 0) { fprintf(stderr, "hold: run failed (%d)\n", e); return 1; }
            const double gm = 2 * tol + 3 * sigmas[si];
            printf("| %s | %g | %d | %d | %d | %.3e | %g | %.3e | %.1e |\n", names[law], sigmas[si], st.converged, st.reengaged,
                   st.pulses, st.max_true_e, goal_e[si], st.max_move, gm);
            if (st.max_true_e > goal_e[si] || st.max_move > gm) rc = 1;
        }
    }
    for (int k = 0; k < BATCH; k++) rs_plant_free(plants[k]);
    return rc;
}
