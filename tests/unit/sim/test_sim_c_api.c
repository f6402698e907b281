/* The sim's C API as the firmware tests use it: constructors, interfaces, remnant curve,
 * gain, seeded noise, and the error returns for bad arguments. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include <cmocka.h>

#include "remnant/sim_c.h"

enum { N = 40 };
static const double A_MAX = 400.0;

static void constructors_reject_bad_arguments(void **state) {
    (void)state;
    double w[N * N] = {0};
    assert_null(rs_plant_new_uniform(1, A_MAX, 0));
    assert_null(rs_plant_new_uniform(N, 0.0, 0));
    assert_null(rs_plant_new_uniform(N, NAN, 1));
    assert_null(rs_plant_new_gaussian(N, A_MAX, 10.0, 0.0, 100.0, 0));
    assert_null(rs_plant_new_weights(N, A_MAX, NULL, 0));
    w[3 * N + 1] = -0.1; /* negative weight */
    assert_null(rs_plant_new_weights(N, A_MAX, w, 0));
    w[3 * N + 1] = 0.0;
    w[1 * N + 3] = 0.1; /* above the diagonal */
    assert_null(rs_plant_new_weights(N, A_MAX, w, 0));
}

static void null_handle_is_an_error_not_a_crash(void **state) {
    (void)state;
    double out[4];
    assert_true(rs_plant_n(NULL) < 0);
    assert_true(isnan(rs_plant_a_max(NULL)));
    assert_true(rs_plant_weights(NULL, out, 4) < 0);
    assert_true(isnan(rs_plant_apply(NULL, 1.0)));
    assert_true(isnan(rs_plant_output(NULL)));
    assert_true(isnan(rs_plant_measure(NULL)));
    assert_true(isnan(rs_plant_remnant(NULL, 1.0, -1)));
    assert_true(rs_plant_set_random_interface(NULL, 1, 3) < 0);
    assert_true(isnan(rs_plant_slope(NULL, 1.0, -1)));
    assert_true(isnan(rs_plant_rho_inv(NULL, 0.0, -1)));
    assert_true(rs_plant_reachable_levels(NULL, -1, out, 4) < 0);
    rs_plant_set_positive_saturation(NULL);
    rs_plant_set_gain(NULL, 2.0);
    rs_plant_set_noise(NULL, 0.1, 1);
    rs_plant_set_negative_saturation(NULL);
    rs_plant_free(NULL);
}

static void weights_round_trip(void **state) {
    (void)state;
    double w[N * N] = {0}, back[N * N];
    for (int i = 0; i < N; ++i)
        for (int j = 0; j <= i; ++j) w[i * N + j] = 1.0 + (i * 7 + j * 3) % 5;
    rs_plant *p = rs_plant_new_weights(N, A_MAX, w, 1);
    assert_non_null(p);
    assert_int_equal(rs_plant_n(p), N);
    assert_true(rs_plant_a_max(p) == A_MAX);
    assert_true(rs_plant_weights(p, back, N * N - 1) < 0); /* too small */
    assert_int_equal(rs_plant_weights(p, back, N * N), N * N);
    assert_memory_equal(w, back, sizeof w);
    rs_plant_free(p);
}

static void remnant_is_monotone_and_leaves_the_state(void **state) {
    (void)state;
    rs_plant *p = rs_plant_new_gaussian(N, A_MAX, 40.0, 60.0, 150.0, 0);
    assert_non_null(p);
    assert_int_equal(rs_plant_set_random_interface(p, 42, 6), 0);
    const double y_before = rs_plant_output(p);
    double prev = -INFINITY;
    for (int k = 0; k <= 100; ++k) {
        const double y = rs_plant_remnant(p, A_MAX * k / 100.0, -1);
        assert_true(y >= prev);
        prev = y;
    }
    assert_true(prev > rs_plant_remnant(p, 0.0, -1));
    prev = -INFINITY;
    for (int k = 100; k >= 0; --k) {
        const double y = rs_plant_remnant(p, -A_MAX * k / 100.0, 1);
        assert_true(y >= prev);
        prev = y;
    }
    assert_true(rs_plant_output(p) == y_before);
    assert_true(isnan(rs_plant_remnant(p, 10.0, 2)));
    assert_true(isnan(rs_plant_remnant(p, NAN, -1)));
    rs_plant_free(p);
}

static void saturation_and_apply(void **state) {
    (void)state;
    rs_plant *p = rs_plant_new_uniform(N, A_MAX, 0);
    assert_non_null(p);
    assert_true(fabs(rs_plant_output(p) + 1.0) < 1e-12); /* starts negatively saturated */
    assert_true(fabs(rs_plant_apply(p, A_MAX) - 1.0) < 1e-12);
    assert_true(isnan(rs_plant_apply(p, NAN)));
    assert_true(fabs(rs_plant_output(p) - 1.0) < 1e-12); /* NaN changed nothing */
    /* back to 0: the relays with beta > 0 (20 of 40 columns) switch off */
    const double up = (double)(N * (N + 1) / 2 - (N / 2) * (N / 2 + 1) / 2) / (N * (N + 1) / 2);
    assert_true(fabs(rs_plant_apply(p, 0.0) - (2.0 * up - 1.0)) < 1e-12);
    rs_plant_set_negative_saturation(p);
    assert_true(fabs(rs_plant_output(p) + 1.0) < 1e-12);
    rs_plant_free(p);
}

static void slope_inverse_and_levels(void **state) {
    (void)state;
    rs_plant *p = rs_plant_new_uniform(N, A_MAX, 0);
    /* uniform, centres: slope = 2 * (N/2 relays of 1/(N(N+1)/2)) / h on [0, a_max], h = 2 a_max / N */
    const double h = 2 * A_MAX / N;
    const double slope = 2.0 * (N / 2) / (N * (N + 1) / 2.0) / h;
    assert_true(fabs(rs_plant_slope(p, 123.0, -1) - slope) < 1e-12);
    assert_true(fabs(rs_plant_slope(p, 0.0, 1) - slope) < 1e-12);
    /* a whole cell: the remnant rises by h * slope across one threshold */
    assert_true(fabs(rs_plant_remnant(p, 3 * h, -1) - rs_plant_remnant(p, 2 * h, -1) - h * slope) < 1e-12);
    const double A = 217.0, y = rs_plant_remnant(p, A, -1), Ai = rs_plant_rho_inv(p, y, -1);
    assert_true(Ai <= A && A - Ai <= h);
    assert_true(rs_plant_remnant(p, Ai, -1) == y);
    assert_true(rs_plant_rho_inv(p, 5.0, -1) == A_MAX);
    assert_true(rs_plant_rho_inv(p, -5.0, 1) == -A_MAX);
    assert_true(isnan(rs_plant_slope(p, 1.0, 3)));
    double levels[N + 8];
    const int count = rs_plant_reachable_levels(p, -1, NULL, 0);
    assert_int_equal(count, N / 2 + 1);
    assert_int_equal(rs_plant_reachable_levels(p, -1, levels, N + 8), count);
    for (int k = 1; k < count; ++k) assert_true(fabs(levels[k] - levels[k - 1] - h * slope) < 1e-12);
    assert_true(rs_plant_reachable_levels(p, -1, NULL, 3) < 0);
    rs_plant_set_positive_saturation(p);
    assert_true(fabs(rs_plant_output(p) - 1.0) < 1e-12);
    rs_plant_free(p);
}

static void gain_scales_output_and_remnant(void **state) {
    (void)state;
    rs_plant *p = rs_plant_new_uniform(N, A_MAX, 0);
    rs_plant_apply(p, 150.0);
    const double y = rs_plant_output(p), r = rs_plant_remnant(p, 200.0, -1);
    rs_plant_set_gain(p, 1.2);
    assert_true(fabs(rs_plant_output(p) - 1.2 * y) < 1e-12);
    assert_true(fabs(rs_plant_remnant(p, 200.0, -1) - 1.2 * r) < 1e-12);
    rs_plant_free(p);
}

static void noise_is_seeded(void **state) {
    (void)state;
    rs_plant *a = rs_plant_new_uniform(N, A_MAX, 0), *b = rs_plant_new_uniform(N, A_MAX, 0);
    assert_true(rs_plant_measure(a) == rs_plant_output(a)); /* no noise by default */
    rs_plant_set_noise(a, 0.01, 7);
    rs_plant_set_noise(b, 0.01, 7);
    double sum = 0.0, sum2 = 0.0;
    int differs = 0;
    for (int k = 0; k < 2000; ++k) {
        const double ya = rs_plant_measure(a), yb = rs_plant_measure(b);
        assert_true(ya == yb);
        const double e = ya - rs_plant_output(a);
        differs += e != 0.0;
        sum += e;
        sum2 += e * e;
    }
    assert_true(differs > 1990);
    assert_true(fabs(sum / 2000) < 0.001);
    assert_true(fabs(sqrt(sum2 / 2000) - 0.01) < 0.001);
    rs_plant_set_noise(b, 0.01, 8);
    rs_plant_set_noise(a, 0.01, 7);
    assert_true(rs_plant_measure(a) != rs_plant_measure(b));
    rs_plant_free(a);
    rs_plant_free(b);
}

static void random_interface_is_seeded(void **state) {
    (void)state;
    rs_plant *a = rs_plant_new_uniform(N, A_MAX, 1), *b = rs_plant_new_uniform(N, A_MAX, 1);
    assert_int_equal(rs_plant_set_random_interface(a, 5, 7), 0);
    assert_int_equal(rs_plant_set_random_interface(b, 5, 7), 0);
    assert_true(rs_plant_output(a) == rs_plant_output(b));
    assert_true(rs_plant_remnant(a, 0.0, 0) == rs_plant_remnant(b, 0.0, 0));
    assert_int_equal(rs_plant_set_random_interface(b, 6, 7), 0);
    assert_true(rs_plant_output(a) != rs_plant_output(b));
    assert_true(rs_plant_set_random_interface(a, 5, -1) < 0);
    rs_plant_free(a);
    rs_plant_free(b);
}

int main(void) {
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(constructors_reject_bad_arguments),
        cmocka_unit_test(null_handle_is_an_error_not_a_crash),
        cmocka_unit_test(weights_round_trip),
        cmocka_unit_test(remnant_is_monotone_and_leaves_the_state),
        cmocka_unit_test(saturation_and_apply),
        cmocka_unit_test(slope_inverse_and_levels),
        cmocka_unit_test(gain_scales_output_and_remnant),
        cmocka_unit_test(noise_is_seeded),
        cmocka_unit_test(random_interface_is_seeded),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
