/* The per-channel learned correction (learn.h): a gain mismatch is learned from measured points
 * (then rho^-1 of the model lands on the plant), uninformative points are left out, the gain is
 * bounded, bad input changes nothing, init forgets; through the law, a second target on the
 * same channel lands with the first pulse. */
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

static int setup(void **st)
{
    (void)st;
    ts_cells_uniform(&cells, 400.0);
    ts_write_blob(&cells, 0, 0, blob);
    return rm_table_from_blob(blob, sizeof(blob), &tab);
}

/* The plant: g times the (unlearned) model. */
static int32_t plant_y(const rm_model_t *plant, double g, int32_t A)
{
    int32_t y = 0;
    assert_int_equal(rm_model_rho(plant, A, -1, &y), 0);
    return ts_qy(g * ts_y(y));
}

static void test_gain_is_learned(void **st)
{
    (void)st;
    for (int k = 0; k < 2; k++) {
        const double g = k ? 1.25 : 0.8;
        rm_model_t m, plant;
        assert_int_equal(rm_model_init(&m, &tab, RM_GAIN_ONE, 0), 0);
        plant = m;
        const int32_t A = RM_VOLTS(300); /* x = rho(300 V) ~ 0.5: informative */
        assert_int_equal(rm_learn_observe(&m, A, -1, plant_y(&plant, g, A)), 0);
        assert_int_equal(m.learn.n, 1);
        assert_true(fabs(m.learn.gain / (double)RM_GAIN_ONE - g) < 1e-3);
        /* rho^-1 of the learned model lands on the plant (this table spans -0.5 .. 0.5) */
        for (double yd = -0.35 * g; yd <= 0.4 * g; yd += 0.15 * g) {
            int32_t a = 0;
            assert_int_equal(rm_model_rho_inv(&m, ts_qy(yd), -1, &a), 0);
            assert_true(fabs(ts_y(plant_y(&plant, g, a)) - yd) < 1e-4);
        }
        /* and its slope is the plant's */
        int32_t s0 = 0, s1 = 0;
        assert_int_equal(rm_model_drho(&plant, A, -1, &s0), 0);
        assert_int_equal(rm_model_drho(&m, A, -1, &s1), 0);
        assert_true(fabs((double)s1 / s0 - g) < 2e-3);
        /* init forgets */
        assert_int_equal(rm_model_init(&m, &tab, RM_GAIN_ONE, 0), 0);
        assert_int_equal(m.learn.gain, RM_GAIN_ONE);
        assert_int_equal(m.learn.n, 0);
    }
}

static void test_uninformative_bounded_and_bad_input(void **st)
{
    (void)st;
    rm_model_t m, plant;
    assert_int_equal(rm_model_init(&m, &tab, RM_GAIN_ONE, 0), 0);
    plant = m;
    int32_t a0 = 0; /* the amplitude whose model remnant is 0: no gain information there */
    assert_int_equal(rm_model_rho_inv(&m, 0, -1, &a0), 0);
    assert_int_equal(rm_learn_observe(&m, a0, -1, plant_y(&plant, 1.5, a0)), 0);
    assert_int_equal(m.learn.n, 0);
    assert_int_equal(m.learn.gain, RM_GAIN_ONE);
    /* a plant 3 x the model: beyond [1/2, 2], not used */
    assert_int_equal(rm_learn_observe(&m, RM_VOLTS(380), -1, plant_y(&plant, 3.0, RM_VOLTS(380))), 0);
    assert_int_equal(m.learn.n, 1);
    assert_int_equal(m.learn.gain, RM_GAIN_ONE);
    const rm_learn_t before = m.learn;
    assert_int_equal(rm_learn_observe(NULL, 0, -1, 0), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_learn_observe(&m, RM_VOLTS(100), -1, RM_Y_WIRE_MAX + 1), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_learn_observe(&m, -RM_VOLTS(100), -1, 0), -RM_ERR_INVALID_ARGUMENT); /* off the side */
    assert_int_equal(rm_learn_observe(&m, RM_VOLTS(100), 0, 0), -RM_ERR_INVALID_ARGUMENT);   /* bad sign */
    assert_memory_equal(&before, &m.learn, sizeof(before));
}

/* Through the safeguarded secant: the first target teaches the channel, the next lands at once. */
static void test_second_target_lands_first_pulse(void **st)
{
    (void)st;
    const double g = 0.8;
    rm_model_t m, plant;
    assert_int_equal(rm_model_init(&m, &tab, RM_GAIN_ONE, 0), 0);
    plant = m;
    rm_law_params_t p;
    rm_law_params_default(&p);
    const double targets[] = {0.3, -0.2, 0.1, -0.1}; /* the plant spans -0.4 .. 0.4 */
    for (int t = 0; t < 4; t++) {
        rm_law_state_t s;
        int32_t a = 0;
        assert_int_equal(rm_law_begin(&s, RM_LAW_SAFE_SECANT, &p, &m, ts_qy(targets[t]), &a), 0);
        rm_law_step_t out;
        int pulses = 0;
        do {
            pulses++;
            assert_int_equal(rm_law_update(&s, &p, &m, plant_y(&plant, g, s.a), &out), 0);
        } while (out.stop_reason == RM_STOP_NONE && pulses < 30);
        assert_int_equal(out.stop_reason, RM_STOP_CONVERGED);
        if (t == 0) {
            assert_true(pulses >= 2); /* the table's model is 25 % off: the first cannot land */
        } else {
            assert_int_equal(pulses, 1);
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_gain_is_learned),
        cmocka_unit_test(test_uninformative_bounded_and_bad_input),
        cmocka_unit_test(test_second_target_lands_first_pulse),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
