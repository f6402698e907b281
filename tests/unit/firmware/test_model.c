/* The fixed-point model against (1) its exact double reference (same piecewise-constant cell
 * density, summed cell overlaps) on random histories, and (2) the sim's relay-grid plant
 * (sim_c.h) refined m x m inside each cell, which converges to the same density; plus
 * wiping-out, reset, merging, rho, rho', rho^-1. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <cmocka.h>

#include "support.h"

/* Bound of |fixed - reference| (normalized units): position quantization (2^-16 cell) times the
 * largest slope, plus Q1.30 rounding of each Everett term and the final Q11.20 rounding; well
 * under the 1e-4-of-full-scale goal. */
#define FW_REF_BOUND 1e-5

static _Alignas(8) uint8_t blob_u[RM_TABLE_BLOB_BYTES], blob_g[RM_TABLE_BLOB_BYTES];
static ts_cells_t cu, cg;
static rm_table_t tu, tg;
/* The same at A_max = 1500 V (PNZT actuators; Q20.11 3.1e6 raw: no int32 overflow anywhere). */
#define HV 1500.0
static _Alignas(8) uint8_t blob_uh[RM_TABLE_BLOB_BYTES], blob_gh[RM_TABLE_BLOB_BYTES];
static ts_cells_t cuh, cgh;
static rm_table_t tuh, tgh;

static uint64_t rng = 88172645463325252ULL;
static double urand(void)
{
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return (double)(rng >> 11) / 9007199254740992.0;
}

static int setup(void **st)
{
    (void)st;
    ts_cells_uniform(&cu, 400.0);
    ts_write_blob(&cu, 0, 0, blob_u);
    if (rm_table_from_blob(blob_u, sizeof(blob_u), &tu) != 0) return -1;
    rs_plant *g = rs_plant_new_gaussian(252, 400.0, 100.0, 80.0, 150.0, 0);
    if (g == NULL) return -1;
    ts_cells_from_plant(&cg, g);
    rs_plant_free(g);
    ts_write_blob(&cg, 0, 0, blob_g);
    if (rm_table_from_blob(blob_g, sizeof(blob_g), &tg) != 0) return -1;
    ts_cells_uniform(&cuh, HV);
    ts_write_blob(&cuh, 0, 0, blob_uh);
    if (rm_table_from_blob(blob_uh, sizeof(blob_uh), &tuh) != 0) return -1;
    g = rs_plant_new_gaussian(252, HV, HV / 4, HV / 5, HV * 3 / 8, 0);
    if (g == NULL) return -1;
    ts_cells_from_plant(&cgh, g);
    rs_plant_free(g);
    ts_write_blob(&cgh, 0, 0, blob_gh);
    if (rm_table_from_blob(blob_gh, sizeof(blob_gh), &tgh) != 0) return -1;
    return 0;
}

static double fw_out(const rm_model_t *m) { return ts_y(rm_model_output(m)); }

static void random_histories(const rm_table_t *t, const ts_cells_t *c, const char *name)
{
    const double a_max = c->a_max;
    double max_err = 0;
    for (int h = 0; h < 40; h++) {
        rm_model_t m;
        ts_ref_t r;
        assert_int_equal(rm_model_init(&m, t, RM_GAIN_ONE, 0), 0);
        ts_ref_init(&r, c);
        double amp = a_max;
        for (int k = 0; k < 60; k++) {
            /* mix: uniform random inputs and decaying oscillations (deep memory) */
            double u = (h % 2 == 0) ? (2 * urand() - 1) * a_max : ((k % 2) ? amp : -amp) * (0.5 + 0.5 * urand());
            amp *= 0.93;
            const int32_t q = ts_qv(u);
            assert_int_equal(rm_model_apply(&m, q), 0);
            ts_ref_apply(&r, ts_v(q));
            if (m.merges == 0) {
                const double e = fabs(fw_out(&m) - ts_ref_output(&r) * (double)t->gain / RM_GAIN_ONE);
                if (e > max_err) max_err = e;
            }
        }
    }
    printf("# %s: max |fixed - reference| over random histories = %.3g\n", name, max_err);
    assert_true(max_err <= FW_REF_BOUND);
}

static void test_vs_reference(void **st)
{
    (void)st;
    random_histories(&tu, &cu, "uniform");
    random_histories(&tg, &cg, "gaussian");
    random_histories(&tuh, &cuh, "uniform 1500 V");
    random_histories(&tgh, &cgh, "gaussian 1500 V");
}

static void test_everett_nodes_exact(void **st)
{
    (void)st;
    /* at grid nodes the interpolation returns the table value exactly */
    const double h = 800.0 / TS_CELLS;
    for (int i = 0; i < TS_N; i += 7) {
        for (int j = 0; j <= i; j += 5) {
            const int32_t a = ts_qv(-400.0 + i * h), b = ts_qv(-400.0 + j * h);
            const int32_t e = rm_everett(&tg, a, b);
            /* node voltages are rounded to 1/2048 V: compare with the exact E at the rounded
             * voltages, and with the table value within the slope times the rounding */
            const double ref = ts_ref_everett(&cg, ts_v(a), ts_v(b));
            assert_true(fabs((double)e / RM_EV_ONE - ref) <= FW_REF_BOUND / 2); /* Q16 grid position */
            assert_true(abs(e - rm_table_at(&tg, (unsigned)i, (unsigned)j)) <= 8000);
        }
    }
    assert_int_equal(rm_everett(&tu, RM_VOLTS(400), -RM_VOLTS(400)), RM_EV_ONE);
    assert_int_equal(rm_everett(&tu, RM_VOLTS(10), RM_VOLTS(10)), 0);
    assert_int_equal(rm_everett(&tu, RM_VOLTS(10), RM_VOLTS(20)), 0);
    /* continuity across a node and across the diagonal */
    const int32_t node = ts_qv(-400.0 + 20 * h);
    const int32_t l = rm_everett(&tg, node - 1, ts_qv(-300)), r = rm_everett(&tg, node + 1, ts_qv(-300));
    assert_true(abs(r - l) < 2000); /* 2 LSB of voltage: tiny change */
    assert_true(rm_everett(&tg, node + 2, node) < 50);
}

static void test_vs_sim_relay_grid(void **st)
{
    (void)st;
    const int msub = 16, nf = TS_CELLS * msub; /* 1008 relays per axis */
    static double w[TS_CELLS * 16 * TS_CELLS * 16];
    static const char *const names[] = {"uniform", "gaussian", "uniform 1500 V", "gaussian 1500 V"};
    const ts_cells_t *const cs[] = {&cu, &cg, &cuh, &cgh};
    const rm_table_t *const ts[] = {&tu, &tg, &tuh, &tgh};
    for (int which = 0; which < 4; which++) {
        const ts_cells_t *c = cs[which];
        const rm_table_t *t = ts[which];
        ts_fine_weights(c, msub, w);
        rs_plant *p = rs_plant_new_weights(nf, c->a_max, w, 0);
        assert_non_null(p);
        /* bound: each stored extremum and the input may be off by one fine relay strip */
        double strip = 0;
        for (int i = 0; i < nf; i++) {
            double col = 0, row = 0;
            for (int j = 0; j < nf; j++) {
                col += w[i * nf + j];
                row += w[j * nf + i];
            }
            if (col > strip) strip = col;
            if (row > strip) strip = row;
        }
        double max_err = 0, max_bound = 0;
        int compared = 0;
        for (int h = 0; h < 10; h++) {
            rm_model_t m;
            assert_int_equal(rm_model_init(&m, t, RM_GAIN_ONE, 0), 0);
            rs_plant_set_negative_saturation(p);
            for (int k = 0; k < 30; k++) {
                const int32_t q = ts_qv((2 * urand() - 1) * c->a_max);
                assert_int_equal(rm_model_apply(&m, q), 0);
                const double ys = rs_plant_apply(p, ts_v(q));
                const double bound = 2.0 * strip * (m.n + 1) + FW_REF_BOUND;
                const double e = fabs(fw_out(&m) - ys);
                if (m.merges > 0) {
                    break; /* the bounded stack forgot an inner loop (test_merge checks that) */
                }
                compared++;
                if (e > max_err) max_err = e;
                if (bound > max_bound) max_bound = bound;
                assert_true(e <= bound);
            }
        }
        printf("# %s vs sim relay grid n=%d: max |err| = %.3g (bound per step 2*strip*(points+1), strip = %.3g, max %.3g), %d steps before a merge\n",
               names[which], nf, max_err, strip, max_bound, compared);
        assert_true(compared >= 100); /* of 300: most random histories fit RM_MODEL_DEPTH */
        rs_plant_free(p);
    }
}

static void test_wiping_out_and_reset(void **st)
{
    (void)st;
    rm_model_t m, f;
    rm_model_init(&m, &tg, RM_GAIN_ONE, 0);
    const int32_t h1[] = {RM_VOLTS(300), -RM_VOLTS(200), RM_VOLTS(100), -RM_VOLTS(50)};
    for (int k = 0; k < 4; k++) rm_model_apply(&m, h1[k]);
    assert_int_equal(m.n, 5);
    /* 350 V passes 300 V: 300, -200, 100, -50 are all wiped -> [-A_max, 350] */
    rm_model_apply(&m, RM_VOLTS(350));
    assert_int_equal(m.n, 2);
    assert_int_equal(m.pts[1], RM_VOLTS(350));
    rm_model_init(&f, &tg, RM_GAIN_ONE, 0);
    rm_model_apply(&f, RM_VOLTS(350));
    assert_int_equal(rm_model_output(&m), rm_model_output(&f));
    /* partial wipe: ..., 350, -300, 200, -100 then 250 wipes (200, -100) */
    rm_model_apply(&m, -RM_VOLTS(300));
    rm_model_apply(&m, RM_VOLTS(200));
    rm_model_apply(&m, -RM_VOLTS(100));
    rm_model_apply(&m, RM_VOLTS(250));
    assert_int_equal(m.n, 4);
    rm_model_init(&f, &tg, RM_GAIN_ONE, 0);
    rm_model_apply(&f, RM_VOLTS(350));
    rm_model_apply(&f, -RM_VOLTS(300));
    rm_model_apply(&f, RM_VOLTS(250));
    assert_true(abs(rm_model_output(&m) - rm_model_output(&f)) <= 2);
    /* reset to -A_max wipes everything */
    rm_model_apply(&m, -RM_VOLTS(400));
    assert_int_equal(m.n, 1);
    rm_model_init(&f, &tg, RM_GAIN_ONE, 0);
    assert_int_equal(rm_model_output(&m), rm_model_output(&f));
    /* positive saturation */
    rm_model_apply(&m, RM_VOLTS(400));
    assert_int_equal(m.n, 1);
    assert_int_equal(m.y, rm_table_at(&tg, RM_MODEL_LEVELS - 1, 0));
    /* out of range refused, state unchanged */
    rm_model_t before = m;
    assert_int_equal(rm_model_apply(&m, RM_VOLTS(400) + 1), -RM_ERR_INVALID_ARGUMENT);
    assert_memory_equal(&m, &before, sizeof(m));
}

static void test_depth_bound_merge(void **st)
{
    (void)st;
    rm_model_t m;
    ts_ref_t r;
    rm_model_init(&m, &tu, RM_GAIN_ONE, 0);
    ts_ref_init(&r, &cu);
    /* a slowly shrinking oscillation: 40 nested extrema, more than RM_MODEL_DEPTH. Before every
     * reversal that merges, add the documented bound 2 w_max |P - U| |Q - R| of that merge;
     * uniform density w = 1 / (2 A_max^2). */
    const double wmax = 1.0 / (2 * 400.0 * 400.0);
    double amp = 390.0, bound = FW_REF_BOUND;
    for (int k = 0; k < 40; k++) {
        const int32_t q = ts_qv((k % 2) ? amp : -amp);
        if (m.n == RM_MODEL_DEPTH) {
            const int n = m.n;
            const double R = ts_v(m.pts[n - 4]), P = ts_v(m.pts[n - 3]), Q = ts_v(m.pts[n - 2]), U = ts_v(m.pts[n - 1]);
            bound += 2 * wmax * fabs(P - U) * fabs(Q - R);
        }
        rm_model_apply(&m, q);
        ts_ref_apply(&r, ts_v(q));
        amp *= 0.9;
        assert_true(m.n <= RM_MODEL_DEPTH);
    }
    assert_true(m.merges > 0);
    const double e = fabs(fw_out(&m) - ts_ref_output(&r));
    printf("# merges %u: |err| = %.3g (bound %.3g)\n", m.merges, e, bound);
    assert_true(e <= bound);
}

static void test_rho_drho_inv(void **st)
{
    (void)st;
    for (int which = 0; which < 2; which++) {
        const rm_table_t *t = which ? &tg : &tu;
        const ts_cells_t *c = which ? &cg : &cu;
        rm_model_t m;
        rm_model_init(&m, t, RM_GAIN_ONE, 0);
        rm_model_apply(&m, RM_VOLTS(123)); /* the interface does not matter after a reset */
        const rm_model_t before = m;
        double max_e = 0, max_de = 0;
        for (int s = -1; s <= 1; s += 2) {
            for (int k = 0; k <= 200; k++) {
                const double A = -s * 400.0 * k / 200.0 * (k % 3 == 1 ? 0.997 : 1.0);
                const int32_t qa = ts_qv(A);
                int32_t y, sl;
                assert_int_equal(rm_model_rho(&m, qa, s, &y), 0);
                const double ref = ts_ref_rho(c, ts_v(qa), s);
                const double e = fabs(ts_y(y) - ref);
                if (e > max_e) max_e = e;
                assert_int_equal(rm_model_drho(&m, qa, s, &sl), 0);
                if (k < 200) {
                    const double d = 1e-3;
                    /* one-sided inside the side at its end A = 0 of the mirrored side */
                    const double fd = (s > 0 && k == 0) ? (ref - ts_ref_rho(c, ts_v(qa) - d, s)) / d
                                                        : (ts_ref_rho(c, ts_v(qa) + d, s) - ref) / d;
                    const double de = fabs((double)sl / (1 << RM_SLOPE_FRAC_BITS) - fd);
                    if (de > max_de) max_de = de;
                    if (!(de <= 1e-6 + 1e-3 * fabs(fd))) printf("s=%d A=%.4f slope=%.9g fd=%.9g\n", s, ts_v(qa), (double)sl / (1 << RM_SLOPE_FRAC_BITS), fd);
                    assert_true(de <= 1e-6 + 1e-3 * fabs(fd));
                }
                /* inverse: smallest |A| reaching y */
                int32_t ai;
                assert_int_equal(rm_model_rho_inv(&m, y, s, &ai), 0);
                int32_t yi;
                rm_model_rho(&m, ai, s, &yi);
                if (s < 0) {
                    assert_true(yi >= y);
                    if (ai > 0) {
                        int32_t yb;
                        rm_model_rho(&m, ai - 1, s, &yb);
                        assert_true(yb < y);
                    }
                } else {
                    assert_true(yi <= y);
                    if (ai < 0) {
                        int32_t yb;
                        rm_model_rho(&m, ai + 1, s, &yb);
                        assert_true(yb > y);
                    }
                }
            }
        }
        printf("# %s: max |rho - ref| = %.3g, max |rho' - finite difference| = %.3g /V\n", which ? "gaussian" : "uniform",
               max_e, max_de);
        assert_true(max_e <= FW_REF_BOUND);
        assert_memory_equal(&m, &before, sizeof(m)); /* rho, rho', rho^-1 never change the state */
        /* monotone */
        int32_t prev = INT32_MIN;
        for (int32_t a = 0; a <= RM_VOLTS(400); a += 997) {
            int32_t y;
            rm_model_rho(&m, a, -1, &y);
            assert_true(y >= prev);
            prev = y;
        }
        /* out of range: clamped inverse, refused rho */
        int32_t a, y;
        assert_int_equal(rm_model_rho_inv(&m, 3 * RM_Y_ONE / 2, -1, &a), 0);
        assert_int_equal(a, RM_VOLTS(400));
        assert_int_equal(rm_model_rho_inv(&m, -3 * RM_Y_ONE / 2, 1, &a), 0);
        assert_int_equal(a, -RM_VOLTS(400));
        assert_int_equal(rm_model_rho(&m, -1, -1, &y), -RM_ERR_INVALID_ARGUMENT);
        assert_int_equal(rm_model_rho(&m, 1, 1, &y), -RM_ERR_INVALID_ARGUMENT);
        assert_int_equal(rm_model_rho(&m, 0, 0, &y), -RM_ERR_INVALID_ARGUMENT);
    }
    /* uniform: rho(A) = -1/2 + A / A_max, slope 1/400 per volt */
    rm_model_t m;
    rm_model_init(&m, &tu, RM_GAIN_ONE, 0);
    int32_t y, sl;
    rm_model_rho(&m, RM_VOLTS(200), -1, &y);
    assert_true(fabs(ts_y(y) - 0.0) < 1e-5);
    rm_model_drho(&m, RM_VOLTS(200), -1, &sl);
    assert_true(fabs((double)sl / (1 << 24) - 1.0 / 400.0) < 1e-6);
}

/* rm_model_rho_unlearned: after the drive (reset, 0, A, 0) the state's output is taken; it must be
 * rm_model_rho without the learned gain to the bit, on both sides, at 400 V and 1500 V, and
 * also after other histories (evaluated then). */
static void test_rho_unlearned_from_drive(void **st)
{
    (void)st;
    const rm_table_t *tabs[] = {&tu, &tg, &tuh, &tgh};
    long from_state = 0;
    for (int w = 0; w < 4; w++) {
        const rm_table_t *t = tabs[w];
        rm_model_t m, ref;
        rm_model_init(&m, t, RM_GAIN_ONE + RM_GAIN_ONE / 5, RM_Y_ONE / 10);
        m.learn.gain = RM_GAIN_ONE * 3 / 2; /* must not enter x */
        rm_model_init(&ref, t, RM_GAIN_ONE + RM_GAIN_ONE / 5, RM_Y_ONE / 10);
        for (int k = 0; k < 4000; k++) {
            const int s = (k & 1) ? 1 : -1;
            int32_t a = (int32_t)(urand() * t->a_max);
            if (k % 97 == 0) a = k % 2 ? t->a_max : 0; /* the side's ends */
            if (k % 89 == 0) a = 1;
            a = -s * a;
            rm_model_apply(&m, s * t->a_max);
            rm_model_apply(&m, 0);
            rm_model_apply(&m, a);
            if (k % 5 == 0) rm_model_apply(&m, a / 3); /* another history: not the drive's state */
            rm_model_apply(&m, 0);
            int32_t x = 0, xr = 0;
            assert_int_equal(rm_model_rho_unlearned(&m, a, s, &x), 0);
            assert_int_equal(rm_model_rho(&ref, a, s, &xr), 0);
            assert_int_equal(x, xr);
            from_state += (m.n == 3U && m.pts[1] == a) ? 1 : 0;
            /* another amplitude than the state's: evaluated */
            assert_int_equal(rm_model_rho_unlearned(&m, a / 2, s, &x), 0);
            assert_int_equal(rm_model_rho(&ref, a / 2, s, &xr), 0);
            assert_int_equal(x, xr);
        }
    }
    assert_true(from_state > 10000); /* the state's path was the one checked, mostly */
    rm_model_t m;
    rm_model_init(&m, &tu, RM_GAIN_ONE, 0);
    int32_t x;
    assert_int_equal(rm_model_rho_unlearned(&m, -1, -1, &x), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_model_rho_unlearned(&m, 0, 0, &x), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_model_rho_unlearned(&m, 0, -1, NULL), -RM_ERR_INVALID_ARGUMENT);
}

/* The former rho^-1: integer bisection over rm_model_rho (the definition: smallest |A| reaching y). */
static int32_t rho_inv_bisect(const rm_model_t *m, int32_t y, int s)
{
    int32_t lo = s < 0 ? 0 : -m->table->a_max, hi = s < 0 ? m->table->a_max : 0, v;
    rm_model_rho(m, s < 0 ? lo : hi, s, &v);
    if (s < 0 ? v >= y : v <= y) return s < 0 ? lo : hi;
    rm_model_rho(m, s < 0 ? hi : lo, s, &v);
    if (s < 0 ? v < y : v > y) return s < 0 ? hi : lo;
    while (hi - lo > 1) {
        const int32_t mid = lo + (hi - lo) / 2;
        rm_model_rho(m, mid, s, &v);
        if (s < 0) {
            if (v >= y) hi = mid; else lo = mid;
        } else {
            if (v <= y) lo = mid; else hi = mid;
        }
    }
    return s < 0 ? hi : lo;
}

/* rho^-1 (guess from the grid cell, model-slope step, doubling bracket, bisection) gives the
 * bisection's answer to the LSB: 4 tables, both sides, calibration and learned gains, targets
 * across and beyond the range and right at reachable values. */
static void test_rho_inv_equals_bisection(void **st)
{
    (void)st;
    const rm_table_t *tabs[] = {&tu, &tg, &tuh, &tgh};
    const int32_t gains[] = {RM_GAIN_ONE, RM_GAIN_ONE * 4 / 5, RM_GAIN_ONE * 6 / 5};
    long n = 0;
    for (int w = 0; w < 4; w++) {
        for (int gi = 0; gi < 3; gi++) {
            rm_model_t m;
            rm_model_init(&m, tabs[w], gains[gi], gi == 2 ? RM_Y_ONE / 20 : 0);
            m.learn.gain = gi == 1 ? RM_GAIN_ONE * 5 / 4 : RM_GAIN_ONE;
            for (int k = 0; k < 600; k++) {
                const int s = (k & 1) ? 1 : -1;
                int32_t y = (int32_t)((urand() * 2.6 - 1.3) * RM_Y_ONE);
                if (k % 3 == 0) { /* a value the curve takes, or one LSB off it */
                    rm_model_rho(&m, -s * (int32_t)(urand() * tabs[w]->a_max), s, &y);
                    y += (k % 9) / 3 - 1;
                }
                int32_t a = 0;
                assert_int_equal(rm_model_rho_inv(&m, y, s, &a), 0);
                const int32_t ref = rho_inv_bisect(&m, y, s);
                if (a != ref) printf("table %d gain %d s %d y %d: %d, bisection %d\n", w, gi, s, y, a, ref);
                assert_int_equal(a, ref);
                n++;
            }
        }
    }
    assert_true(n == 4 * 3 * 600);
}

static void test_gain_offset(void **st)
{
    (void)st;
    rm_model_t a, b;
    rm_model_init(&a, &tg, RM_GAIN_ONE, 0);
    rm_model_init(&b, &tg, RM_GAIN_ONE + RM_GAIN_ONE / 5, RM_Y_ONE / 10);
    rm_model_apply(&a, RM_VOLTS(77));
    rm_model_apply(&b, RM_VOLTS(77));
    assert_true(fabs(ts_y(rm_model_output(&b)) - (1.2 * ts_y(rm_model_output(&a)) + 0.1)) < 3e-6);
    assert_int_equal(rm_model_init(&a, &tg, 0, 0), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_model_init(&a, NULL, RM_GAIN_ONE, 0), -RM_ERR_INVALID_ARGUMENT);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_everett_nodes_exact), cmocka_unit_test(test_vs_reference),
        cmocka_unit_test(test_vs_sim_relay_grid),   cmocka_unit_test(test_wiping_out_and_reset),
        cmocka_unit_test(test_depth_bound_merge),   cmocka_unit_test(test_rho_drho_inv),
        cmocka_unit_test(test_gain_offset),         cmocka_unit_test(test_rho_unlearned_from_drive),
        cmocka_unit_test(test_rho_inv_equals_bisection),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
