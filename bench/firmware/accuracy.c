/* Fixed-point model vs its exact double-precision reference (same 64-level piecewise-constant
 * cell density; support.c) over random input histories, on the uniform and the Gaussian table;
 * plus RAM per channel and table bytes.
 *   accuracy [--histories N] [--steps K] [--seed S] */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "support.h"

static uint64_t rs = 1;
static double urand(void)
{
    uint64_t z = (rs += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    z ^= z >> 31;
    return (double)(z >> 11) / 9007199254740992.0;
}

int main(int argc, char **argv)
{
    int histories = 200, steps = 40;
    for (int i = 1; i + 1 < argc; i += 2) {
        if (!strcmp(argv[i], "--histories")) histories = atoi(argv[i + 1]);
        else if (!strcmp(argv[i], "--steps")) steps = atoi(argv[i + 1]);
        else if (!strcmp(argv[i], "--seed")) rs = strtoull(argv[i + 1], NULL, 0);
        else { fprintf(stderr, "usage: accuracy [--histories N] [--steps K] [--seed S]\n"); return 2; }
    }
    static _Alignas(8) uint8_t blob[RM_TABLE_BLOB_BYTES];
    static ts_cells_t cells;
    printf("remnant firmware core: fixed-point model vs double reference (%d levels, A_max = 400 V)\n", RM_MODEL_LEVELS);
    printf("%d random histories x %d steps per table (uniform inputs and decaying oscillations); outputs in [-1, 1],\n"
           "full scale = 2 (normalized units)\n\n", histories, steps);
    printf("| table    | max abs error | mean abs error | max error / full scale | max rho error | histories cut at a merge |\n");
    printf("|----------|---------------|----------------|------------------------|---------------|--------------------------|\n");
    for (int w = 0; w < 2; w++) {
        if (w == 0) {
            ts_cells_uniform(&cells, 400.0);
        } else {
            rs_plant *g = rs_plant_new_gaussian(1000, 400.0, 100.0, 80.0, 150.0, 0);
            ts_cells_from_plant(&cells, g);
            rs_plant_free(g);
        }
        ts_write_blob(&cells, 0, 0, blob);
        rm_table_t t;
        if (rm_table_from_blob(blob, sizeof(blob), &t) != 0) return 1;
        double mx = 0, sum = 0;
        long cnt = 0;
        int merged = 0; /* histories cut at their first merge */
        for (int h = 0; h < histories; h++) {
            rm_model_t m;
            static ts_ref_t r;
            rm_model_init(&m, &t, RM_GAIN_ONE, 0);
            ts_ref_init(&r, &cells);
            double amp = 400.0;
            for (int k = 0; k < steps; k++) {
                const double u = (h % 2 == 0) ? (2 * urand() - 1) * 400.0 : ((k % 2) ? amp : -amp) * (0.6 + 0.4 * urand());
                amp *= 0.9;
                const int32_t q = ts_qv(u);
                rm_model_apply(&m, q);
                ts_ref_apply(&r, ts_v(q));
                if (m.merges) { merged++; break; } /* merged histories are measured separately (test_model) */
                const double e = fabs(ts_y(rm_model_output(&m)) - ts_ref_output(&r) * (double)t.gain / RM_GAIN_ONE);
                if (e > mx) mx = e;
                sum += e;
                cnt++;
            }
        }
        double rmx = 0;
        rm_model_t m;
        rm_model_init(&m, &t, RM_GAIN_ONE, 0);
        for (int s = -1; s <= 1; s += 2) {
            for (int k = 0; k <= 400; k++) {
                const int32_t a = ts_qv(-s * 400.0 * k / 400.0 * 0.999);
                int32_t y;
                rm_model_rho(&m, a, s, &y);
                const double e = fabs(ts_y(y) - ts_ref_rho(&cells, ts_v(a), s));
                if (e > rmx) rmx = e;
            }
        }
        printf("| %-8s | %13.3g | %14.3g | %22.3g | %13.3g | %24d |\n", w ? "gaussian" : "uniform", mx, sum / (double)cnt,
               mx / 2.0, rmx, merged);
    }
    printf("\n(a history is compared up to its first merge of the extremum stack, RM_MODEL_DEPTH points; the\n"
           " merge error has its own exact bound, see model.h and test_model.c)\ngoal: max error <= 1e-4 of full scale\n\n");
    printf("memory (RM_MODEL_LEVELS = %d, RM_MODEL_DEPTH = %d, RM_MAX_CHANNELS = %d):\n", RM_MODEL_LEVELS, RM_MODEL_DEPTH,
           RM_MAX_CHANNELS);
    printf("| item                                   | bytes  |\n|----------------------------------------|--------|\n");
    printf("| per channel: rm_channel_t (all state)  | %6zu |\n", sizeof(rm_channel_t));
    printf("|   of which rm_model_t (extrema stack)  | %6zu |\n", sizeof(rm_model_t));
    printf("|   of which rm_law_state_t              | %6zu |\n", sizeof(rm_law_state_t));
    printf("|   of which rm_law_params_t             | %6zu |\n", sizeof(rm_law_params_t));
    printf("| node: rm_core_t (%4d channels)        | %6zu |\n", RM_MAX_CHANNELS, sizeof(rm_core_t));
    printf("| table view rm_table_t (RAM or flash)   | %6zu |\n", sizeof(rm_table_t));
    printf("| table blob (flash; header + payload)   | %6zu |\n", (size_t)RM_TABLE_BLOB_BYTES);
    printf("|   Everett payload (n(n+1)/2 x int32)   | %6zu |\n", (size_t)RM_TABLE_PAYLOAD_BYTES);
    printf("\ngoal: <= 256 bytes per channel\n");
    return 0;
}
