/* Holding a shape (src/hold.c, rm_law_hold_reading / rm_law_reengage): readings inside the noise
 * keep holding, a mean beyond tol re-engages from the held amplitude with a small step (never
 * from scratch), a single disturbance re-engages at once, the paper laws stay in the local
 * window, and the whole core re-engages a HOLD channel on a sim plant. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "support.h"

static _Alignas(8) uint8_t blob[RM_TABLE_BLOB_BYTES];
static ts_cells_t cells;
static rm_table_t tab;
static rm_model_t model;

static int setup(void **st)
{
    (void)st;
    ts_cells_uniform(&cells, 400.0);
    ts_write_blob(&cells, 0, 0, blob);
    if (rm_table_from_blob(blob, sizeof(blob), &tab) != 0) return -1;
    return rm_model_init(&model, &tab, RM_GAIN_ONE, 0);
}

/* Converge `law` on the model itself (the plant), return the held state. */
static void converge(rm_law_id_t law, const rm_law_params_t *p, double target, rm_law_state_t *s)
{
    int32_t a = 0;
    assert_int_equal(rm_law_begin(s, law, p, &model, ts_qy(target), &a), 0);
    rm_law_step_t st;
    for (int k = 0; k < 100; k++) {
        int32_t y = 0;
        assert_int_equal(rm_model_rho(&model, s->a, s->reset_sign, &y), 0);
        assert_int_equal(rm_law_update(s, p, &model, y, &st), 0);
        if (st.stop_reason != RM_STOP_NONE) break;
    }
    assert_int_equal(st.stop_reason, RM_STOP_CONVERGED);
    assert_int_equal(s->hold_n, 1);
}

static void params(rm_law_params_t *p, double sigma)
{
    rm_law_params_default(p);
    p->noise_floor = ts_qy(3 * sigma);
    p->lambda = (int32_t)(0.45 * 2.0 / ts_model_max_slope(&tab) * RM_GAIN_ONE + 0.5);
}

static void test_noise_keeps_holding(void **st0)
{
    (void)st0;
    rm_law_params_t p;
    params(&p, 1e-3);
    for (int law = 0; law < RM_LAW_COUNT; law++) {
        rm_law_state_t s;
        converge((rm_law_id_t)law, &p, 0.1, &s);
        const int32_t held = s.a;
        /* alternating readings of +-2.5 sigma around a held remnant within tol: noise */
        for (int k = 0; k < 40; k++) {
            rm_law_step_t out;
            const double e = (k & 1) ? 2.5e-3 : -2.5e-3;
            assert_int_equal(rm_law_hold_reading(&s, &p, &model, ts_qy(0.1 + e), &out), 0);
            assert_int_equal(out.stop_reason, RM_STOP_CONVERGED);
            assert_int_equal(s.a, held);
            assert_true(s.hold_n >= 1 && s.hold_n < 32);
        }
    }
}

static void test_mean_beyond_tol_reengages_locally(void **st0)
{
    (void)st0;
    rm_law_params_t p;
    params(&p, 1e-3);
    for (int law = 0; law < RM_LAW_COUNT; law++) {
        rm_law_state_t s;
        converge((rm_law_id_t)law, &p, 0.1, &s);
        const int32_t held = s.a;
        int32_t before = 0;
        assert_int_equal(rm_model_rho(&model, held, s.reset_sign, &before), 0);
        /* readings say the held remnant is 2.5e-3 high (within the single-reading band) */
        rm_law_step_t out;
        int n = 0;
        do {
            assert_int_equal(rm_law_hold_reading(&s, &p, &model, ts_qy(0.1 + 2.5e-3), &out), 0);
            n++;
        } while (out.stop_reason == RM_STOP_CONVERGED && n < 32);
        assert_int_equal(out.stop_reason, RM_STOP_NONE);
        assert_true(n >= 2 && n <= 8); /* the average tells within a few readings, not at once */
        assert_int_equal(s.k, 1);
        /* from the held amplitude, against the error, a small step (not from scratch) */
        assert_true(out.a_next < held);
        int32_t after = 0;
        assert_int_equal(rm_model_rho(&model, out.a_next, s.reset_sign, &after), 0);
        assert_true(fabs(ts_y(after) - ts_y(before)) <= 2 * 2.5e-3 + 1e-4);
    }
}

static void test_disturbance_reengages_at_once(void **st0)
{
    (void)st0;
    rm_law_params_t p;
    params(&p, 1e-4);
    rm_law_state_t s;
    converge(RM_LAW_SAFE_SECANT, &p, 0.1, &s);
    const int32_t held = s.a;
    rm_law_step_t out;
    /* one reading 3e-3 low (reengage 2e-3 + 5 sigma = 2.5e-3): acted on at once */
    assert_int_equal(rm_law_hold_reading(&s, &p, &model, ts_qy(0.1 - 3e-3), &out), 0);
    assert_int_equal(out.stop_reason, RM_STOP_NONE);
    const rm_law_state_t s2 = s;
    assert_true(out.a_next > held && out.a_next - held < RM_VOLTS(10));
    assert_true(s2.lo >= held - RM_VOLTS(10) && s2.hi <= held + RM_VOLTS(10)); /* a local bracket */
}

static void test_bad_arguments(void **st0)
{
    (void)st0;
    rm_law_params_t p;
    params(&p, 1e-4);
    rm_law_state_t s;
    rm_law_step_t out;
    converge(RM_LAW_NEWTON, &p, 0.1, &s);
    assert_int_equal(rm_law_hold_reading(NULL, &p, &model, 0, &out), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_law_hold_reading(&s, &p, &model, 0, NULL), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_law_reengage(&s, NULL, &model, 0, &out), -RM_ERR_INVALID_ARGUMENT);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_noise_keeps_holding),
        cmocka_unit_test(test_mean_beyond_tol_reengages_locally),
        cmocka_unit_test(test_disturbance_reengages_at_once),
        cmocka_unit_test(test_bad_arguments),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
