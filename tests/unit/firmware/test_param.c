/* The core's parameter table (SET_PARAM / GET_PARAM): every parameter of the schema with its
 * default, range and scope (read back from the generated RM_WIRE_PARAMS, not retyped here), the
 * node's cross-checks (a0, a1 <= A_max, n_amp <= channels, the combined gain), read-only a_max,
 * GET_PARAM per channel / node, and that every rejected command leaves the core byte-identical. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <cmocka.h>

#include "remnant/remnant_core.h"
#include "remnant_wire.h"

#define CHANNELS 8

static _Alignas(8) uint8_t blob[RM_TABLE_BLOB_BYTES], blob_hg[RM_TABLE_BLOB_BYTES];
static rm_table_t tab, tab_hg;
static rm_core_t core, snap;

typedef struct row {
    const char *name;
    uint8_t id, scope, readonly;
    int32_t min, max, dflt;
} row_t;
#define ROW(NAME, id, scope, min, max, dflt, ro) {#NAME, id, scope, ro, min, max, dflt},
static const row_t rows[] = {RM_WIRE_PARAMS(ROW)};
#define NROWS (sizeof rows / sizeof rows[0])

static int setup(void **st)
{
    (void)st;
    if (rm_table_build_uniform(blob, sizeof blob, RM_VOLTS(400), &tab) != 0) return -1;
    /* a channel table whose gain (30000) leaves little room for the channel gain */
    if (rm_table_build_uniform(blob_hg, sizeof blob_hg, RM_VOLTS(400), NULL) != 0) return -1;
    rm_table_put_header(blob_hg, RM_VOLTS(400), 30000 * RM_GAIN_ONE, 0);
    rm_table_put_crc(blob_hg, sizeof blob_hg);
    return rm_table_from_blob(blob_hg, sizeof blob_hg, &tab_hg) == 0 ? 0 : -1;
}

static void init_core(void)
{
    rm_core_config_t cfg;
    rm_core_config_default(&cfg);
    cfg.table = &tab;
    cfg.channels = CHANNELS;
    cfg.n_amp = CHANNELS;
    assert_int_equal(rm_core_init(&core, &cfg), 0);
}

static int set(uint16_t first, uint16_t count, uint8_t id, int32_t v)
{
    const rm_command_t c = {.opcode = RM_OP_SET_PARAM, .channel_first = first, .channel_count = count, .param_id = id, .value = v};
    return rm_core_command(&core, &c);
}

static int32_t get(uint8_t id, uint16_t ch)
{
    int32_t v = 0x5A5A5A5A;
    assert_int_equal(rm_core_get_param(&core, id, ch, &v), 0);
    return v;
}

/* The command is refused with err and the core is byte-identical. */
static void expect_refused(uint16_t first, uint16_t count, uint8_t id, int32_t v, int err)
{
    memcpy(&snap, &core, sizeof core);
    assert_int_equal(set(first, count, id, v), -err);
    assert_memory_equal(&snap, &core, sizeof core);
}

/* The largest value the node accepts: the schema's max, or what max_is names. */
static int32_t node_max(const row_t *r)
{
    if (r->id == RM_PARAM_A0 || r->id == RM_PARAM_A1) return core.a_max;
    if (r->id == RM_PARAM_N_AMP) return CHANNELS; /* the amplifiers the node was initialized with */
    if (r->id == RM_PARAM_SLEW) return (int32_t)RM_SLEW_LIMIT; /* the build's hard limit */
    return r->max;
}

/* The error beyond the node's maximum: a hard limit (limits.h) or the schema's / node's range. */
static int beyond_max_err(const row_t *r)
{
    return r->id == RM_PARAM_SLEW ? RM_ERR_HARD_LIMIT : RM_ERR_BAD_PARAM; /* n_amp: > channels first */
}

static void test_defaults_are_the_schema(void **st)
{
    (void)st;
    init_core();
    assert_int_equal(NROWS, RM_WIRE_PARAM_COUNT);
    for (size_t k = 0; k < NROWS; k++) {
        const row_t *r = &rows[k];
        const int32_t want = r->id == RM_PARAM_A_MAX ? tab.a_max : r->dflt;
        for (uint16_t ch = 0; ch < CHANNELS; ch++) {
            assert_int_equal(get(r->id, ch), want);
        }
    }
    rm_law_params_t p;
    rm_law_params_default(&p);
    assert_int_equal(p.tol, RM_WIRE_PARAM_TOL_DEFAULT);
    assert_int_equal(p.max_iter, RM_WIRE_PARAM_MAX_ITER_DEFAULT);
    rm_core_config_t cfg;
    rm_core_config_default(&cfg);
    assert_int_equal(cfg.timeout_us, RM_WIRE_PARAM_TIMEOUT_US_DEFAULT);
    assert_int_equal(cfg.n_amp, RM_WIRE_PARAM_N_AMP_DEFAULT);
}

/* Every writable parameter: min and the node's max are accepted and read back; one beyond either
 * end is refused and changes nothing. */
static void test_ranges_are_the_schema(void **st)
{
    (void)st;
    int checked = 0, readonly = 0;
    for (size_t k = 0; k < NROWS; k++) {
        const row_t *r = &rows[k];
        readonly += r->readonly;
        if (r->readonly) continue;
        init_core();
        const int32_t hi = node_max(r);
        assert_true(hi >= r->min);
        for (int end = 0; end < 2; end++) {
            const int32_t v = end ? hi : r->min;
            assert_int_equal(set(0, 0, r->id, v), 0);
            for (uint16_t ch = 0; ch < CHANNELS; ch++) assert_int_equal(get(r->id, ch), v);
        }
        if (r->min > INT32_MIN) expect_refused(0, 0, r->id, r->min - 1, RM_ERR_BAD_PARAM);
        if (hi < r->max) expect_refused(0, 0, r->id, hi + 1, beyond_max_err(r)); /* the node's cross-check */
        else if (hi < INT32_MAX) expect_refused(0, 0, r->id, hi + 1, RM_ERR_BAD_PARAM);
        if (hi < r->max) expect_refused(0, 0, r->id, r->max, beyond_max_err(r));
        checked++;
    }
    assert_int_equal(readonly, 7); /* a_max, v_now, target, fault_cause, remnant, mirror_iterations, mirror_clamped */
    assert_int_equal(checked, RM_WIRE_PARAM_COUNT - readonly);
    /* a_max <= 2000 V: the schema's a0 max is the limit, the node's is its table's */
    assert_int_equal(RM_WIRE_PARAM_A0_MAX, RM_A_MAX_LIMIT);
}

static void test_a_max_read_only(void **st)
{
    (void)st;
    init_core();
    assert_int_equal(get(RM_PARAM_A_MAX, 0), RM_VOLTS(400));
    assert_int_equal(get(RM_PARAM_A_MAX, 999), RM_VOLTS(400)); /* node scope: channel ignored */
    expect_refused(0, 0, RM_PARAM_A_MAX, RM_VOLTS(400), RM_ERR_BAD_PARAM);
    expect_refused(0, 0, RM_PARAM_A_MAX, RM_VOLTS(200), RM_ERR_BAD_PARAM);
}

/* the channel's state read back by GET_PARAM, never written by SET_PARAM */
static void test_channel_state_read_only(void **st)
{
    (void)st;
    init_core();
    const uint8_t ids[] = {RM_PARAM_V_NOW, RM_PARAM_TARGET, RM_PARAM_FAULT_CAUSE, RM_PARAM_REMNANT};
    for (size_t k = 0; k < sizeof ids; k++) {
        assert_int_equal(get(ids[k], 1), 0);
        expect_refused(0, 0, ids[k], 0, RM_ERR_BAD_PARAM);
    }
    const rm_target_t t = {1, RM_Y_ONE / 4};
    assert_int_equal(rm_core_set_targets(&core, &t, 1), 0);
    assert_int_equal(get(RM_PARAM_TARGET, 1), RM_Y_ONE / 4);
    assert_int_equal(get(RM_PARAM_TARGET, 0), 0);
    int32_t v = 0;
    assert_int_equal(rm_core_get_param(&core, RM_PARAM_V_NOW, CHANNELS, &v), -RM_ERR_BAD_CHANNEL);
}

static void test_get_param(void **st)
{
    (void)st;
    init_core();
    /* channel scope: SET on channel 3 only, GET per channel */
    assert_int_equal(set(3, 1, RM_PARAM_TOL, 2000), 0);
    assert_int_equal(get(RM_PARAM_TOL, 3), 2000);
    assert_int_equal(get(RM_PARAM_TOL, 2), RM_WIRE_PARAM_TOL_DEFAULT);
    assert_int_equal(set(4, 2, RM_PARAM_OFFSET, -77), 0);
    assert_int_equal(get(RM_PARAM_OFFSET, 5), -77);
    assert_int_equal(get(RM_PARAM_OFFSET, 6), 0);
    assert_int_equal(core.ch[5].model.offset, tab.offset - 77);
    /* node scope: the channel is ignored, on SET too */
    assert_int_equal(set(1000, 5, RM_PARAM_SETTLE_US, 250), 0);
    assert_int_equal(get(RM_PARAM_SETTLE_US, 7), 250);
    assert_int_equal(get(RM_PARAM_SETTLE_US, 0xFFFF), 250);
    assert_int_equal(get(RM_PARAM_SLEW, 0), RM_WIRE_PARAM_SLEW_DEFAULT);
    /* refusals, *value untouched */
    int32_t v = 12345;
    assert_int_equal(rm_core_get_param(&core, RM_PARAM_TOL, CHANNELS, &v), -RM_ERR_BAD_CHANNEL);
    assert_int_equal(rm_core_get_param(&core, 0, 0, &v), -RM_ERR_BAD_PARAM);
    assert_int_equal(rm_core_get_param(&core, 11, 0, &v), -RM_ERR_BAD_PARAM);
    assert_int_equal(rm_core_get_param(&core, RM_WIRE_PARAM_ID_MAX + 1, 0, &v), -RM_ERR_BAD_PARAM);
    assert_int_equal(v, 12345);
    assert_int_equal(rm_core_get_param(&core, RM_PARAM_TOL, 0, NULL), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_core_get_param(NULL, RM_PARAM_TOL, 0, &v), -RM_ERR_INVALID_ARGUMENT);
    /* rm_core_command has no value to answer with: GET_PARAM is the port's (rm_core_get_param) */
    memcpy(&snap, &core, sizeof core);
    const rm_command_t g = {.opcode = RM_OP_GET_PARAM, .param_id = RM_PARAM_TOL};
    assert_int_equal(rm_core_command(&core, &g), -RM_ERR_BAD_OPCODE);
    assert_memory_equal(&snap, &core, sizeof core);
}

/* A SET_PARAM that one addressed channel refuses changes no channel. */
static void test_all_or_nothing(void **st)
{
    (void)st;
    init_core();
    assert_int_equal(rm_core_set_channel_model(&core, 2, &tab_hg, RM_GAIN_ONE, 0), 0);
    /* gain 2 on channels 0..3: channel 2's combined gain 60000 does not fit Q16.16 */
    expect_refused(0, 4, RM_PARAM_GAIN, 2 * RM_GAIN_ONE, RM_ERR_BAD_PARAM);
    expect_refused(0, 0, RM_PARAM_GAIN, 2 * RM_GAIN_ONE, RM_ERR_BAD_PARAM);
    /* the channels without it accept it */
    assert_int_equal(set(3, 5, RM_PARAM_GAIN, 2 * RM_GAIN_ONE), 0);
    assert_int_equal(core.ch[3].model.gain, 2 * tab.gain);
    assert_int_equal(get(RM_PARAM_GAIN, 2), RM_GAIN_ONE);
    /* a bad range is refused before any value is looked at */
    expect_refused(6, 3, RM_PARAM_TOL, 2000, RM_ERR_BAD_CHANNEL);
    expect_refused(CHANNELS, 0, RM_PARAM_TOL, 2000, RM_ERR_BAD_CHANNEL);
    /* node: n_amp above the channels, unknown ids */
    expect_refused(0, 0, RM_PARAM_N_AMP, CHANNELS + 1, RM_ERR_BAD_PARAM);
    expect_refused(0, 0, 0, 1, RM_ERR_BAD_PARAM);
    expect_refused(0, 0, 37, 1, RM_ERR_BAD_PARAM);
    expect_refused(0, 0, 255, 1, RM_ERR_BAD_PARAM);
}

/* The combined gain is rounded (half away from zero) the same way by SET_PARAM and by the
 * channel model (rm_model_calibration), never truncated. */
static void test_gain_rounding_one_way(void **st)
{
    (void)st;
    static _Alignas(8) uint8_t b[RM_TABLE_BLOB_BYTES];
    static rm_table_t t;
    assert_int_equal(rm_table_build_uniform(b, sizeof b, RM_VOLTS(400), NULL), 0);
    rm_table_put_header(b, RM_VOLTS(400), RM_GAIN_ONE + 1, 0); /* 65537 */
    rm_table_put_crc(b, sizeof b);
    assert_int_equal(rm_table_from_blob(b, sizeof b, &t), 0);
    rm_core_config_t cfg;
    rm_core_config_default(&cfg);
    cfg.table = &t;
    cfg.channels = 2;
    cfg.n_amp = 2;
    assert_int_equal(rm_core_init(&core, &cfg), 0);
    const int32_t g = RM_GAIN_ONE + RM_GAIN_ONE / 2; /* 1.5: 65537 * 1.5 = 98305.5 */
    assert_int_equal(set(0, 1, RM_PARAM_GAIN, g), 0);
    assert_int_equal(rm_core_set_channel_model(&core, 1, NULL, g, 0), 0);
    assert_int_equal(core.ch[0].model.gain, 98306);
    assert_int_equal(core.ch[1].model.gain, 98306);
    int32_t mg = 0, mo = 0;
    assert_int_equal(rm_model_calibration(&t, g, 5, &mg, &mo), 0);
    assert_int_equal(mg, 98306);
    assert_int_equal(mo, 5);
    assert_int_equal(rm_model_calibration(&t, 0, 0, &mg, &mo), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_model_calibration(&t, INT32_MAX, 0, &mg, &mo), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(get(RM_PARAM_GAIN, 1), g);
}

static void test_init_checks_node_params(void **st)
{
    (void)st;
    rm_core_config_t cfg;
    rm_core_config_default(&cfg);
    cfg.table = &tab;
    cfg.channels = CHANNELS;
    cfg.timeout_us = (uint32_t)RM_WIRE_PARAM_TIMEOUT_US_MAX + 1U;
    assert_int_equal(rm_core_init(&core, &cfg), -RM_ERR_INVALID_ARGUMENT);
    cfg.timeout_us = RM_WIRE_PARAM_TIMEOUT_US_MAX;
    assert_int_equal(rm_core_init(&core, &cfg), 0);
    cfg.n_amp = CHANNELS + 1;
    assert_int_equal(rm_core_init(&core, &cfg), -RM_ERR_INVALID_ARGUMENT);
    cfg.n_amp = 1;
    cfg.settle_us = 0x80000000U;
    assert_int_equal(rm_core_init(&core, &cfg), -RM_ERR_INVALID_ARGUMENT);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults_are_the_schema), cmocka_unit_test(test_ranges_are_the_schema),
        cmocka_unit_test(test_a_max_read_only),         cmocka_unit_test(test_get_param),
        cmocka_unit_test(test_channel_state_read_only),
        cmocka_unit_test(test_all_or_nothing),          cmocka_unit_test(test_gain_rounding_one_way),
        cmocka_unit_test(test_init_checks_node_params),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
