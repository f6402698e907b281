/* Convergence of the fixed-point core on the paper's plant: the sim plant (sim_c.h) plays the
 * mirror, the core (its state machine, scheduler and laws) drives it through DriveSegments and
 * gets Measurements back. 100 targets y_d ~ N(0.1, 0.0878) (seeded), tol 1e-3.
 * Iterations are counted as the study counts them: pulses applied and measured up to the first
 * |e| <= tol, the first pulse included (= the law's k, ChannelStatus.Iteration).
 *
 *   convergence [--seed N] [--noise S[,S...]] [--tol T] [--weights uniform|gaussian] [--n N]
 *               [--samples K] [--batch B] [--amps A]
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "support.h"

typedef struct row {
    const char *name;
    uint8_t law;
    double gain;       /* plant gain */
    double model_gain; /* firmware model channel gain (0: 1.0) */
    double lambda_frac; /* BASELINE: fraction of lambda_max */
} row_t;

static void usage(void)
{
    fprintf(stderr, "usage: convergence [--seed N] [--noise S[,S...]] [--tol T] [--weights uniform|gaussian]"
                    " [--n N] [--samples K] [--batch B] [--amps A]\n");
    exit(2);
}

int main(int argc, char **argv)
{
    uint64_t seed = 1;
    double tol = 1e-3;
    int weights = 0, n = 1000, samples = 100, batch = 8, amps = 4;
    double noises[8] = {0.0, 1e-4};
    int n_noise = 2;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--seed") && v) { seed = strtoull(v, NULL, 0); i++; }
        else if (!strcmp(a, "--tol") && v) { tol = atof(v); i++; }
        else if (!strcmp(a, "--n") && v) { n = atoi(v); i++; }
        else if (!strcmp(a, "--samples") && v) { samples = atoi(v); i++; }
        else if (!strcmp(a, "--batch") && v) { batch = atoi(v); i++; }
        else if (!strcmp(a, "--amps") && v) { amps = atoi(v); i++; }
        else if (!strcmp(a, "--weights") && v) {
            if (!strcmp(v, "uniform")) weights = 0;
            else if (!strcmp(v, "gaussian")) weights = 1;
            else usage();
            i++;
        } else if (!strcmp(a, "--noise") && v) {
            n_noise = 0;
            char buf[256];
            strncpy(buf, v, sizeof(buf) - 1);
            buf[sizeof(buf) - 1] = 0;
            for (char *tok = strtok(buf, ","); tok && n_noise < 8; tok = strtok(NULL, ",")) noises[n_noise++] = atof(tok);
            i++;
        } else usage();
    }
    if (samples < 1 || samples > 1024 || n < 2) usage();
    double targets[1024];
    ts_gauss_targets(targets, samples, 0.1, 0.0878, seed);

    /* lambda_max = 2 / max rho' of the (gain 1) model */
    ts_campaign_t c;
    memset(&c, 0, sizeof(c));
    c.weights = weights;
    c.n = n;
    c.a_max = 400.0;
    c.targets = targets;
    c.n_targets = samples;
    c.batch = batch;
    c.n_amp = amps;
    c.seed = seed;
    double max_slope = 0;
    {
        static _Alignas(8) uint8_t blob[RM_TABLE_BLOB_BYTES];
        static ts_cells_t cells;
        rs_plant *p = weights ? rs_plant_new_gaussian(n, 400.0, 100.0, 80.0, 150.0, 0) : rs_plant_new_uniform(n, 400.0, 0);
        if (!p) { fprintf(stderr, "cannot build the plant\n"); return 1; }
        ts_cells_from_plant(&cells, p);
        rs_plant_free(p);
        ts_write_blob(&cells, 0, 0, blob);
        rm_table_t t;
        rm_model_t m;
        rm_table_from_blob(blob, sizeof(blob), &t);
        rm_model_init(&m, &t, RM_GAIN_ONE, 0);
        for (int32_t a = 0; a < t.a_max; a += RM_VOLT_ONE / 4) {
            int32_t s;
            rm_model_drho(&m, a, -1, &s);
            if ((double)s / (1 << RM_SLOPE_FRAC_BITS) > max_slope) max_slope = (double)s / (1 << RM_SLOPE_FRAC_BITS);
        }
    }
    const double lam_max = 2.0 / max_slope;
    const row_t rows[] = {
        {"safe secant (fixed point, default)", RM_LAW_SAFE_SECANT, 1.0, 0, 0},
        {"safe secant, plant gain 0.8 (-20 %)", RM_LAW_SAFE_SECANT, 0.8, 0, 0},
        {"safe secant, plant gain 1.2 (+20 %)", RM_LAW_SAFE_SECANT, 1.2, 0, 0},
        {"safe secant, model gain 0.8 (-20 %)", RM_LAW_SAFE_SECANT, 1.0, 0.8, 0},
        {"safe secant, model gain 1.2 (+20 %)", RM_LAW_SAFE_SECANT, 1.0, 1.2, 0},
        {"paper secant A0=50 V A1=100 V", RM_LAW_SECANT, 1.0, 0, 0},
        {"Newton (model slope) A0=50 V", RM_LAW_NEWTON, 1.0, 0, 0},
        {"Newton, plant gain 1.2", RM_LAW_NEWTON, 1.2, 0, 0},
        {"baseline lambda=0.10 lambda_max", RM_LAW_BASELINE, 1.0, 0, 0.10},
        {"baseline lambda=0.25 lambda_max", RM_LAW_BASELINE, 1.0, 0, 0.25},
        {"baseline lambda=0.45 lambda_max", RM_LAW_BASELINE, 1.0, 0, 0.45},
    };
    printf("remnant firmware core: convergence on the %s plant (n = %d, A_max = 400 V), %d targets y_d ~ N(0.1, 0.0878), seed %llu\n",
           weights ? "gaussian" : "uniform", n, samples, (unsigned long long)seed);
    printf("model: the plant's weights resampled to %d levels (fixed point, Q formats of fixed.h); %d channels in parallel, %d amplifiers\n",
           RM_MODEL_LEVELS, batch, amps);
    printf("tol = %g; iterations = pulses applied and measured up to the first |e| <= tol, the first pulse counts\n"
           "(as in the study and ChannelStatus.Iteration); lambda_max = 2 / max rho' = %.1f V\n", tol, lam_max);
    int rc = 0;
    for (int ni = 0; ni < n_noise; ni++) {
        const double sigma = noises[ni];
        printf("\nsensor noise sigma = %g%s\n", sigma, sigma > 0 ? " (safe secant noise floor 3 sigma)" : "");
        printf("| %-36s | conv | fail (cap/unr/flt) | truly unreachable | median | mean | max | min |\n", "law");
        printf("|%s|------|--------------------|-------------------|--------|------|-----|-----|\n", "--------------------------------------");
        for (size_t k = 0; k < sizeof(rows) / sizeof(rows[0]); k++) {
            c.law = rows[k].law;
            c.plant_gain = rows[k].gain;
            c.model_gain = rows[k].model_gain;
            c.sigma = sigma;
            rm_law_params_default(&c.lp);
            c.lp.tol = ts_qy(tol);
            c.lp.reengage = ts_qy(2 * tol);
            c.lp.noise_floor = ts_qy(sigma > 0 ? 3 * sigma : 2e-4);
            c.lp.max_iter = 100;
            if (rows[k].law == RM_LAW_BASELINE) c.lp.lambda = (int32_t)(rows[k].lambda_frac * lam_max * RM_GAIN_ONE + 0.5);
            static ts_result_t r;
            const int e = ts_campaign_run(&c, &r);
            if (e != 0) {
                fprintf(stderr, "campaign failed: %d\n", e);
                return 1;
            }
            char fail[32];
            snprintf(fail, sizeof(fail), "%d (%d/%d/%d)", samples - r.converged, r.cap, r.unreachable, r.fault + r.other);
            printf("| %-36s | %4d | %-18s | %17d | %6.1f | %4.2f | %3d | %3d |\n", rows[k].name, r.converged, fail,
                   r.truly_unreachable, r.median, r.mean, r.max, r.min);
            if (r.max_abs_v > RM_VOLTS(400)) {
                printf("!! a segment left +-A_max\n");
                rc = 1;
            }
        }
    }
    printf("\nmedian/mean/max/min over the converged targets. truly unreachable = failed targets for which no amplitude of\n"
           "the plant (with its gain) gives |rho - y_d| <= tol: the n = 1000 plant's remnant levels are 2/1000 * gain apart,\n"
           "so with gain 1.2 (spacing 2.4e-3 > 2 tol) about 17 %% of the targets cannot be met within tol = 1e-3.\n"
           "plant gain g: the sim plant's output is scaled by g (rs_plant_set_gain), the model is the unscaled weights;\n"
           "model gain g: the plant is the paper's, the firmware model's channel gain is g (same mismatch, seen from the model).\n");
    printf("goal (safe secant with a +-20 %% mismatched model): median <= 3, max <= 5 iterations, 0 failures\n");
    return rc;
}
