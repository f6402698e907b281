/* Test support for the firmware core tests and benchmarks: a C blob writer, a double-precision
 * reference of the continuous cell-density model, and a plant harness that plays the sim plant
 * (sim_c.h) against the segments the core emits. Test code: floating point is fine here. */
#ifndef RM_TEST_SUPPORT_H
#define RM_TEST_SUPPORT_H
#include <stddef.h>
#include <stdint.h>
#include "remnant/remnant_core.h"
#include "remnant/sim_c.h"

#define TS_N RM_MODEL_LEVELS
#define TS_CELLS (TS_N - 1)

/* Cell masses of the coarse grid: cells[p * TS_CELLS + q], alpha cell p, beta cell q <= p. */
typedef struct ts_cells {
    double m[TS_CELLS * TS_CELLS];
    double a_max;
} ts_cells_t;

void ts_cells_uniform(ts_cells_t *c, double a_max);
/* Mass-conserving resampling of a sim plant's weights onto the coarse cells (by threshold). */
void ts_cells_from_plant(ts_cells_t *c, const rs_plant *p);
double ts_cells_total(const ts_cells_t *c);
/* Weight matrix for a sim plant with n_f = TS_CELLS * m relays per axis (centre thresholds),
 * each coarse cell's mass spread evenly over the relays inside it. out: n_f * n_f. */
void ts_fine_weights(const ts_cells_t *c, int m, double *out);

/* Node Everett values F[i][j] (double) from cell masses; F is TS_N * TS_N. */
void ts_everett_nodes(const ts_cells_t *c, double *F);
/* Write a valid blob (RM_TABLE_BLOB_BYTES) for the cells, normalized to total 1 with the total
 * as table gain (or the given gain if gain_override > 0). buf must be 4-byte aligned. */
void ts_write_blob(const ts_cells_t *c, double gain_override, double offset, uint8_t *buf);
/* Recompute the CRC of a (modified) blob. */
void ts_fix_crc(uint8_t *buf, size_t len);

/* Double reference of the firmware model: exact Everett of the piecewise-constant density by
 * summing cell overlaps; the extremum sequence kept naively. */
typedef struct ts_ref {
    const ts_cells_t *c;
    double pts[4096];
    int n;
} ts_ref_t;
double ts_ref_everett(const ts_cells_t *c, double a, double b);
void ts_ref_init(ts_ref_t *r, const ts_cells_t *c);
void ts_ref_apply(ts_ref_t *r, double u);
double ts_ref_output(const ts_ref_t *r);
double ts_ref_rho(const ts_cells_t *c, double A, int reset_sign);

/* Format conversions. */
static inline double ts_v(int32_t q) { return (double)q / RM_VOLT_ONE; }
static inline double ts_y(int32_t q) { return (double)q / RM_Y_ONE; }
int32_t ts_qv(double v);
int32_t ts_qy(double y);

/* A harness: one core + one sim plant per channel. */
typedef struct ts_bench {
    rm_core_t *core;
    rs_plant **plants; /* per channel */
    uint32_t now;
    uint32_t dt;
    uint32_t meas_delay; /* sensor latency */
    long segments, measurements;
    /* pending measurements (channel, due time) */
    int pend_n;
    uint16_t pend_ch[1024];
    uint32_t pend_t[1024];
    int32_t pend_y[1024];
    int drop_measurements; /* 1: never deliver (timeouts) */
    int32_t max_abs_v;     /* largest |voltage| emitted */
} ts_bench_t;

/* One tick: deliver due measurements, tick the core, apply the segments to the plants. */
int ts_bench_step(ts_bench_t *b);
/* Run until every channel in [0, channels) is in HOLD/IDLE/FAULT or max_us passes. */
int ts_bench_run(ts_bench_t *b, uint32_t max_us);

#endif

/* A campaign: n_targets targets, each on its own channel (batches of `batch` channels run in
 * parallel through one core, n_amp amplifiers), every channel with its own sim plant. The
 * core's model is the plant's weights resampled to the firmware grid (before gain/noise). */
typedef struct ts_campaign {
    int weights;        /* 0 uniform, 1 gaussian (mu 100, s_w 80, s_c 150) */
    int n;              /* plant relays per axis */
    double a_max;
    double plant_gain;  /* plant output gain (model mismatch) */
    double model_gain;  /* the firmware model's channel gain (0 = 1.0: model = plant weights) */
    double sigma;       /* sensor noise */
    uint64_t seed;
    uint8_t law;
    rm_law_params_t lp; /* law parameters */
    double lambda_frac; /* > 0: BASELINE lambda = lambda_frac * 2 / max rho' of the model */
    const double *targets;
    int n_targets;
    int batch, n_amp;
} ts_campaign_t;

typedef struct ts_result {
    int converged, cap, unreachable, fault, other;
    int truly_unreachable; /* failed targets whose nearest reachable level (scan of the plant's
                              remnant curve, both reset signs, 0.05 V steps) is farther than tol */
    int side_unreachable;  /* failed targets with no level within tol on the reset -1 side */
    int iterations[1024]; /* per target: pulses applied and measured up to the first |e| <= tol, the
                             first pulse counts (the study's count, = the law's k; -1: failed) */
    uint8_t stop[1024];
    double median, mean;
    int max, min;
    long segments;
    int32_t max_abs_v;
} ts_result_t;

int ts_campaign_run(const ts_campaign_t *c, ts_result_t *r);
/* Largest model slope rho'(A) over the -1 side, per volt. */
double ts_model_max_slope(const rm_table_t *t);
/* Targets y_d ~ N(mean, sd) from a seeded generator. */
void ts_gauss_targets(double *out, int n, double mean, double sd, uint64_t seed);
