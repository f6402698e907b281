/* The MIRROR drive (src/mirror.c, docs/coupling.md) against a coupled plant: every channel a
 * continuous Preisach plant (the double reference of the uniform density, ts_ref) with its own
 * output gain (+-5 %, the model does not know it) and sensor noise; the input of channel i is
 * u_i = v_i + c * sum of its 4 layout neighbours' drive voltages. The segments of a tick are
 * applied as end values: within a phase every drive moves the same way (the barriers), so each
 * u_i is monotone through the phase and its end values leave the state the ramps would.
 * Judged by the plant's noise-free remnant at the end (the truth), not by the node's view. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "support.h"

#define ROWS 16
#define COLS 16
#define NCH (ROWS * COLS)
#define A_MAX 200.0
#define SIGMA 1e-4
#define TOL 1e-3

static _Alignas(8) uint8_t blob[RM_TABLE_BLOB_BYTES];
static ts_cells_t cells;
static rm_table_t tab;
static rm_core_t core;

/* the coupled plant */
typedef struct plant {
    ts_ref_t ch[NCH];
    double gain[NCH];
    double v[NCH];       /* drive voltages (the segments' end values) */
    double c;            /* true coupling */
    uint64_t rng;
    int32_t max_abs_v;   /* largest |drive| seen */
    int negative_pulse;  /* a phase-3 drive below 0 V was seen */
    long pulses_below_zero;
} plant_t;
static plant_t P;

static double uniform01(uint64_t *s)
{
    uint64_t z = (*s += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    z ^= z >> 31;
    return ((double)(z >> 11) + 0.5) / 9007199254740992.0;
}

static double gauss(uint64_t *s)
{
    return sqrt(-2.0 * log(uniform01(s))) * cos(6.283185307179586 * uniform01(s));
}

static double neighbours(const double *v, int i)
{
    const int r = i / COLS, q = i % COLS;
    return (r > 0 ? v[i - COLS] : 0) + (r + 1 < ROWS ? v[i + COLS] : 0) + (q > 0 ? v[i - 1] : 0) +
           (q + 1 < COLS ? v[i + 1] : 0);
}

static double truth(int i) { return P.gain[i] * ts_ref_output(&P.ch[i]); }

static void plant_init(double c, uint64_t seed)
{
    memset(&P, 0, sizeof P);
    P.c = c;
    P.rng = seed;
    for (int i = 0; i < NCH; i++) {
        ts_ref_init(&P.ch[i], &cells);
        P.gain[i] = 0.95 + 0.1 * uniform01(&P.rng);
    }
}

static int setup(void **st)
{
    (void)st;
    ts_cells_uniform(&cells, A_MAX);
    ts_write_blob(&cells, 0, 0, blob);
    return rm_table_from_blob(blob, sizeof(blob), &tab) == 0 ? 0 : -1;
}

static int cmd(uint8_t op, uint16_t first, uint16_t count, uint8_t pid, int32_t v)
{
    rm_command_t c = {op, 0, first, count, 0, pid, v};
    return rm_core_command(&core, &c);
}

static void init_core(uint16_t n_amp)
{
    rm_core_config_t cfg;
    rm_core_config_default(&cfg);
    cfg.table = &tab;
    cfg.channels = NCH;
    cfg.n_amp = n_amp;
    cfg.slew = 100;
    assert_int_equal(rm_core_init(&core, &cfg), 0);
}

static int32_t q16(double c) { return (int32_t)lround(c * 65536.0); }

static void set_mirror(double c_est)
{
    assert_int_equal(cmd(RM_OP_SET_PARAM, 0, 0, RM_PARAM_DRIVE_MODE, RM_DRIVE_MIRROR), 0);
    assert_int_equal(cmd(RM_OP_SET_PARAM, 0, 0, RM_PARAM_LAYOUT_ROWS, ROWS), 0);
    assert_int_equal(cmd(RM_OP_SET_PARAM, 0, 0, RM_PARAM_LAYOUT_COLS, COLS), 0);
    assert_int_equal(cmd(RM_OP_SET_PARAM, 0, 0, RM_PARAM_COUPLING, q16(c_est)), 0);
}

/* A smooth shape in [0.02, 0.22] over the grid (the model's reachable side: above the post-reset
 * remnant -0.5). */
static double target_of(int i)
{
    const double r = (i / COLS - 7.5) / 7.5, q = (i % COLS - 7.5) / 7.5;
    return 0.02 + 0.1 * (r * r + q * q);
}

static void set_targets(void)
{
    rm_target_t t[NCH];
    for (int i = 0; i < NCH; i++) {
        t[i].channel = (uint16_t)i;
        t[i].target = ts_qy(target_of(i));
    }
    assert_int_equal(rm_core_set_targets(&core, t, NCH), 0);
}

static int busy(void)
{
    for (int i = 0; i < NCH; i++) {
        const uint8_t st = core.ch[i].state;
        if (st != RM_STATE_HOLD && st != RM_STATE_IDLE && st != RM_STATE_FAULT) return 1;
        if (core.ch[i].v_now != 0) return 1; /* a ramp back to 0 V still due */
    }
    return core.mirror.active;
}

/* Ticks (cap 64 segments, 100 us apart) until nothing is active; the plant answers each measured
 * segment within the same tick, after the tick's drive has been applied. */
static void run(double sigma)
{
    rm_segment_t segs[64];
    uint16_t measured[64];
    uint32_t now = 0;
    for (int guard = 0; busy(); guard++) {
        assert_true(guard < 2000000);
        const int n = rm_core_tick(&core, now, segs, 64);
        assert_true(n >= 0);
        int nm = 0;
        for (int k = 0; k < n; k++) {
            const rm_segment_t *s = &segs[k];
            const int32_t av = abs(s->voltage);
            assert_true(av <= tab.a_max);
            if (av > P.max_abs_v) P.max_abs_v = av;
            if (core.mirror.active && core.mirror.phase == 3U && s->voltage < 0) P.pulses_below_zero++;
            P.v[s->channel] = ts_v(s->voltage);
            if (s->measure) measured[nm++] = s->channel;
        }
        if (n > 0) {
            for (int i = 0; i < NCH; i++) ts_ref_apply(&P.ch[i], P.v[i] + P.c * neighbours(P.v, i));
        }
        for (int k = 0; k < nm; k++) {
            int32_t y = ts_qy(truth(measured[k]) + sigma * gauss(&P.rng));
            assert_int_equal(rm_core_on_measurement(&core, now, measured[k], y), 0);
        }
        now += 100U;
    }
}

typedef struct outcome {
    int converged_node, converged_truth, max_k;
    double median_k, max_true_e;
} outcome_t;

static int cmp_int(const void *a, const void *b) { return *(const int *)a - *(const int *)b; }

static outcome_t judge(void)
{
    outcome_t o = {0};
    int k[NCH];
    for (int i = 0; i < NCH; i++) {
        rm_channel_status_t s;
        assert_int_equal(rm_core_channel_status(&core, (uint16_t)i, &s), 0);
        o.converged_node += s.state == RM_STATE_HOLD && s.stop_reason == RM_STOP_CONVERGED;
        const double e = fabs(truth(i) - target_of(i));
        o.converged_truth += e <= TOL + 3 * SIGMA;
        if (e > o.max_true_e) o.max_true_e = e;
        k[i] = s.iteration;
        if (k[i] > o.max_k) o.max_k = k[i];
    }
    qsort(k, NCH, sizeof k[0], cmp_int);
    o.median_k = 0.5 * (k[NCH / 2 - 1] + k[NCH / 2]);
    return o;
}

static outcome_t mirror_run(double c_plant, double c_est, double sigma, uint64_t seed)
{
    init_core(NCH);
    set_mirror(c_est);
    set_targets();
    plant_init(c_plant, seed);
    assert_int_equal(cmd(RM_OP_START, 0, 0, 0, 0), 0);
    assert_int_equal(rm_core_command_affected(&core), NCH);
    run(sigma);
    return judge();
}

static void converges_at(double c)
{
    const outcome_t o = mirror_run(c, c, SIGMA, 7);
    print_message("c = %.2f: converged node %d truth %d / %d, iterations median %.1f max %d, max true |e| %.2e, "
                  "mirror iterations %u, clamped %u\n",
                  c, o.converged_node, o.converged_truth, NCH, o.median_k, o.max_k, o.max_true_e,
                  (unsigned)core.mirror.iterations, (unsigned)core.mirror.clamped);
    assert_int_equal(o.converged_truth, NCH); /* every channel within tol at the end (truth) */
    assert_int_equal(o.converged_node, NCH);
    assert_true(o.median_k <= 3.0);
    assert_true(o.max_k <= 8);
    assert_int_equal(P.pulses_below_zero, 0); /* every pulse ramp goes up */
    int32_t v;
    assert_int_equal(rm_core_get_param(&core, RM_PARAM_MIRROR_ITERATIONS, 0, &v), 0);
    assert_int_equal(v, (int32_t)o.max_k); /* the group ran until its slowest channel stopped */
}

static void test_converges_c010(void **st) { (void)st; converges_at(0.10); }
static void test_converges_c015(void **st) { (void)st; converges_at(0.15); }

/* The inversion is what removes the coupling: inverting with c = 0 on the c = 0.15 plant leaves
 * channels off target in truth (or needs more iterations). */
static void test_without_inversion_worse(void **st)
{
    (void)st;
    const outcome_t o = mirror_run(0.15, 0.0, SIGMA, 7);
    print_message("c = 0.15 inverted with 0: converged truth %d / %d, median %.1f max %d\n", o.converged_truth, NCH,
                  o.median_k, o.max_k);
    assert_true(o.converged_truth < NCH || o.max_k > 8 || o.median_k > 3.0);
}

/* 4c >= 1 is refused (the sweeps would not converge); the parameter keeps its value. */
static void test_coupling_limit(void **st)
{
    (void)st;
    init_core(NCH);
    assert_int_equal(cmd(RM_OP_SET_PARAM, 0, 0, RM_PARAM_COUPLING, q16(0.2)), 0);
    assert_int_equal(cmd(RM_OP_SET_PARAM, 0, 0, RM_PARAM_COUPLING, 16384), -RM_ERR_BAD_PARAM); /* c = 1/4 */
    assert_int_equal(cmd(RM_OP_SET_PARAM, 0, 0, RM_PARAM_COUPLING, q16(0.3)), -RM_ERR_BAD_PARAM);
    assert_int_equal(cmd(RM_OP_SET_PARAM, 0, 0, RM_PARAM_COUPLING, -1), -RM_ERR_BAD_PARAM);
    int32_t v;
    assert_int_equal(rm_core_get_param(&core, RM_PARAM_COUPLING, 0, &v), 0);
    assert_int_equal(v, q16(0.2));
    assert_int_equal(cmd(RM_OP_SET_PARAM, 0, 0, RM_PARAM_MIRROR_ITERATIONS, 0), -RM_ERR_BAD_PARAM); /* read-only */
}

/* START in MIRROR is refused, nothing started, with too few amplifiers, no layout, a layout that
 * is not the node's channels, or channels already active. */
static void test_start_refused(void **st)
{
    (void)st;
    init_core(NCH - 1);
    set_mirror(0.1);
    set_targets();
    assert_int_equal(cmd(RM_OP_START, 0, 0, 0, 0), -RM_ERR_HARD_LIMIT);
    assert_int_equal(core.state_count[RM_STATE_IDLE], NCH);
    init_core(NCH);
    assert_int_equal(cmd(RM_OP_SET_PARAM, 0, 0, RM_PARAM_DRIVE_MODE, RM_DRIVE_MIRROR), 0);
    assert_int_equal(cmd(RM_OP_START, 0, 0, 0, 0), -RM_ERR_BAD_PARAM); /* layout not set */
    assert_int_equal(cmd(RM_OP_SET_PARAM, 0, 0, RM_PARAM_LAYOUT_ROWS, 8), 0);
    assert_int_equal(cmd(RM_OP_SET_PARAM, 0, 0, RM_PARAM_LAYOUT_COLS, 16), 0);
    assert_int_equal(cmd(RM_OP_START, 0, 0, 0, 0), -RM_ERR_BAD_PARAM); /* 128 of 256 channels */
    assert_int_equal(core.state_count[RM_STATE_IDLE], NCH);
    assert_int_equal(cmd(RM_OP_SET_PARAM, 0, 0, RM_PARAM_LAYOUT_ROWS, 16), 0);
    assert_int_equal(cmd(RM_OP_START, 0, 8, 0, 0), 0);
    assert_int_equal(cmd(RM_OP_START, 8, 8, 0, 0), -RM_ERR_STATE); /* a group runs */
    assert_int_equal(core.state_count[RM_STATE_IDLE], NCH - 8);
}

/* A target below the post-reset remnant (it needs the mirrored reset) stops UNREACHABLE at START;
 * the others run. */
static void test_unreachable_at_start(void **st)
{
    (void)st;
    init_core(NCH);
    set_mirror(0.1);
    set_targets();
    const rm_target_t low = {5, ts_qy(-0.8)};
    assert_int_equal(rm_core_set_targets(&core, &low, 1), 0);
    plant_init(0.1, 3);
    assert_int_equal(cmd(RM_OP_START, 0, 0, 0, 0), 0);
    assert_int_equal(core.ch[5].state, RM_STATE_HOLD);
    assert_int_equal(core.ch[5].stop_reason, RM_STOP_UNREACHABLE);
    assert_int_equal(core.ch[6].state, RM_STATE_RESET);
    run(SIGMA);
    assert_int_equal(core.ch[5].stop_reason, RM_STOP_UNREACHABLE);
    assert_true(fabs(P.v[5]) == 0.0);
    assert_int_equal(core.ch[6].stop_reason, RM_STOP_CONVERGED);
}

/* The default mode is INDEPENDENT and unchanged; at c = 0 without noise MIRROR gives every
 * channel the same stop reason and iteration count as INDEPENDENT (the same model inputs). */
static void test_default_and_c0(void **st)
{
    (void)st;
    init_core(NCH);
    int32_t v;
    assert_int_equal(rm_core_get_param(&core, RM_PARAM_DRIVE_MODE, 0, &v), 0);
    assert_int_equal(v, RM_DRIVE_INDEPENDENT);
    set_targets();
    plant_init(0.0, 11);
    assert_int_equal(cmd(RM_OP_START, 0, 0, 0, 0), 0);
    assert_int_equal(core.mirror.active, 0);
    run(0.0);
    uint8_t k_ind[NCH], stop_ind[NCH];
    for (int i = 0; i < NCH; i++) {
        k_ind[i] = core.ch[i].ls.k;
        stop_ind[i] = core.ch[i].stop_reason;
    }
    const outcome_t mo = mirror_run(0.0, 0.0, 0.0, 11);
    int same = 0;
    for (int i = 0; i < NCH; i++) {
        same += core.ch[i].ls.k == k_ind[i] && core.ch[i].stop_reason == stop_ind[i];
    }
    assert_int_equal(same, NCH);
    assert_int_equal(mo.converged_truth, NCH);
}

/* Ticks without measurements until the group is in `phase` with its segments out. */
static uint32_t until_phase(uint8_t phase)
{
    rm_segment_t segs[64];
    uint32_t now = 0;
    while (!(core.mirror.phase == phase && core.mirror.emitted)) {
        const int n = rm_core_tick(&core, now, segs, 64);
        assert_true(n >= 0);
        for (int k = 0; k < n; k++) P.v[segs[k].channel] = ts_v(segs[k].voltage);
        now += 100U;
        assert_true(now < 1000000U);
    }
    return now;
}

/* STOP in the reset phase and ABORT in the pulse phase: the group dissolves, every channel is
 * brought back to 0 V (none is left at -A_max or at its pulse), nothing runs on. */
static void test_stop_and_abort_mid_phase(void **st)
{
    (void)st;
    for (int op = 0; op < 2; op++) {
        init_core(NCH);
        set_mirror(0.1);
        set_targets();
        plant_init(0.1, 5);
        assert_int_equal(cmd(RM_OP_START, 0, 0, 0, 0), 0);
        until_phase(op == 0 ? 1 : 3);
        assert_true(core.ch[0].v_now != 0);
        assert_int_equal(cmd(op == 0 ? RM_OP_STOP : RM_OP_ABORT, 0, 0, 0, 0), 0);
        run(SIGMA);
        assert_int_equal(core.mirror.active, 0);
        for (int i = 0; i < NCH; i++) {
            assert_int_equal(core.ch[i].v_now, 0);
            assert_true(P.v[i] == 0.0);
            assert_int_equal(core.ch[i].stop_reason, RM_STOP_STOPPED);
        }
    }
}

/* A channel whose reading never comes faults alone (MEASUREMENT_TIMEOUT) and leaves the group;
 * the others converge. */
static void test_lost_reading_faults_one(void **st)
{
    (void)st;
    init_core(NCH);
    set_mirror(0.1);
    set_targets();
    plant_init(0.1, 9);
    assert_int_equal(cmd(RM_OP_SET_PARAM, 0, 0, RM_PARAM_TIMEOUT_US, 50000), 0);
    assert_int_equal(cmd(RM_OP_START, 0, 0, 0, 0), 0);
    rm_segment_t segs[64];
    uint32_t now = 0;
    while (busy()) {
        const int n = rm_core_tick(&core, now, segs, 64);
        assert_true(n >= 0);
        for (int k = 0; k < n; k++) P.v[segs[k].channel] = ts_v(segs[k].voltage);
        for (int i = 0; i < NCH; i++) ts_ref_apply(&P.ch[i], P.v[i] + P.c * neighbours(P.v, i));
        for (int k = 0; k < n; k++) {
            if (segs[k].measure && segs[k].channel != 17) {
                const int32_t y = ts_qy(truth(segs[k].channel) + SIGMA * gauss(&P.rng));
                assert_int_equal(rm_core_on_measurement(&core, now, segs[k].channel, y), 0);
            }
        }
        now += 100U;
        assert_true(now < 20000000U);
    }
    assert_int_equal(core.ch[17].state, RM_STATE_FAULT);
    assert_int_equal(core.ch[17].fault_cause, -RM_ERR_MEASUREMENT_TIMEOUT);
    int converged = 0;
    for (int i = 0; i < NCH; i++) converged += core.ch[i].stop_reason == RM_STOP_CONVERGED;
    assert_int_equal(converged, NCH - 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_coupling_limit),
        cmocka_unit_test(test_start_refused),
        cmocka_unit_test(test_unreachable_at_start),
        cmocka_unit_test(test_default_and_c0),
        cmocka_unit_test(test_converges_c010),
        cmocka_unit_test(test_converges_c015),
        cmocka_unit_test(test_without_inversion_worse),
        cmocka_unit_test(test_stop_and_abort_mid_phase),
        cmocka_unit_test(test_lost_reading_faults_one),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
