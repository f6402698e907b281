/* Fixed-point helpers: rounding (also negatives), saturation, overflow, division refusals. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <cmocka.h>

#include "remnant/fixed.h"

static void test_shr_round_half_away(void **st)
{
    (void)st;
    assert_int_equal(rm_shr_round64(5, 1), 3);   /* 2.5 -> 3 */
    assert_int_equal(rm_shr_round64(-5, 1), -3); /* -2.5 -> -3 */
    assert_int_equal(rm_shr_round64(3, 1), 2);   /* 1.5 -> 2 */
    assert_int_equal(rm_shr_round64(-3, 1), -2);
    assert_int_equal(rm_shr_round64(-1, 2), 0); /* -0.25 -> 0 */
    assert_int_equal(rm_shr_round64(-2, 2), -1); /* -0.5 -> -1 */
    assert_int_equal(rm_shr_round64(-6, 2), -2); /* -1.5 -> -2 */
    assert_int_equal(rm_shr_round64(7, 0), 7);
    assert_int_equal(rm_shr_round64(((int64_t)1 << 61) + 1, 61), 1);
}

static void test_saturation(void **st)
{
    (void)st;
    assert_int_equal(rm_sat32((int64_t)INT32_MAX + 1), INT32_MAX);
    assert_int_equal(rm_sat32((int64_t)INT32_MIN - 1), INT32_MIN);
    assert_int_equal(rm_add_sat(INT32_MAX, 1), INT32_MAX);
    assert_int_equal(rm_add_sat(INT32_MIN, -1), INT32_MIN);
    assert_int_equal(rm_sub_sat(INT32_MIN, 1), INT32_MIN);
    assert_int_equal(rm_sub_sat(INT32_MAX, -1), INT32_MAX);
    assert_int_equal(rm_abs32_sat(INT32_MIN), INT32_MAX);
    assert_int_equal(rm_mul_q(INT32_MAX, INT32_MAX, 0), INT32_MAX);
    assert_int_equal(rm_mul_q(INT32_MIN, INT32_MAX, 0), INT32_MIN);
    assert_int_equal(rm_clamp32(5, -2, 3), 3);
    assert_int_equal(rm_clamp32(-5, -2, 3), -2);
}

static void test_mul_q_rounding(void **st)
{
    (void)st;
    /* 1.5 V * 0.5 (Q16) = 0.75 V */
    assert_int_equal(rm_mul_q(RM_VOLTS(1) + RM_VOLT_ONE / 2, RM_GAIN_ONE / 2, RM_GAIN_FRAC_BITS), 3 * RM_VOLT_ONE / 4);
    /* -3 LSB * 0.5 = -1.5 LSB -> -2 */
    assert_int_equal(rm_mul_q(-3, RM_GAIN_ONE / 2, RM_GAIN_FRAC_BITS), -2);
    assert_int_equal(rm_mul_q(3, RM_GAIN_ONE / 2, RM_GAIN_FRAC_BITS), 2);
    assert_int_equal(rm_mul_q(-1, RM_GAIN_ONE / 4, RM_GAIN_FRAC_BITS), 0);
}

static void test_div(void **st)
{
    (void)st;
    int32_t q = 12345;
    assert_int_equal(rm_div_round(10, 0, 1, &q), -RM_ERR_DIV_ZERO);
    assert_int_equal(q, 12345); /* untouched on error */
    assert_int_equal(rm_div_round(10, 3, 5, &q), -RM_ERR_TINY_DENOMINATOR);
    assert_int_equal(rm_div_round(10, -3, 5, &q), -RM_ERR_TINY_DENOMINATOR);
    assert_int_equal(q, 12345);
    assert_int_equal(rm_div_round((int64_t)1 << 40, 2, 1, &q), -RM_ERR_OVERFLOW);
    assert_int_equal(rm_div_round(((int64_t)1 << 62) + 5, 1 << 30, 1, &q), -RM_ERR_OVERFLOW);
    assert_int_equal(rm_div_round(10, 1, 1, NULL), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_div_round(5, 2, 1, &q), 0);
    assert_int_equal(q, 3);
    assert_int_equal(rm_div_round(-5, 2, 1, &q), 0);
    assert_int_equal(q, -3);
    assert_int_equal(rm_div_round(5, -2, 1, &q), 0);
    assert_int_equal(q, -3);
    assert_int_equal(rm_div_round(-5, -2, 1, &q), 0);
    assert_int_equal(q, 3);
    assert_int_equal(rm_div_round(-7, 4, 1, &q), 0); /* -1.75 -> -2 */
    assert_int_equal(q, -2);
    assert_int_equal(rm_div_round(-5, 4, 1, &q), 0); /* -1.25 -> -1 */
    assert_int_equal(q, -1);
    assert_int_equal(rm_div_round(INT32_MAX, 1, 1, &q), 0);
    assert_int_equal(q, INT32_MAX);
    assert_int_equal(rm_div_round((int64_t)INT32_MAX + 1, 1, 1, &q), -RM_ERR_OVERFLOW);
}

static void test_conversions(void **st)
{
    (void)st;
    assert_int_equal(RM_VOLTS(400), 819200);
    assert_int_equal(RM_Y_MICRO(1000), 1049); /* 1e-3 * 2^20 = 1048.576 */
    assert_int_equal(RM_Y_MICRO(-1000), -1049);
    assert_int_equal(rm_ev_to_y(RM_EV_ONE), RM_Y_ONE);
    assert_int_equal(rm_ev_to_y(-512), -1);  /* -0.5 LSB -> -1 */
    assert_int_equal(rm_ev_to_y(-511), 0);
    assert_int_equal(rm_ev_to_y(512), 1);
    assert_int_equal(rm_y_to_ev(RM_Y_ONE), RM_EV_ONE);
    assert_int_equal(rm_y_to_ev(2 * RM_Y_ONE), INT32_MAX); /* saturates */
    assert_int_equal(rm_y_to_ev(-2 * RM_Y_ONE), INT32_MIN);
    assert_int_equal(RM_A_MAX_LIMIT, RM_VOLTS(2000));
}

/* Drive voltages as fractions of A_max: exact at 0 and +-A_max, rounding half away from zero,
 * saturated, and round trips within 1 LSB of the coarser format. */
static void test_afrac_extremes(void **st)
{
    (void)st;
    const int32_t amaxes[] = {RM_VOLT_ONE, RM_VOLTS(200), RM_VOLTS(400), RM_VOLTS(1500), RM_A_MAX_LIMIT, 1234567};
    for (size_t k = 0; k < sizeof amaxes / sizeof amaxes[0]; k++) {
        const int32_t am = amaxes[k];
        assert_int_equal(rm_afrac_from_volt(0, am), 0);
        assert_int_equal(rm_afrac_from_volt(am, am), RM_AFRAC_ONE);
        assert_int_equal(rm_afrac_from_volt(-am, am), -RM_AFRAC_ONE);
        assert_int_equal(rm_volt_from_afrac(0, am), 0);
        assert_int_equal(rm_volt_from_afrac(RM_AFRAC_ONE, am), am);
        assert_int_equal(rm_volt_from_afrac(-RM_AFRAC_ONE, am), -am);
        /* beyond +-A_max saturates: never a voltage or a fraction outside the range */
        assert_int_equal(rm_afrac_from_volt(am + 1000, am), RM_AFRAC_ONE);
        assert_int_equal(rm_afrac_from_volt(INT32_MIN, am), -RM_AFRAC_ONE);
        assert_int_equal(rm_volt_from_afrac(RM_AFRAC_ONE + 1, am), am);
        assert_int_equal(rm_volt_from_afrac(INT32_MIN, am), -am);
        /* symmetric: rounding is half away from zero for negatives too */
        for (int32_t v = 1; v < 5000; v += 37) {
            assert_int_equal(rm_afrac_from_volt(-v, am), -rm_afrac_from_volt(v, am));
            assert_int_equal(rm_volt_from_afrac(-v, am), -rm_volt_from_afrac(v, am));
        }
    }
    /* half LSB: A_max = 2^20 raw (512 V): f = v / 2, so v = 1 -> 0.5 -> 1, v = -1 -> -1 */
    assert_int_equal(rm_afrac_from_volt(1, 1 << 20), 1);
    assert_int_equal(rm_afrac_from_volt(-1, 1 << 20), -1);
    assert_int_equal(rm_volt_from_afrac(1, 1 << 18), 1); /* 0.5 V-LSB -> 1 */
    assert_int_equal(rm_volt_from_afrac(-1, 1 << 18), -1);
    assert_int_equal(rm_afrac_from_volt(100, 0), 0); /* no A_max: 0, no division */
    assert_int_equal(rm_volt_from_afrac(100, -5), 0);
}

static uint32_t lcg(uint32_t *s)
{
    *s = *s * 1664525U + 1013904223U;
    return *s;
}

static void test_afrac_round_trip(void **st)
{
    (void)st;
    uint32_t seed = 12345U;
    for (int n = 0; n < 200000; n++) {
        const int32_t am = RM_VOLT_ONE + (int32_t)(lcg(&seed) % (uint32_t)(RM_A_MAX_LIMIT - RM_VOLT_ONE + 1));
        const int32_t v = (int32_t)(lcg(&seed) % (uint32_t)(2 * am + 1)) - am;
        const int32_t f = rm_afrac_from_volt(v, am);
        assert_true(f >= -RM_AFRAC_ONE && f <= RM_AFRAC_ONE);
        /* v -> f -> v: within half a fraction LSB (am / 2^20 volt LSB) + 1 */
        const int64_t dv = (int64_t)rm_volt_from_afrac(f, am) - v;
        assert_true(llabs(dv) <= am / (2 * RM_AFRAC_ONE) + 1);
        /* f -> v -> f: within half a volt LSB (2^18 / am fraction LSB) + 1 */
        const int32_t g = (int32_t)(lcg(&seed) % (uint32_t)(2 * RM_AFRAC_ONE + 1)) - RM_AFRAC_ONE;
        const int32_t w = rm_volt_from_afrac(g, am);
        assert_true(w >= -am && w <= am);
        const int64_t df = (int64_t)rm_afrac_from_volt(w, am) - g;
        assert_true(llabs(df) <= (RM_AFRAC_ONE / 2) / am + 1);
        /* the finer side's round trip is exact */
        if (am >= RM_AFRAC_ONE) {
            assert_int_equal(df, 0);
        } else {
            assert_int_equal(dv, 0);
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_shr_round_half_away), cmocka_unit_test(test_saturation),
        cmocka_unit_test(test_mul_q_rounding), cmocka_unit_test(test_div), cmocka_unit_test(test_conversions),
        cmocka_unit_test(test_afrac_extremes), cmocka_unit_test(test_afrac_round_trip),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
