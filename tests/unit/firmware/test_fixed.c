/* Fixed-point helpers: rounding (also negatives), saturation, overflow, division refusals. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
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
    assert_int_equal(RM_A_MAX_WIRE <= RM_VOLT_WIRE_MAX, 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_shr_round_half_away), cmocka_unit_test(test_saturation),
        cmocka_unit_test(test_mul_q_rounding), cmocka_unit_test(test_div), cmocka_unit_test(test_conversions),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
