/* CMocka tests of firmware/can (the glue between CAN frames and the core), with the real core
 * and a tiny plant that answers measure=1 segments with the model's remnant. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "remnant/can/glue.h"
#include "remnant_can.h"
#include "tablefile.h"

#define NODE 3U
#define CHANNELS 8U
#define T0 1000U
#define MAXF 512

typedef struct fixture {
    rm_core_t core;
    rm_can_glue_t glue;
    rm_table_t table;
    uint8_t *blob;
    uint32_t now;
    rm_can_frame_t f[MAXF];
    size_t nf;
    /* tiny plant */
    int32_t v[CHANNELS];
    int32_t ext[CHANNELS];  /* extreme voltage since the last reset */
    int last_reset[CHANNELS]; /* -1: last reset to -A_max, +1: to +A_max */
} fixture_t;

static int setup(void **state)
{
    fixture_t *x = calloc(1, sizeof *x);
    rm_core_config_t cfg;
    char msg[128];
    assert_non_null(x);
    assert_int_equal(rm_tablefile_uniform(400, &x->table, &x->blob, msg, sizeof msg), 0);
    rm_core_config_default(&cfg);
    cfg.table = &x->table;
    cfg.channels = CHANNELS;
    cfg.n_amp = 2;
    cfg.slew = 400; /* 1 ms per 400 V */
    assert_int_equal(rm_core_init(&x->core, &cfg), 0);
    x->now = T0;
    for (int c = 0; c < (int)CHANNELS; c++) {
        x->last_reset[c] = -1;
    }
    assert_int_equal(rm_can_glue_init(&x->glue, NODE, CHANNELS, x->now), 0);
    *state = x;
    return 0;
}

static int teardown(void **state)
{
    fixture_t *x = *state;
    free(x->blob);
    free(x);
    return 0;
}

/* ---------------------------------------------------------------- helpers */
static int rx(fixture_t *x, uint32_t base, const uint8_t *data, uint8_t len)
{
    return rm_can_handle_frame(&x->glue, &x->core, x->now, rm_can_id(base, NODE), data, len);
}

static int command(fixture_t *x, uint8_t op, uint8_t seq, uint16_t first, uint16_t count,
                   uint8_t law, uint8_t param, int32_t value)
{
    struct remnant_can_node_command_t c;
    uint8_t d[12];
    (void)remnant_can_node_command_init(&c);
    c.opcode = op;
    c.seq = seq;
    c.channel_first = first;
    c.channel_count = count;
    c.law = law;
    c.param_id = param;
    c.value = value;
    assert_int_equal(remnant_can_node_command_pack(d, &c, sizeof d), 12);
    return rx(x, REMNANT_CAN_NODE_COMMAND_FRAME_ID, d, 12);
}

/* Collect every frame the glue has now. */
static size_t drain(fixture_t *x)
{
    x->nf = 0;
    while (x->nf < MAXF && rm_can_poll_tx(&x->glue, &x->core, x->now, &x->f[x->nf]) == 1) {
        x->nf++;
    }
    assert_true(x->nf < MAXF);
    return x->nf;
}

static const rm_can_frame_t *find(const fixture_t *x, uint32_t base, size_t nth)
{
    for (size_t i = 0; i < x->nf; i++) {
        if (rm_can_base(x->f[i].id) == base && nth-- == 0U) {
            return &x->f[i];
        }
    }
    return NULL;
}

static size_t count_of(const fixture_t *x, uint32_t base)
{
    size_t n = 0;
    for (size_t i = 0; i < x->nf; i++) {
        n += rm_can_base(x->f[i].id) == base ? 1U : 0U;
    }
    return n;
}

static struct remnant_can_command_ack_t ack_of(const rm_can_frame_t *f)
{
    struct remnant_can_command_ack_t a;
    assert_non_null(f);
    assert_int_equal(f->id, rm_can_id(REMNANT_CAN_COMMAND_ACK_FRAME_ID, NODE));
    assert_int_equal(f->len, 8);
    assert_int_equal(remnant_can_command_ack_unpack(&a, f->data, f->len), 0);
    return a;
}

static struct remnant_can_node_error_t error_of(const rm_can_frame_t *f)
{
    struct remnant_can_node_error_t e;
    assert_non_null(f);
    assert_int_equal(f->id, rm_can_id(REMNANT_CAN_NODE_ERROR_FRAME_ID, NODE));
    assert_int_equal(remnant_can_node_error_unpack(&e, f->data, f->len), 0);
    return e;
}

static void expect_single_ack(fixture_t *x, uint8_t seq, uint8_t op, int result, uint32_t detail)
{
    drain(x);
    assert_int_equal(count_of(x, REMNANT_CAN_COMMAND_ACK_FRAME_ID), 1);
    struct remnant_can_command_ack_t a = ack_of(find(x, REMNANT_CAN_COMMAND_ACK_FRAME_ID, 0));
    assert_int_equal(a.seq, seq);
    assert_int_equal(a.opcode, op);
    assert_int_equal(a.result, result);
    assert_int_equal(a.detail, detail);
}

static void measurements(fixture_t *x, uint8_t seq, const uint16_t *ch, const int32_t *y,
                         uint8_t count, uint8_t len)
{
    struct remnant_can_measurements_t m;
    uint8_t d[64];
    uint16_t c[15] = {0};
    int32_t v[15] = {0};
    memcpy(c, ch, sizeof c[0] * (count > 15 ? 15 : count));
    memcpy(v, y, sizeof v[0] * (count > 15 ? 15 : count));
    (void)remnant_can_measurements_init(&m);
    m.count = count;
    m.seq = seq;
#define M(k) m.meas##k##_channel = c[k]; m.meas##k##_remnant = v[k]
    M(0); M(1); M(2); M(3); M(4); M(5); M(6); M(7); M(8); M(9); M(10); M(11); M(12); M(13); M(14);
#undef M
    assert_int_equal(remnant_can_measurements_pack(d, &m, sizeof d), 64);
    (void)rx(x, REMNANT_CAN_MEASUREMENTS_FRAME_ID, d, len);
}

/* The tiny plant: applies drive frames, answers measure=1 segments with rho(peak) of the
 * channel's model (exact model: the controller converges fast). */
static size_t plant(fixture_t *x)
{
    size_t segs = 0;
    rm_can_frame_t frames[MAXF];
    size_t nf = x->nf;
    memcpy(frames, x->f, sizeof frames[0] * nf);
    for (size_t i = 0; i < nf; i++) {
        struct remnant_can_drive_segments_t d;
        uint16_t ch[15], mch[15];
        uint8_t me[15];
        int32_t v[15], my[15];
        uint8_t nm = 0;
        if (rm_can_base(frames[i].id) != REMNANT_CAN_DRIVE_SEGMENTS_FRAME_ID) {
            continue;
        }
        assert_int_equal(frames[i].len, 64);
        assert_int_equal(frames[i].fd, 1);
        assert_int_equal(remnant_can_drive_segments_unpack(&d, frames[i].data, 64), 0);
        assert_true(d.count >= 1 && d.count <= 15);
        assert_int_equal(d.slew, rm_core_slew(&x->core));
#define S(k) ch[k] = d.seg##k##_channel; me[k] = d.seg##k##_measure; v[k] = d.seg##k##_voltage
        S(0); S(1); S(2); S(3); S(4); S(5); S(6); S(7); S(8); S(9); S(10); S(11); S(12); S(13); S(14);
#undef S
        for (uint8_t k = 0; k < d.count; k++) {
            assert_true(ch[k] < CHANNELS);
            assert_true(v[k] >= -x->table.a_max && v[k] <= x->table.a_max);
            const uint16_t c = ch[k];
            x->v[c] = v[k];
            if (v[k] == -x->table.a_max || v[k] == x->table.a_max) {
                x->last_reset[c] = v[k] < 0 ? -1 : 1;
                x->ext[c] = 0;
            } else if (x->last_reset[c] < 0 ? v[k] > x->ext[c] : v[k] < x->ext[c]) {
                x->ext[c] = v[k];
            }
            if (me[k]) {
                const rm_model_t *mdl = rm_core_channel_model(&x->core, c);
                int32_t y = 0;
                assert_int_equal(rm_model_rho(mdl, x->ext[c], x->last_reset[c], &y), 0);
                mch[nm] = ch[k];
                my[nm] = y;
                nm++;
            }
            segs++;
        }
        if (nm > 0) {
            measurements(x, d.seq, mch, my, nm, 64);
        }
    }
    return segs;
}

/* ---------------------------------------------------------------- tests */
static void test_init_and_rx_ids(void **state)
{
    fixture_t *x = *state;
    uint32_t ids[4] = {0};
    rm_can_glue_t g;
    assert_int_equal(rm_can_rx_ids(&x->glue, ids, 4), 3);
    assert_int_equal(ids[0], 0x023);
    assert_int_equal(ids[1], 0x043);
    assert_int_equal(ids[2], 0x113);
    assert_int_equal(rm_can_rx_ids(&x->glue, ids, 1), 1);
    assert_int_equal(rm_can_glue_init(&g, 16, 8, 0), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_can_glue_init(&g, 0, 0, 0), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_can_glue_init(&g, 0, RM_MAX_CHANNELS + 1, 0), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_can_glue_init(NULL, 0, 1, 0), -RM_ERR_INVALID_ARGUMENT);
}

static void test_heartbeat_every_100ms(void **state)
{
    fixture_t *x = *state;
    struct remnant_can_heartbeat_t h;
    drain(x);
    assert_int_equal(x->nf, 1); /* the first heartbeat goes out at once, nothing else */
    assert_int_equal(x->f[0].id, 0x703);
    assert_int_equal(x->f[0].len, 16);
    assert_int_equal(x->f[0].fd, 1);
    assert_int_equal(remnant_can_heartbeat_unpack(&h, x->f[0].data, 16), 0);
    assert_int_equal(h.state, RM_CAN_NODE_IDLE);
    assert_int_equal(h.protocol_version, 1);
    assert_int_equal(h.channels, CHANNELS);
    assert_int_equal(h.uptime_ms, 0);
    assert_int_equal(h.frames_dropped, 0);
    x->now += 99999U;
    assert_int_equal(drain(x), 0);
    x->now += 1U;
    assert_int_equal(drain(x), 1);
    assert_int_equal(remnant_can_heartbeat_unpack(&h, x->f[0].data, 16), 0);
    assert_int_equal(h.uptime_ms, 100);
    /* a long gap gives one heartbeat, not a burst */
    x->now += 1000000U;
    assert_int_equal(drain(x), 1);
    assert_int_equal(drain(x), 0);
}

static void test_uptime_across_clock_wrap(void **state)
{
    fixture_t *x = *state;
    struct remnant_can_heartbeat_t h;
    rm_can_frame_t f;
    uint32_t t = 0xFFFF0000U;
    assert_int_equal(rm_can_glue_init(&x->glue, NODE, CHANNELS, t), 0);
    assert_int_equal(rm_can_poll_tx(&x->glue, &x->core, t, &f), 1);
    for (int i = 0; i < 50; i++) { /* 5 s in 100 ms steps, across the uint32 wrap */
        t += 100000U;
        assert_int_equal(rm_can_poll_tx(&x->glue, &x->core, t, &f), 1);
    }
    assert_int_equal(remnant_can_heartbeat_unpack(&h, f.data, f.len), 0);
    assert_int_equal(h.uptime_ms, 5000);
}

static void test_command_ack_ok(void **state)
{
    fixture_t *x = *state;
    drain(x);
    assert_int_equal(command(x, RM_OP_SELECT_LAW, 42, 2, 4, RM_LAW_SECANT, 0, 0), 0);
    expect_single_ack(x, 42, RM_OP_SELECT_LAW, 0, 4);
    /* the law change alone sends no ChannelStatus (not a stop, not an iteration); QUERY shows
     * it for channels 2..5 */
    assert_int_equal(count_of(x, REMNANT_CAN_CHANNEL_STATUS_FRAME_ID), 0);
    assert_int_equal(command(x, RM_OP_QUERY, 45, 2, 4, 0, 0, 0), 0);
    expect_single_ack(x, 45, RM_OP_QUERY, 0, 4);
    assert_int_equal(count_of(x, REMNANT_CAN_CHANNEL_STATUS_FRAME_ID), 1);
    struct remnant_can_channel_status_t s;
    const rm_can_frame_t *f = find(x, REMNANT_CAN_CHANNEL_STATUS_FRAME_ID, 0);
    assert_int_equal(remnant_can_channel_status_unpack(&s, f->data, f->len), 0);
    assert_int_equal(s.count, 4);
    assert_int_equal(s.ch0_channel, 2);
    assert_int_equal(s.ch0_law, RM_LAW_SECANT);
    assert_int_equal(s.ch3_channel, 5);
    /* count 0 = all channels; a node-wide parameter affects 0 channels */
    assert_int_equal(command(x, RM_OP_CLEAR_FAULT, 43, 0, 0, 0, 0, 0), 0);
    expect_single_ack(x, 43, RM_OP_CLEAR_FAULT, 0, CHANNELS);
    assert_int_equal(command(x, RM_OP_SET_PARAM, 44, 0, 0, 0, RM_PARAM_SLEW, 200), 0);
    expect_single_ack(x, 44, RM_OP_SET_PARAM, 0, 0);
    assert_int_equal(rm_core_slew(&x->core), 200);
}

static void test_command_rejected(void **state)
{
    fixture_t *x = *state;
    drain(x);
    const uint8_t bad_ops[] = {0, 9, 63, 64, 255};
    for (size_t i = 0; i < sizeof bad_ops; i++) {
        assert_int_equal(command(x, bad_ops[i], (uint8_t)i, 0, 0, 0, 0, 0), -RM_ERR_BAD_OPCODE);
        expect_single_ack(x, (uint8_t)i, bad_ops[i], -RM_ERR_BAD_OPCODE, bad_ops[i]);
    }
    assert_int_equal(command(x, RM_OP_SELECT_LAW, 7, 0, 0, 4, 0, 0), -RM_ERR_BAD_LAW);
    expect_single_ack(x, 7, RM_OP_SELECT_LAW, -RM_ERR_BAD_LAW, 4);
    assert_int_equal(command(x, RM_OP_START, 8, 6, 4, 0, 0, 0), -RM_ERR_BAD_CHANNEL);
    expect_single_ack(x, 8, RM_OP_START, -RM_ERR_BAD_CHANNEL, 6);
    assert_int_equal(command(x, RM_OP_QUERY, 9, 1023, 1, 0, 0, 0), -RM_ERR_BAD_CHANNEL);
    expect_single_ack(x, 9, RM_OP_QUERY, -RM_ERR_BAD_CHANNEL, 1023);
    assert_int_equal(command(x, RM_OP_SET_PARAM, 10, 0, 0, 0, 200, 1), -RM_ERR_BAD_PARAM);
    expect_single_ack(x, 10, RM_OP_SET_PARAM, -RM_ERR_BAD_PARAM, 200);
    assert_int_equal(command(x, RM_OP_SET_PARAM, 11, 0, 0, 0, RM_PARAM_MAX_ITER, 0),
                     -RM_ERR_BAD_PARAM);
    expect_single_ack(x, 11, RM_OP_SET_PARAM, -RM_ERR_BAD_PARAM, RM_PARAM_MAX_ITER);
    /* nothing was started by any of them */
    rm_node_summary_t s;
    assert_int_equal(rm_core_summary(&x->core, &s), 0);
    assert_int_equal(s.active, 0);
}

static void test_command_bad_length(void **state)
{
    fixture_t *x = *state;
    uint8_t d[64] = {RM_OP_START, 77};
    drain(x);
    for (uint8_t len = 2; len <= 64; len++) {
        if (len == 12) {
            continue;
        }
        assert_int_equal(rx(x, REMNANT_CAN_NODE_COMMAND_FRAME_ID, d, len), -RM_CAN_ERR_BAD_LENGTH);
        expect_single_ack(x, 77, RM_OP_START, -RM_CAN_ERR_BAD_LENGTH, len);
    }
    /* too short to carry a seq: a NodeError */
    assert_int_equal(rx(x, REMNANT_CAN_NODE_COMMAND_FRAME_ID, d, 1), -RM_CAN_ERR_BAD_LENGTH);
    assert_int_equal(rx(x, REMNANT_CAN_NODE_COMMAND_FRAME_ID, NULL, 0), -RM_CAN_ERR_BAD_LENGTH);
    drain(x);
    assert_int_equal(x->nf, 2);
    struct remnant_can_node_error_t e = error_of(&x->f[0]);
    assert_int_equal(e.code, -RM_CAN_ERR_BAD_LENGTH);
    assert_int_equal(e.channel, RM_CAN_NO_CHANNEL);
    assert_int_equal(e.detail, 0x023);
    /* oversize DLC and bad arguments never crash */
    assert_int_equal(rm_can_handle_frame(&x->glue, &x->core, x->now, 0x023, d, 65), 0);
    assert_int_equal(rm_can_handle_frame(&x->glue, &x->core, x->now, 0x023, NULL, 12),
                     -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_can_handle_frame(NULL, &x->core, x->now, 0x023, d, 12),
                     -RM_ERR_INVALID_ARGUMENT);
    assert_true(x->glue.count.rx_malformed >= 63);
}

static void test_other_nodes_and_messages_ignored(void **state)
{
    fixture_t *x = *state;
    uint8_t d[64] = {RM_OP_START, 1};
    drain(x);
    assert_int_equal(rm_can_handle_frame(&x->glue, &x->core, x->now, 0x024, d, 12), 0);
    assert_int_equal(rm_can_handle_frame(&x->glue, &x->core, x->now, 0x020, d, 12), 0);
    assert_int_equal(rm_can_handle_frame(&x->glue, &x->core, x->now, 0x033, d, 8), 0);
    assert_int_equal(rm_can_handle_frame(&x->glue, &x->core, x->now, 0x703, d, 16), 0);
    assert_int_equal(rm_can_handle_frame(&x->glue, &x->core, x->now, 0x1023, d, 12), 0);
    assert_int_equal(drain(x), 0);
    assert_int_equal(x->glue.count.rx_ignored, 5);
    assert_int_equal(x->glue.count.rx_frames, 0);
}

static void test_query_sends_status_of_every_channel(void **state)
{
    fixture_t *x = *state;
    drain(x);
    assert_int_equal(command(x, RM_OP_QUERY, 5, 0, 0, 0, 0, 0), 0);
    drain(x);
    assert_int_equal(count_of(x, REMNANT_CAN_COMMAND_ACK_FRAME_ID), 1);
    assert_int_equal(ack_of(find(x, REMNANT_CAN_COMMAND_ACK_FRAME_ID, 0)).detail, CHANNELS);
    assert_int_equal(count_of(x, REMNANT_CAN_CHANNEL_STATUS_FRAME_ID), 2); /* 7 + 1 */
    unsigned seen = 0;
    for (size_t i = 0; i < 2; i++) {
        struct remnant_can_channel_status_t s;
        const rm_can_frame_t *f = find(x, REMNANT_CAN_CHANNEL_STATUS_FRAME_ID, i);
        assert_int_equal(f->len, 64);
        assert_int_equal(remnant_can_channel_status_unpack(&s, f->data, 64), 0);
        assert_true(s.count >= 1 && s.count <= 7);
        uint16_t chs[7] = {s.ch0_channel, s.ch1_channel, s.ch2_channel, s.ch3_channel,
                           s.ch4_channel, s.ch5_channel, s.ch6_channel};
        for (uint8_t k = 0; k < s.count; k++) {
            seen |= 1U << chs[k];
        }
        assert_int_equal(s.ch0_state, RM_STATE_IDLE);
        assert_int_equal(s.ch0_law, RM_LAW_SAFE_SECANT);
    }
    assert_int_equal(seen, (1U << CHANNELS) - 1U);
}

static void set_targets_frame(uint8_t *d, uint8_t seq, uint8_t count, const uint16_t *ch,
                              const int32_t *y)
{
    struct remnant_can_set_targets_t m;
    uint16_t c[15] = {0};
    int32_t v[15] = {0};
    memcpy(c, ch, sizeof c[0] * (count > 15 ? 15 : count));
    memcpy(v, y, sizeof v[0] * (count > 15 ? 15 : count));
    (void)remnant_can_set_targets_init(&m);
    m.seq = seq;
    m.count = count;
#define T(k) m.tgt##k##_channel = c[k]; m.tgt##k##_target = v[k]
    T(0); T(1); T(2); T(3); T(4); T(5); T(6); T(7); T(8); T(9); T(10); T(11); T(12); T(13); T(14);
#undef T
    assert_int_equal(remnant_can_set_targets_pack(d, &m, 64), 64);
}

static void test_set_targets(void **state)
{
    fixture_t *x = *state;
    uint8_t d[64];
    const uint16_t ch[3] = {0, 5, 7};
    const int32_t y[3] = {RM_Y_ONE / 4, -RM_Y_ONE / 8, RM_Y_ONE / 2};
    rm_channel_status_t st;
    drain(x);
    set_targets_frame(d, 9, 3, ch, y);
    assert_int_equal(rx(x, REMNANT_CAN_SET_TARGETS_FRAME_ID, d, 64), 0);
    expect_single_ack(x, 9, RM_CAN_OPCODE_SET_TARGETS, 0, 3);
    assert_int_equal(rm_core_channel_status(&x->core, 5, &st), 0);
    assert_int_equal(st.target, -RM_Y_ONE / 8);
    assert_int_equal(rm_core_channel_status(&x->core, 7, &st), 0);
    assert_int_equal(st.target, RM_Y_ONE / 2);
}

static void test_set_targets_rejected(void **state)
{
    fixture_t *x = *state;
    uint8_t d[64];
    const uint16_t ch[15] = {0, 1, 8, 3};
    const int32_t y[15] = {1, 2, 3, 4};
    rm_channel_status_t st;
    drain(x);
    set_targets_frame(d, 1, 0, ch, y);
    assert_int_equal(rx(x, REMNANT_CAN_SET_TARGETS_FRAME_ID, d, 64), -RM_CAN_ERR_BAD_COUNT);
    expect_single_ack(x, 1, RM_CAN_OPCODE_SET_TARGETS, -RM_CAN_ERR_BAD_COUNT, 0);
    set_targets_frame(d, 2, 16, ch, y);
    assert_int_equal(rx(x, REMNANT_CAN_SET_TARGETS_FRAME_ID, d, 64), -RM_CAN_ERR_BAD_COUNT);
    expect_single_ack(x, 2, RM_CAN_OPCODE_SET_TARGETS, -RM_CAN_ERR_BAD_COUNT, 16);
    set_targets_frame(d, 3, 4, ch, y); /* channel 8 does not exist: nothing is applied */
    assert_int_equal(rx(x, REMNANT_CAN_SET_TARGETS_FRAME_ID, d, 64), -RM_ERR_BAD_CHANNEL);
    expect_single_ack(x, 3, RM_CAN_OPCODE_SET_TARGETS, -RM_ERR_BAD_CHANNEL, 8);
    assert_int_equal(rm_core_channel_status(&x->core, 0, &st), 0);
    assert_int_equal(st.target, 0);
    set_targets_frame(d, 4, 2, ch, y);
    assert_int_equal(rx(x, REMNANT_CAN_SET_TARGETS_FRAME_ID, d, 63), -RM_CAN_ERR_BAD_LENGTH);
    expect_single_ack(x, 4, RM_CAN_OPCODE_SET_TARGETS, -RM_CAN_ERR_BAD_LENGTH, 63);
    /* the sensor-lost value is not a target: the core refuses it */
    const int32_t lost[1] = {RM_SENSOR_LOST};
    set_targets_frame(d, 5, 1, ch, lost);
    assert_true(rx(x, REMNANT_CAN_SET_TARGETS_FRAME_ID, d, 64) < 0);
    drain(x);
    assert_int_equal(count_of(x, REMNANT_CAN_COMMAND_ACK_FRAME_ID), 1);
    assert_true(ack_of(find(x, REMNANT_CAN_COMMAND_ACK_FRAME_ID, 0)).result < 0);
    assert_int_equal(rx(x, REMNANT_CAN_SET_TARGETS_FRAME_ID, NULL, 0), -RM_CAN_ERR_BAD_LENGTH);
    drain(x);
    assert_int_equal(error_of(&x->f[0]).code, -RM_CAN_ERR_BAD_LENGTH);
}

static void test_measurements_rejected(void **state)
{
    fixture_t *x = *state;
    const uint16_t ch[15] = {1, 9, 2};
    const int32_t y[15] = {100, 200, RM_SENSOR_LOST};
    drain(x);
    measurements(x, 0, ch, y, 0, 64);
    drain(x);
    assert_int_equal(x->nf, 1);
    assert_int_equal(error_of(&x->f[0]).code, -RM_CAN_ERR_BAD_COUNT);
    assert_int_equal(error_of(&x->f[0]).detail, 0x113);
    measurements(x, 0, ch, y, 16, 64);
    drain(x);
    assert_int_equal(error_of(&x->f[0]).code, -RM_CAN_ERR_BAD_COUNT);
    measurements(x, 0, ch, y, 1, 12);
    drain(x);
    assert_int_equal(error_of(&x->f[0]).code, -RM_CAN_ERR_BAD_LENGTH);
    /* per slot: idle channel 1 (unexpected), channel 9 (bad), channel 2 sensor lost (fault) */
    measurements(x, 0, ch, y, 3, 64);
    drain(x);
    assert_int_equal(count_of(x, REMNANT_CAN_NODE_ERROR_FRAME_ID), 3);
    struct remnant_can_node_error_t e0 = error_of(find(x, REMNANT_CAN_NODE_ERROR_FRAME_ID, 0));
    struct remnant_can_node_error_t e1 = error_of(find(x, REMNANT_CAN_NODE_ERROR_FRAME_ID, 1));
    struct remnant_can_node_error_t e2 = error_of(find(x, REMNANT_CAN_NODE_ERROR_FRAME_ID, 2));
    assert_int_equal(e0.code, -RM_CAN_ERR_UNEXPECTED_MEASUREMENT);
    assert_int_equal(e0.channel, 1);
    assert_int_equal(e1.code, -RM_ERR_BAD_CHANNEL);
    assert_int_equal(e1.channel, 9);
    assert_int_equal(e2.code, -RM_CAN_ERR_SENSOR_LOST);
    assert_int_equal(e2.channel, 2);
    rm_channel_status_t st;
    assert_int_equal(rm_core_channel_status(&x->core, 2, &st), 0);
    assert_int_equal(st.state, RM_STATE_FAULT);
}

/* Run the node + tiny plant for `ms` milliseconds in 100 us steps. */
static void run(fixture_t *x, unsigned ms, size_t *segments, size_t *status_frames)
{
    for (unsigned t = 0; t < ms * 10U; t++) {
        x->now += 100U;
        drain(x);
        if (status_frames) *status_frames += count_of(x, REMNANT_CAN_CHANNEL_STATUS_FRAME_ID);
        size_t s = plant(x);
        if (segments) *segments += s;
    }
}

static void test_start_converges_and_holds(void **state)
{
    fixture_t *x = *state;
    uint8_t d[64];
    const uint16_t ch[8] = {0, 1, 2, 3, 4, 5, 6, 7};
    int32_t y[8];
    size_t segs = 0, stats = 0;
    for (int i = 0; i < 8; i++) {
        y[i] = RM_Y_MICRO(-400000 + 100000 * i); /* -0.4 .. 0.3 */
    }
    set_targets_frame(d, 1, 8, ch, y);
    assert_int_equal(rx(x, REMNANT_CAN_SET_TARGETS_FRAME_ID, d, 64), 0);
    assert_int_equal(command(x, RM_OP_START, 2, 0, 0, 0, 0, 0), 0);
    drain(x);
    assert_int_equal(count_of(x, REMNANT_CAN_COMMAND_ACK_FRAME_ID), 2);
    assert_int_equal(ack_of(find(x, REMNANT_CAN_COMMAND_ACK_FRAME_ID, 1)).result, 0);
    segs += plant(x);
    run(x, 2000, &segs, &stats);
    assert_true(segs >= 8U * 4U);
    assert_true(stats >= 1U);
    for (uint16_t c = 0; c < CHANNELS; c++) {
        rm_channel_status_t st;
        assert_int_equal(rm_core_channel_status(&x->core, c, &st), 0);
        assert_int_equal(st.state, RM_STATE_HOLD);
        assert_int_equal(st.stop_reason, RM_STOP_CONVERGED);
        assert_int_equal(x->v[c], 0); /* every pulse ended at 0 V */
    }
    /* drive frame sequence numbers count up */
    assert_true(x->glue.drive_seq > 2U);
    assert_int_equal(x->glue.count.tx_segments, segs);
}

static void test_heartbeat_not_starved_and_reports_running(void **state)
{
    fixture_t *x = *state;
    struct remnant_can_heartbeat_t h;
    size_t hb = 0;
    int running = 0;
    drain(x);
    /* slow ramps (10 V/ms: 40 ms per reset) so channels are still iterating at heartbeats */
    assert_int_equal(command(x, RM_OP_SET_PARAM, 0, 0, 0, 0, RM_PARAM_SLEW, 10), 0);
    assert_int_equal(command(x, RM_OP_SET_TARGET_ALL, 1, 0, 0, 0, 0, RM_Y_ONE / 3), 0);
    assert_int_equal(command(x, RM_OP_START, 2, 0, 0, 0, 0, 0), 0);
    for (unsigned t = 0; t < 5000; t++) { /* 500 ms */
        x->now += 100U;
        drain(x);
        for (size_t i = 0; i < x->nf; i++) {
            if (rm_can_base(x->f[i].id) == REMNANT_CAN_HEARTBEAT_FRAME_ID) {
                hb++;
                assert_int_equal(remnant_can_heartbeat_unpack(&h, x->f[i].data, 16), 0);
                running |= h.state == RM_CAN_NODE_RUNNING && h.active > 0;
            }
        }
        plant(x);
    }
    assert_true(hb >= 5 && hb <= 6);
    assert_true(running);
}

static void test_stop_finishes_pulse_then_holds(void **state)
{
    fixture_t *x = *state;
    drain(x);
    assert_int_equal(command(x, RM_OP_SET_TARGET_ALL, 1, 0, 0, 0, 0, RM_Y_ONE / 3), 0);
    assert_int_equal(command(x, RM_OP_START, 2, 0, 0, 0, 0, 0), 0);
    run(x, 3, NULL, NULL);
    assert_int_equal(command(x, RM_OP_STOP, 3, 0, 0, 0, 0, 0), 0);
    run(x, 200, NULL, NULL);
    for (uint16_t c = 0; c < CHANNELS; c++) {
        rm_channel_status_t st;
        assert_int_equal(rm_core_channel_status(&x->core, c, &st), 0);
        assert_int_equal(st.state, RM_STATE_HOLD);
        assert_int_equal(x->v[c], 0);
    }
}

static void test_shutdown_ramps_every_channel_to_zero(void **state)
{
    fixture_t *x = *state;
    drain(x);
    assert_int_equal(command(x, RM_OP_SET_TARGET_ALL, 1, 0, 0, 0, 0, RM_Y_ONE / 3), 0);
    assert_int_equal(command(x, RM_OP_START, 2, 0, 0, 0, 0, 0), 0);
    /* run until some channel is away from 0 V */
    int away = 0;
    for (int i = 0; i < 100 && !away; i++) {
        x->now += 100U;
        drain(x);
        plant(x);
        for (uint16_t c = 0; c < CHANNELS; c++) away |= x->v[c] != 0;
    }
    assert_true(away);
    assert_int_equal(rm_can_stopped(&x->glue), 0);
    assert_int_equal(rm_can_shutdown(&x->glue, &x->core, x->now), 0);
    int stopped = 0;
    int aborting = 0;
    for (int i = 0; i < 20 && !stopped; i++) {
        x->now += 100000U; /* a heartbeat each round */
        drain(x);
        for (size_t k = 0; k < x->nf; k++) {
            struct remnant_can_heartbeat_t h;
            if (rm_can_base(x->f[k].id) == REMNANT_CAN_HEARTBEAT_FRAME_ID) {
                assert_int_equal(remnant_can_heartbeat_unpack(&h, x->f[k].data, 16), 0);
                aborting |= h.state == RM_CAN_NODE_ABORTING;
            }
        }
        plant(x);
        stopped = rm_can_stopped(&x->glue);
    }
    assert_true(stopped);
    assert_true(aborting);
    for (uint16_t c = 0; c < CHANNELS; c++) {
        assert_int_equal(x->v[c], 0);
    }
}

static void test_safety_ramp_after_shutdown(void **state)
{
    fixture_t *x = *state;
    drain(x);
    /* the glue believes channel 6 is at 100 V (as if the core had lost track of it) */
    x->glue.v_last[6] = 100 * RM_VOLT_ONE;
    assert_int_equal(rm_can_shutdown(&x->glue, &x->core, x->now), 0);
    drain(x);
    assert_int_equal(count_of(x, REMNANT_CAN_DRIVE_SEGMENTS_FRAME_ID), 1);
    struct remnant_can_drive_segments_t d;
    const rm_can_frame_t *f = find(x, REMNANT_CAN_DRIVE_SEGMENTS_FRAME_ID, 0);
    assert_int_equal(remnant_can_drive_segments_unpack(&d, f->data, 64), 0);
    assert_int_equal(d.count, 1);
    assert_int_equal(d.seg0_channel, 6);
    assert_int_equal(d.seg0_voltage, 0);
    assert_int_equal(d.seg0_measure, 0);
    assert_int_equal(d.slew, rm_core_slew(&x->core));
    assert_int_equal(drain(x), 0);
    assert_int_equal(rm_can_stopped(&x->glue), 1);
}

static void test_one_slew_per_frame(void **state)
{
    fixture_t *x = *state;
    struct remnant_can_drive_segments_t d;
    drain(x);
    /* white box: a batch with two slews is split */
    const rm_segment_t segs[4] = {{RM_VOLTS(-10), 0, 100, 0}, {RM_VOLTS(-20), 1, 100, 0},
                                  {RM_VOLTS(30), 2, 50, 1}, {RM_VOLTS(0), 3, 50, 0}};
    memcpy(x->glue.seg, segs, sizeof segs);
    x->glue.seg_len = 4;
    drain(x);
    assert_int_equal(count_of(x, REMNANT_CAN_DRIVE_SEGMENTS_FRAME_ID), 2);
    assert_int_equal(remnant_can_drive_segments_unpack(&d, find(x, 0x100, 0)->data, 64), 0);
    assert_int_equal(d.count, 2);
    assert_int_equal(d.slew, 100);
    assert_int_equal(d.seg1_voltage, RM_VOLTS(-20));
    assert_int_equal(remnant_can_drive_segments_unpack(&d, find(x, 0x100, 1)->data, 64), 0);
    assert_int_equal(d.count, 2);
    assert_int_equal(d.slew, 50);
    assert_int_equal(d.seg0_channel, 2);
    assert_int_equal(d.seg0_measure, 1);
    assert_int_equal(d.seg0_voltage, RM_VOLTS(30));
    /* a segment for a channel that does not exist is never sent */
    const rm_segment_t bad[1] = {{RM_VOLTS(5), 200, 100, 0}};
    memcpy(x->glue.seg, bad, sizeof bad);
    x->glue.seg_len = 1;
    drain(x);
    assert_int_equal(count_of(x, REMNANT_CAN_DRIVE_SEGMENTS_FRAME_ID), 0);
    assert_int_equal(count_of(x, REMNANT_CAN_NODE_ERROR_FRAME_ID), 1);
}

static void test_tx_overflow_counted_and_reported(void **state)
{
    fixture_t *x = *state;
    struct remnant_can_heartbeat_t h;
    drain(x);
    for (unsigned i = 0; i < RM_CAN_TXQ_LEN + 5U; i++) {
        (void)command(x, RM_OP_CLEAR_FAULT, (uint8_t)i, 0, 0, 0, 0, 0);
    }
    assert_int_equal(x->glue.count.dropped, 5);
    drain(x);
    /* the 32 acks that fitted, then one TX_OVERFLOW NodeError once there was room */
    assert_int_equal(count_of(x, REMNANT_CAN_COMMAND_ACK_FRAME_ID), RM_CAN_TXQ_LEN);
    assert_int_equal(count_of(x, REMNANT_CAN_NODE_ERROR_FRAME_ID), 1);
    struct remnant_can_node_error_t e = error_of(find(x, REMNANT_CAN_NODE_ERROR_FRAME_ID, 0));
    assert_int_equal(e.code, -RM_CAN_ERR_TX_OVERFLOW);
    assert_int_equal(e.detail, 5);
    x->now += RM_CAN_HEARTBEAT_US;
    rm_can_note_dropped(&x->glue, 2);
    drain(x);
    assert_int_equal(count_of(x, REMNANT_CAN_COMMAND_ACK_FRAME_ID), 0);
    assert_int_equal(remnant_can_heartbeat_unpack(&h, find(x, 0x700, 0)->data, 16), 0);
    assert_int_equal(h.frames_dropped, 7);
}

/* Many channels driven at once (60 channels, 60 amplifiers, fast ramps), a plant that answers
 * every measured segment with 0 (never converges: iteration cap 3, then a parking pulse):
 * full DriveSegments frames, the measured segments together (few Measurements answers), each
 * channel's segments in order and none lost, exactly one status per completed iteration (7 per
 * frame; none replaced before it was sent), the stop reported, the count within the cap. */
#define BIG 60U
static void test_drive_frames_full_measures_grouped(void **state)
{
    fixture_t *x = *state;
    rm_core_config_t cfg;
    rm_core_config_default(&cfg);
    cfg.table = &x->table;
    cfg.channels = BIG;
    cfg.n_amp = BIG;
    cfg.slew = 65535;
    assert_int_equal(rm_core_init(&x->core, &cfg), 0);
    assert_int_equal(rm_can_glue_init(&x->glue, NODE, BIG, x->now), 0);
    assert_int_equal(command(x, RM_OP_SET_PARAM, 1, 0, 0, 0, RM_PARAM_MAX_ITER, 3), 0);
    assert_int_equal(command(x, RM_OP_SET_TARGET_ALL, 2, 0, 0, 0, 0, RM_Y_MICRO(100000)), 0);
    drain(x);
    assert_int_equal(command(x, RM_OP_START, 3, 0, 0, 0, 0, 0), 0);
    size_t drive = 0, with_meas = 0, segs = 0, meas = 0, status_frames = 0, statuses = 0;
    uint8_t phase[BIG] = {0};
    uint8_t last_state[BIG] = {0};
    for (unsigned t = 0; t < 2000U; t++) {
        x->now += 100U;
        drain(x);
        for (size_t i = 0; i < x->nf; i++) {
            const rm_can_frame_t *f = &x->f[i];
            if (rm_can_base(f->id) == REMNANT_CAN_CHANNEL_STATUS_FRAME_ID) {
                struct remnant_can_channel_status_t st;
                assert_int_equal(remnant_can_channel_status_unpack(&st, f->data, 64), 0);
                assert_true(st.count >= 1 && st.count <= 7);
                status_frames++;
                statuses += st.count;
                uint16_t sc[7];
                uint8_t ss[7], si[7];
#define C(k) sc[k] = st.ch##k##_channel; ss[k] = st.ch##k##_state; si[k] = st.ch##k##_iteration
                C(0); C(1); C(2); C(3); C(4); C(5); C(6);
#undef C
                for (uint8_t k = 0; k < st.count; k++) {
                    assert_true(sc[k] < BIG);
                    assert_true(si[k] <= 3); /* never above the cap */
                    last_state[sc[k]] = ss[k];
                }
                continue;
            }
            if (rm_can_base(f->id) != REMNANT_CAN_DRIVE_SEGMENTS_FRAME_ID) {
                continue;
            }
            struct remnant_can_drive_segments_t d;
            uint16_t ch[15], mch[15];
            uint8_t me[15];
            int32_t v[15], my[15] = {0};
            uint8_t nm = 0;
            assert_int_equal(remnant_can_drive_segments_unpack(&d, f->data, 64), 0);
#define S(k) ch[k] = d.seg##k##_channel; me[k] = d.seg##k##_measure; v[k] = d.seg##k##_voltage
            S(0); S(1); S(2); S(3); S(4); S(5); S(6); S(7); S(8); S(9); S(10); S(11); S(12); S(13); S(14);
#undef S
            drive++;
            for (uint8_t k = 0; k < d.count; k++) {
                const uint16_t c = ch[k];
                assert_true(c < BIG);
                /* the iteration's order: -A_max, 0, A, 0 (measured) */
                switch (phase[c] % 4U) {
                case 0: assert_int_equal(v[k], -x->table.a_max); assert_int_equal(me[k], 0); break;
                case 1: assert_int_equal(v[k], 0); assert_int_equal(me[k], 0); break;
                case 2: assert_int_equal(me[k], 0); break;
                default: assert_int_equal(v[k], 0); assert_int_equal(me[k], 1); break;
                }
                phase[c]++;
                segs++;
                if (me[k]) {
                    mch[nm++] = c;
                }
            }
            if (nm > 0) {
                with_meas++;
                meas += nm;
                measurements(x, d.seq, mch, my, nm, 64);
            }
        }
    }
    /* 3 iterations + the parking pulse (the first pulse was the best) = 16 segments each */
    for (uint16_t c = 0; c < BIG; c++) {
        rm_channel_status_t st;
        assert_int_equal(phase[c], 16);
        assert_int_equal(rm_core_channel_status(&x->core, c, &st), 0);
        assert_int_equal(st.state, RM_STATE_HOLD);
        assert_int_equal(st.stop_reason, RM_STOP_ITERATION_CAP);
        assert_int_equal(st.iteration, 3); /* the parking pulse is not counted */
    }
    assert_int_equal(segs, BIG * 16U);
    assert_int_equal(meas, BIG * 4U);
    print_message("# %u channels: %zu segments in %zu DriveSegments frames (%zu with measured segments), "
                  "%zu statuses in %zu ChannelStatus frames\n",
                  BIG, segs, drive, with_meas, statuses, status_frames);
    assert_true(drive <= (segs + 14U) / 15U + 4U);  /* full frames (ideal 64) */
    assert_true(with_meas <= (meas + 14U) / 15U + 2U); /* measured segments together (ideal 16) */
    /* one status per completed iteration and channel (4: the last one is the stop): none
     * replaced by the next iteration before it was sent */
    assert_int_equal(statuses, BIG * 4U);
    assert_true(status_frames <= (statuses + 6U) / 7U + 4U);
    for (uint16_t c = 0; c < BIG; c++) {
        assert_int_equal(last_state[c], RM_STATE_HOLD); /* the stop was reported */
    }
}

/* Receive back-pressure: rm_can_rx_ready says no while the ack/error queue could not take the
 * answers of one more frame (a Measurements frame: 15 NodeErrors). */
static void test_rx_ready_back_pressure(void **state)
{
    fixture_t *x = *state;
    drain(x);
    assert_true(rm_can_rx_ready(&x->glue));
    unsigned n = 0;
    while (rm_can_rx_ready(&x->glue)) {
        (void)command(x, RM_OP_CLEAR_FAULT, (uint8_t)n, 0, 0, 0, 0, 0);
        n++;
    }
    assert_int_equal(n, RM_CAN_TXQ_LEN - RM_CAN_RX_ROOM);
    /* a frame handled anyway still fits: 15 unexpected measurements, every one answered */
    const uint16_t ch[15] = {0, 1, 2, 3, 4, 5, 6, 7, 0, 1, 2, 3, 4, 5, 6};
    const int32_t y[15] = {0};
    measurements(x, 9, ch, y, 15, 64);
    assert_int_equal(x->glue.count.dropped, 0);
    drain(x);
    assert_int_equal(count_of(x, REMNANT_CAN_COMMAND_ACK_FRAME_ID), n);
    assert_int_equal(count_of(x, REMNANT_CAN_NODE_ERROR_FRAME_ID), 15);
    assert_true(rm_can_rx_ready(&x->glue));
}

/* Random frames (any id of ours or not, any length, any bytes): never a crash, and every
 * NodeCommand / SetTargets frame of this node gets exactly one CommandAck with its seq. */
static void test_random_frames_one_ack_each(void **state)
{
    fixture_t *x = *state;
    uint32_t rng = 12345U;
    const uint32_t ids[6] = {0x023, 0x043, 0x113, 0x024, 0x703, 0x100};
    drain(x);
    for (int i = 0; i < 3000; i++) {
        uint8_t d[64];
        rng = rng * 1103515245U + 12345U;
        const uint32_t id = ids[(rng >> 16) % 6U];
        rng = rng * 1103515245U + 12345U;
        uint8_t len = (uint8_t)((rng >> 16) % 65U);
        if ((i % 4) == 0) {
            len = id == 0x023 ? 12U : 64U; /* well-formed length, random content */
        }
        for (size_t k = 0; k < sizeof d; k++) {
            rng = rng * 1103515245U + 12345U;
            d[k] = (uint8_t)(rng >> 24);
        }
        if (id == 0x023 && (i % 8) == 0) {
            d[0] = (uint8_t)(1U + (d[0] % 8U)); /* a valid opcode now and then */
        }
        (void)rm_can_handle_frame(&x->glue, &x->core, x->now, id, d, len);
        x->now += 37U;
        drain(x);
        size_t acks = count_of(x, REMNANT_CAN_COMMAND_ACK_FRAME_ID);
        if ((id == 0x023 && len >= 2U) || (id == 0x043 && len >= 1U)) {
            assert_int_equal(acks, 1);
            struct remnant_can_command_ack_t a = ack_of(find(x, REMNANT_CAN_COMMAND_ACK_FRAME_ID, 0));
            assert_int_equal(a.seq, id == 0x023 ? d[1] : d[0]);
            assert_int_equal(a.opcode, id == 0x023 ? d[0] : RM_CAN_OPCODE_SET_TARGETS);
            assert_true(a.result <= 0);
        } else {
            assert_int_equal(acks, 0);
        }
        plant(x);
        for (size_t k = 0; k < x->nf; k++) {
            assert_true(x->f[k].len <= 64U);
            assert_int_equal(rm_can_node(x->f[k].id), NODE);
        }
    }
    assert_int_equal(x->glue.count.dropped, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(test_init_and_rx_ids, setup, teardown),
        cmocka_unit_test_setup_teardown(test_heartbeat_every_100ms, setup, teardown),
        cmocka_unit_test_setup_teardown(test_uptime_across_clock_wrap, setup, teardown),
        cmocka_unit_test_setup_teardown(test_command_ack_ok, setup, teardown),
        cmocka_unit_test_setup_teardown(test_command_rejected, setup, teardown),
        cmocka_unit_test_setup_teardown(test_command_bad_length, setup, teardown),
        cmocka_unit_test_setup_teardown(test_other_nodes_and_messages_ignored, setup, teardown),
        cmocka_unit_test_setup_teardown(test_query_sends_status_of_every_channel, setup, teardown),
        cmocka_unit_test_setup_teardown(test_set_targets, setup, teardown),
        cmocka_unit_test_setup_teardown(test_set_targets_rejected, setup, teardown),
        cmocka_unit_test_setup_teardown(test_measurements_rejected, setup, teardown),
        cmocka_unit_test_setup_teardown(test_start_converges_and_holds, setup, teardown),
        cmocka_unit_test_setup_teardown(test_heartbeat_not_starved_and_reports_running, setup, teardown),
        cmocka_unit_test_setup_teardown(test_stop_finishes_pulse_then_holds, setup, teardown),
        cmocka_unit_test_setup_teardown(test_shutdown_ramps_every_channel_to_zero, setup, teardown),
        cmocka_unit_test_setup_teardown(test_safety_ramp_after_shutdown, setup, teardown),
        cmocka_unit_test_setup_teardown(test_one_slew_per_frame, setup, teardown),
        cmocka_unit_test_setup_teardown(test_tx_overflow_counted_and_reported, setup, teardown),
        cmocka_unit_test_setup_teardown(test_random_frames_one_ack_each, setup, teardown),
        cmocka_unit_test_setup_teardown(test_drive_frames_full_measures_grouped, setup, teardown),
        cmocka_unit_test_setup_teardown(test_rx_ready_back_pressure, setup, teardown),
    };
    return cmocka_run_group_tests_name("can_glue", tests, NULL, NULL);
}
