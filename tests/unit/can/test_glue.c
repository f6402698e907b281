/* CMocka tests of firmware/can (the glue between CAN frames and the core), with the real core
 * and a tiny plant that answers measure = 1 segments with the model's remnant.
 * Only the glue's public API is used; every frame in or out goes through the generated codec
 * (rm_wire_<msg>_pack / unpack), commands are written with designated initialisers. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "remnant/can/glue.h"
#include "remnant_wire.h"

#define NODE 3U
#define CHANNELS 8U
#define BIG 60U /* channels of the packing tests */
#define T0 1000U
#define MAXF 512

typedef struct fixture {
    rm_core_t core;
    rm_can_glue_t glue;
    rm_table_t table;
    _Alignas(4) uint8_t blob[RM_TABLE_BLOB_BYTES];
    uint16_t channels;
    uint32_t now;
    rm_can_frame_t f[MAXF]; /* the frames of the last drain() */
    size_t nf;
    /* tiny plant, volts Q20.11 */
    int32_t v[RM_MAX_CHANNELS];
    int32_t ext[RM_MAX_CHANNELS];        /* extreme voltage since the last reset */
    int last_reset[RM_MAX_CHANNELS];     /* -1: last reset to -A_max, +1: to +A_max */
    int drive_seen;                      /* a drive frame was seen (seq checks start) */
    uint8_t next_seq;                    /* expected DriveSegments.Seq */
} fixture_t;

/* (Re)starts core and glue: `channels` channels, n_amp amplifiers, slew V/ms, A_max volts. */
static void start_node(fixture_t *x, uint16_t channels, uint16_t n_amp, uint16_t slew,
                       int32_t a_max_v)
{
    rm_core_config_t cfg;
    assert_int_equal(rm_table_build_uniform(x->blob, sizeof x->blob, a_max_v * RM_VOLT_ONE, &x->table), 0);
    rm_core_config_default(&cfg);
    cfg.table = &x->table;
    cfg.channels = channels;
    cfg.n_amp = n_amp;
    cfg.slew = slew;
    assert_int_equal(rm_core_init(&x->core, &cfg), 0);
    assert_int_equal(rm_can_glue_init(&x->glue, NODE, channels, x->now), 0);
    x->channels = channels;
    for (size_t c = 0; c < RM_MAX_CHANNELS; c++) {
        x->v[c] = 0;
        x->ext[c] = 0;
        x->last_reset[c] = -1;
    }
    x->drive_seen = 0;
}

static int setup(void **state)
{
    fixture_t *x = calloc(1, sizeof *x);
    assert_non_null(x);
    x->now = T0;
    start_node(x, CHANNELS, 2, 400, 400); /* 1 ms per 400 V */
    *state = x;
    return 0;
}

static int teardown(void **state)
{
    free(*state);
    return 0;
}

/* ---------------------------------------------------------------- frames in */
static int rx(fixture_t *x, uint32_t base, const uint8_t *data, uint8_t len)
{
    return rm_can_handle_frame(&x->glue, &x->core, x->now, rm_can_id(base, NODE), data, len);
}

/* A NodeCommand as the host sends it (len: the frame length, normally the message's). */
static int command_len(fixture_t *x, rm_wire_node_command_t c, uint8_t len)
{
    uint8_t d[RM_CAN_MAX_DLEN] = {0};
    assert_int_equal(rm_wire_node_command_pack(d, sizeof d, &c), RM_WIRE_NODE_COMMAND_LENGTH);
    return rx(x, RM_WIRE_NODE_COMMAND_BASE, d, len);
}

static int command(fixture_t *x, rm_wire_node_command_t c)
{
    return command_len(x, c, RM_WIRE_NODE_COMMAND_LENGTH);
}

static int targets_len(fixture_t *x, const rm_wire_set_targets_t *m, uint8_t len)
{
    uint8_t d[RM_CAN_MAX_DLEN] = {0};
    assert_int_equal(rm_wire_set_targets_pack(d, sizeof d, m), RM_WIRE_SET_TARGETS_LENGTH);
    return rx(x, RM_WIRE_SET_TARGETS_BASE, d, len);
}

static int targets(fixture_t *x, const rm_wire_set_targets_t *m)
{
    return targets_len(x, m, RM_WIRE_SET_TARGETS_LENGTH);
}

static int measurements_len(fixture_t *x, const rm_wire_measurements_t *m, uint8_t len)
{
    uint8_t d[RM_CAN_MAX_DLEN] = {0};
    assert_int_equal(rm_wire_measurements_pack(d, sizeof d, m), RM_WIRE_MEASUREMENTS_LENGTH);
    return rx(x, RM_WIRE_MEASUREMENTS_BASE, d, len);
}

static int measurements(fixture_t *x, const rm_wire_measurements_t *m)
{
    return measurements_len(x, m, RM_WIRE_MEASUREMENTS_LENGTH);
}

/* ---------------------------------------------------------------- frames out */
/* Collects every frame the glue has now. */
static size_t drain(fixture_t *x)
{
    x->nf = 0;
    while (x->nf < MAXF && rm_can_poll_tx(&x->glue, &x->core, x->now, &x->f[x->nf]) == 1) {
        x->nf++;
    }
    assert_true(x->nf < MAXF);
    return x->nf;
}

/* The nth frame (0-based) with that base in the last drain, NULL if there is none. */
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

/* Checks id, FD and length of a frame of this node. */
static void check_frame(const rm_can_frame_t *f, uint32_t base, uint8_t len)
{
    assert_non_null(f);
    assert_int_equal(f->id, rm_can_id(base, NODE));
    assert_int_equal(f->fd, 1);
    assert_int_equal(f->len, len);
}

static rm_wire_command_ack_t ack_at(const fixture_t *x, size_t nth)
{
    rm_wire_command_ack_t a;
    const rm_can_frame_t *f = find(x, RM_WIRE_COMMAND_ACK_BASE, nth);
    check_frame(f, RM_WIRE_COMMAND_ACK_BASE, RM_WIRE_COMMAND_ACK_LENGTH);
    assert_int_equal(rm_wire_command_ack_unpack(&a, f->data, f->len), 0);
    return a;
}

static rm_wire_node_error_t error_at(const fixture_t *x, size_t nth)
{
    rm_wire_node_error_t e;
    const rm_can_frame_t *f = find(x, RM_WIRE_NODE_ERROR_BASE, nth);
    check_frame(f, RM_WIRE_NODE_ERROR_BASE, RM_WIRE_NODE_ERROR_LENGTH);
    assert_int_equal(rm_wire_node_error_unpack(&e, f->data, f->len), 0);
    return e;
}

static rm_wire_heartbeat_t heartbeat_at(const fixture_t *x, size_t nth)
{
    rm_wire_heartbeat_t h;
    const rm_can_frame_t *f = find(x, RM_WIRE_HEARTBEAT_BASE, nth);
    check_frame(f, RM_WIRE_HEARTBEAT_BASE, RM_WIRE_HEARTBEAT_LENGTH);
    assert_int_equal(rm_wire_heartbeat_unpack(&h, f->data, f->len), 0);
    return h;
}

static rm_wire_drive_segments_t drive_of(const rm_can_frame_t *f)
{
    rm_wire_drive_segments_t d;
    check_frame(f, RM_WIRE_DRIVE_SEGMENTS_BASE, RM_WIRE_DRIVE_SEGMENTS_LENGTH);
    assert_int_equal(rm_wire_drive_segments_unpack(&d, f->data, f->len), 0);
    assert_in_range(d.count, 1, RM_WIRE_DRIVE_SEGMENTS_SLOTS);
    return d;
}

static rm_wire_channel_status_t status_of(const rm_can_frame_t *f)
{
    rm_wire_channel_status_t s;
    check_frame(f, RM_WIRE_CHANNEL_STATUS_BASE, RM_WIRE_CHANNEL_STATUS_LENGTH);
    assert_int_equal(rm_wire_channel_status_unpack(&s, f->data, f->len), 0);
    assert_in_range(s.count, 1, RM_WIRE_CHANNEL_STATUS_SLOTS);
    return s;
}

static rm_can_counters_t counters(const fixture_t *x)
{
    rm_can_counters_t c;
    memset(&c, 0, sizeof c);
    rm_can_get_counters(&x->glue, &c);
    return c;
}

/* Drains and expects exactly one CommandAck, with these fields. */
static void expect_single_ack(fixture_t *x, uint8_t seq, uint8_t op, int result, int32_t detail)
{
    drain(x);
    assert_int_equal(count_of(x, RM_WIRE_COMMAND_ACK_BASE), 1);
    const rm_wire_command_ack_t a = ack_at(x, 0);
    assert_int_equal(a.seq, seq);
    assert_int_equal(a.opcode, op);
    assert_int_equal(a.result, result);
    assert_int_equal(a.detail, detail);
}

static void expect_single_error(fixture_t *x, int code, uint16_t channel, uint32_t detail)
{
    drain(x);
    assert_int_equal(count_of(x, RM_WIRE_NODE_ERROR_BASE), 1);
    const rm_wire_node_error_t e = error_at(x, 0);
    assert_int_equal(e.code, code);
    assert_int_equal(e.channel, channel);
    assert_int_equal(e.detail, detail);
}

static rm_channel_status_t channel(const fixture_t *x, uint16_t c)
{
    rm_channel_status_t st;
    assert_int_equal(rm_core_channel_status(&x->core, c, &st), 0);
    return st;
}

/* ---------------------------------------------------------------- tiny plant */
/* Applies one drive frame; answers its measured segments with rho(peak) of each channel's
 * model (an exact model: the controller converges fast), or with `fixed` if fixed_on. */
static size_t plant_frame(fixture_t *x, const rm_can_frame_t *f, int fixed_on, int32_t fixed)
{
    const rm_wire_drive_segments_t d = drive_of(f);
    rm_wire_measurements_t m = {.seq = d.seq};
    assert_int_equal(d.slew, rm_core_slew(&x->core));
    if (x->drive_seen) {
        assert_int_equal(d.seq, x->next_seq); /* drive frames are numbered one by one */
    }
    x->drive_seen = 1;
    x->next_seq = (uint8_t)(d.seq + 1U);
    for (uint8_t k = 0; k < d.count; k++) {
        const uint16_t c = d.slot[k].channel;
        const int32_t a_max = x->table.a_max;
        assert_true(c < x->channels);
        assert_in_range(d.slot[k].voltage + (1 << 19), 0, 1 << 20); /* |fraction| <= 1 */
        const int32_t v = rm_volt_from_afrac(d.slot[k].voltage, a_max);
        x->v[c] = v;
        if (v == -a_max || v == a_max) {
            x->last_reset[c] = v < 0 ? -1 : 1;
            x->ext[c] = 0;
        } else if (x->last_reset[c] < 0 ? v > x->ext[c] : v < x->ext[c]) {
            x->ext[c] = v;
        }
        if (d.slot[k].measure) {
            int32_t y = fixed;
            if (!fixed_on) {
                const rm_model_t *mdl = rm_core_channel_model(&x->core, c);
                assert_int_equal(rm_model_rho(mdl, x->ext[c], x->last_reset[c], &y), 0);
            }
            m.slot[m.count].channel = c;
            m.slot[m.count].remnant = y;
            m.count++;
        }
    }
    if (m.count > 0) {
        (void)measurements(x, &m);
    }
    return d.count;
}

/* Applies every drive frame of the last drain; returns the segments applied. */
static size_t plant(fixture_t *x)
{
    static rm_can_frame_t frames[MAXF]; /* the plant's answers may drain nothing: copy first */
    const size_t nf = x->nf;
    size_t segs = 0;
    memcpy(frames, x->f, sizeof frames[0] * nf);
    for (size_t i = 0; i < nf; i++) {
        if (rm_can_base(frames[i].id) == RM_WIRE_DRIVE_SEGMENTS_BASE) {
            segs += plant_frame(x, &frames[i], 0, 0);
        }
    }
    return segs;
}

/* Runs node + plant for `ms` milliseconds in 100 us steps; returns the segments applied. */
static size_t run(fixture_t *x, unsigned ms)
{
    size_t segs = 0;
    for (unsigned t = 0; t < ms * 10U; t++) {
        x->now += 100U;
        drain(x);
        segs += plant(x);
    }
    return segs;
}

static void start_all(fixture_t *x, int32_t target)
{
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_SET_TARGET_ALL, .seq = 1,
                                                         .value = target}), 0);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_START, .seq = 2}), 0);
}

/* ---------------------------------------------------------------- set-up, identifiers */
static void test_rx_ids_are_the_nodes_inputs(void **state)
{
    fixture_t *x = *state;
    uint32_t ids[RM_CAN_RX_IDS + 1] = {0};
    assert_int_equal(rm_can_rx_ids(&x->glue, ids, RM_CAN_RX_IDS + 1), 6);
    assert_int_equal(ids[0], RM_WIRE_NODE_COMMAND_BASE + NODE);
    assert_int_equal(ids[1], RM_WIRE_SET_TARGETS_BASE + NODE);
    assert_int_equal(ids[2], RM_WIRE_MEASUREMENTS_BASE + NODE);
    assert_int_equal(ids[3], RM_WIRE_HEARTBEAT_BASE + NODE); /* a duplicate's */
    assert_int_equal(ids[4], RM_WIRE_SECURED_COMMAND_BASE + NODE);
    assert_int_equal(ids[5], RM_WIRE_SECURED_TARGETS_BASE + NODE);
    assert_int_equal(rm_can_rx_ids(&x->glue, ids, 1), 1);
}

static void test_init_rejects_bad_arguments(void **state)
{
    rm_can_glue_t g;
    (void)state;
    assert_int_equal(rm_can_glue_init(&g, RM_CAN_MAX_NODE + 1U, 8, 0), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_can_glue_init(&g, 0, 0, 0), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_can_glue_init(&g, 0, RM_MAX_CHANNELS + 1, 0), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_can_glue_init(NULL, 0, 1, 0), -RM_ERR_INVALID_ARGUMENT);
}

/* ---------------------------------------------------------------- heartbeat */
static void test_first_heartbeat_at_once(void **state)
{
    fixture_t *x = *state;
    assert_int_equal(drain(x), 1); /* the heartbeat, nothing else */
    const rm_wire_heartbeat_t h = heartbeat_at(x, 0);
    assert_int_equal(h.state, RM_CAN_NODE_IDLE);
    assert_int_equal(h.protocol_version, RM_WIRE_PROTOCOL_VERSION);
    assert_int_equal(h.channels, CHANNELS);
    assert_int_equal(h.uptime_ms, 0);
    assert_int_equal(h.frames_dropped, 0);
    assert_int_equal(h.a_max, 400 * RM_VOLT_ONE);
}

static void test_heartbeat_every_100ms_no_burst(void **state)
{
    fixture_t *x = *state;
    drain(x);
    x->now += RM_CAN_HEARTBEAT_US - 1U;
    assert_int_equal(drain(x), 0);
    x->now += 1U;
    assert_int_equal(drain(x), 1);
    assert_int_equal(heartbeat_at(x, 0).uptime_ms, 100);
    x->now += 10U * RM_CAN_HEARTBEAT_US; /* a long gap: one heartbeat, not ten */
    assert_int_equal(drain(x), 1);
    assert_int_equal(drain(x), 0);
}

/* a heartbeat with our identifier from someone else: abort, report once, refuse to drive while
 * it is heard, drive again RM_CAN_DUPLICATE_HOLD_US after its last one */
static void test_duplicate_node_refuses_to_drive(void **state)
{
    fixture_t *x = *state;
    uint8_t hb[RM_WIRE_HEARTBEAT_LENGTH] = {0};
    start_all(x, RM_Y_MICRO(100000));
    run(x, 5);
    assert_int_equal(rx(x, RM_WIRE_HEARTBEAT_BASE, hb, sizeof hb), -RM_CAN_ERR_DUPLICATE_NODE);
    assert_int_equal(rm_can_duplicate(&x->glue), 1);
    drain(x);
    assert_int_equal(count_of(x, RM_WIRE_NODE_ERROR_BASE), 1);
    assert_int_equal(error_at(x, 0).code, RM_WIRE_ERROR_DUPLICATE_NODE);
    assert_int_equal(error_at(x, 0).detail, RM_WIRE_HEARTBEAT_BASE + NODE);
    run(x, 50);
    for (uint16_t c = 0; c < CHANNELS; c++) {
        assert_int_equal(x->glue.v_last[c], 0); /* everything ramped to 0 V */
        assert_false(channel(x, c).state >= RM_STATE_RESET && channel(x, c).state <= RM_STATE_UPDATE);
    }
    assert_int_equal(rx(x, RM_WIRE_HEARTBEAT_BASE, hb, sizeof hb), -RM_CAN_ERR_DUPLICATE_NODE);
    drain(x);
    assert_int_equal(count_of(x, RM_WIRE_NODE_ERROR_BASE), 0); /* reported once */
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_START, .seq = 9}), -RM_CAN_ERR_DUPLICATE_NODE);
    expect_single_ack(x, 9, RM_OP_START, RM_WIRE_ERROR_DUPLICATE_NODE, 0);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_QUERY, .seq = 10}), 0);
    x->now += RM_CAN_HEARTBEAT_US;
    drain(x);
    assert_int_equal(heartbeat_at(x, 0).state, RM_WIRE_NODE_STATE_FAULT);
    x->now += RM_CAN_DUPLICATE_HOLD_US;
    drain(x);
    assert_int_equal(rm_can_duplicate(&x->glue), 0);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_START, .seq = 11}), 0);
    assert_int_equal(counters(x).duplicates, 1);
}

/* ---------------------------------------------------------------- authenticated commands */
static const uint8_t KEY[16] = {0x2b, 0x7e, 0x15, 0x16, 0x28, 0xae, 0xd2, 0xa6,
                                0xab, 0xf7, 0x15, 0x88, 0x09, 0xcf, 0x4f, 0x3c};

/* Mac of a secured frame packed with Mac = 0, as the host computes it (schema doc) */
static uint32_t sign(uint32_t base, const uint8_t *frame, uint8_t len)
{
    rm_cmac_key_t k;
    uint8_t msg[2 + RM_CAN_MAX_DLEN], tag[16];
    const uint32_t id = base + NODE;
    rm_cmac_init(&k, KEY);
    msg[0] = (uint8_t)id;
    msg[1] = (uint8_t)(id >> 8);
    memcpy(&msg[2], frame, len);
    rm_cmac(&k, msg, 2U + len, tag);
    return (uint32_t)tag[0] | ((uint32_t)tag[1] << 8) | ((uint32_t)tag[2] << 16) | ((uint32_t)tag[3] << 24);
}

static int secured_command(fixture_t *x, rm_wire_secured_command_t m, int flip_bit)
{
    uint8_t d[RM_WIRE_SECURED_COMMAND_LENGTH];
    m.mac = 0;
    assert_int_equal(rm_wire_secured_command_pack(d, sizeof d, &m), sizeof d);
    m.mac = sign(RM_WIRE_SECURED_COMMAND_BASE, d, sizeof d);
    assert_int_equal(rm_wire_secured_command_pack(d, sizeof d, &m), sizeof d);
    if (flip_bit >= 0) d[flip_bit / 8] ^= (uint8_t)(1U << (flip_bit % 8));
    return rx(x, RM_WIRE_SECURED_COMMAND_BASE, d, sizeof d);
}

/* without a key: plain commands as before, secured ones refused (nothing verifies) */
static void test_auth_off_by_default(void **state)
{
    fixture_t *x = *state;
    drain(x);
    assert_int_equal(secured_command(x, (rm_wire_secured_command_t){.opcode = RM_OP_START, .seq = 1, .freshness = 5}, -1),
                     -RM_CAN_ERR_BAD_MAC);
    expect_single_ack(x, 1, RM_OP_START, RM_WIRE_ERROR_BAD_MAC, 0);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_START, .seq = 2}), 0);
    expect_single_ack(x, 2, RM_OP_START, 0, CHANNELS);
}

/* with a key: moving commands only authenticated and fresh; reads, STOP, ABORT always */
static void test_auth_commands(void **state)
{
    fixture_t *x = *state;
    rm_can_set_key(&x->glue, KEY);
    drain(x);
    const uint16_t slew = rm_core_slew(&x->core);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_START, .seq = 1}), -RM_CAN_ERR_NOT_AUTHENTICATED);
    expect_single_ack(x, 1, RM_OP_START, RM_WIRE_ERROR_NOT_AUTHENTICATED, 0);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_SET_PARAM, .seq = 2,
                                                         .param_id = RM_WIRE_PARAM_ID_SLEW, .value = 9000}),
                     -RM_CAN_ERR_NOT_AUTHENTICATED);
    expect_single_ack(x, 2, RM_OP_SET_PARAM, RM_WIRE_ERROR_NOT_AUTHENTICATED, 0);
    assert_int_equal(rm_core_slew(&x->core), slew);
    for (uint8_t op = RM_OP_STOP; op <= RM_OP_QUERY; op++) { /* STOP, ABORT, QUERY */
        assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = op, .seq = 3}), 0);
        drain(x);
    }
    const rm_wire_set_targets_t plain = {.seq = 4, .count = 1, .slot = {{.channel = 0, .target = RM_Y_ONE / 4}}};
    assert_int_equal(targets(x, &plain), -RM_CAN_ERR_NOT_AUTHENTICATED);
    drain(x);
    assert_int_equal(channel(x, 0).target, 0);
    /* authenticated and fresh: accepted */
    const rm_wire_secured_command_t all = {.opcode = RM_OP_SET_TARGET_ALL, .seq = 5, .value = RM_Y_ONE / 8, .freshness = 100};
    assert_int_equal(secured_command(x, all, -1), 0);
    expect_single_ack(x, 5, RM_OP_SET_TARGET_ALL, 0, CHANNELS);
    assert_int_equal(channel(x, 1).target, RM_Y_ONE / 8);
    /* the same frame again: a replay */
    assert_int_equal(secured_command(x, all, -1), -RM_CAN_ERR_REPLAYED);
    expect_single_ack(x, 5, RM_OP_SET_TARGET_ALL, RM_WIRE_ERROR_REPLAYED, 100);
    /* any changed bit of a fresh frame (freshness bits too): a bad MAC, the counter unchanged */
    const rm_wire_secured_command_t start = {.opcode = RM_OP_START, .seq = 6, .freshness = 101};
    for (int bit = 0; bit < 8 * RM_WIRE_SECURED_COMMAND_LENGTH; bit += 7) {
        assert_int_equal(secured_command(x, start, bit), -RM_CAN_ERR_BAD_MAC);
        drain(x);
    }
    assert_int_equal(channel(x, 0).state, RM_STATE_IDLE);
    assert_int_equal(secured_command(x, start, -1), 0);
    expect_single_ack(x, 6, RM_OP_START, 0, CHANNELS);
    assert_int_equal(channel(x, 0).state, RM_STATE_RESET);
    assert_true(counters(x).rx_unauthenticated >= 4U);
}

static void test_auth_targets(void **state)
{
    fixture_t *x = *state;
    rm_can_set_key(&x->glue, KEY);
    drain(x);
    rm_wire_secured_targets_t m = {.seq = 7, .count = 13, .freshness = 1};
    for (uint8_t k = 0; k < 13; k++) {
        m.slot[k].channel = (uint16_t)(k % CHANNELS);
        m.slot[k].target = RM_Y_ONE / 16 * (k % CHANNELS);
    }
    uint8_t d[RM_WIRE_SECURED_TARGETS_LENGTH];
    assert_int_equal(rm_wire_secured_targets_pack(d, sizeof d, &m), sizeof d);
    m.mac = sign(RM_WIRE_SECURED_TARGETS_BASE, d, sizeof d);
    assert_int_equal(rm_wire_secured_targets_pack(d, sizeof d, &m), sizeof d);
    assert_int_equal(rx(x, RM_WIRE_SECURED_TARGETS_BASE, d, sizeof d), 0);
    expect_single_ack(x, 7, RM_WIRE_OPCODE_ACK_SET_TARGETS, 0, 13);
    assert_int_equal(channel(x, 3).target, RM_Y_ONE / 16 * 3);
    d[20] ^= 1U; /* a target changed in flight */
    assert_int_equal(rx(x, RM_WIRE_SECURED_TARGETS_BASE, d, sizeof d), -RM_CAN_ERR_BAD_MAC);
    expect_single_ack(x, 7, RM_WIRE_OPCODE_ACK_SET_TARGETS, RM_WIRE_ERROR_BAD_MAC, 0);
    assert_int_equal(rx(x, RM_WIRE_SECURED_TARGETS_BASE, d, 12), -RM_CAN_ERR_BAD_LENGTH);
    expect_single_ack(x, 7, RM_WIRE_OPCODE_ACK_SET_TARGETS, RM_WIRE_ERROR_BAD_LENGTH, 12);
}

/* the CANopen-clear layout: every frame on its base, NodeError first, a CANopen heartbeat with
 * our node number is not a duplicate; bad layouts refused */
static void test_canopen_id_layout(void **state)
{
    fixture_t *x = *state;
    const uint16_t *b = rm_can_bases_canopen();
    assert_int_equal(rm_can_set_bases(&x->glue, b), 0);
    uint32_t ids[RM_CAN_RX_IDS];
    assert_int_equal(rm_can_rx_ids(&x->glue, ids, RM_CAN_RX_IDS), RM_CAN_RX_IDS);
    for (unsigned k = 0; k < RM_CAN_RX_IDS; k++) {
        const uint32_t base = ids[k] & ~0xFU;
        assert_false((base >= 0x180U && base < 0x680U) || (base >= 0x700U && base < 0x780U) || base == 0x100U ||
                     (base >= 0x080U && base < 0x100U)); /* CANopen's predefined set */
    }
    for (unsigned k = 0; k < RM_CAN_MSGS; k++) assert_true(b[RM_CAN_MSG_NODE_ERROR] <= b[k]); /* highest priority */
    drain(x);
    uint8_t hb[RM_WIRE_HEARTBEAT_LENGTH] = {0};
    assert_int_equal(rm_can_handle_frame(&x->glue, &x->core, x->now, 0x700U + NODE, hb, sizeof hb), 0);
    assert_int_equal(rm_can_duplicate(&x->glue), 0); /* a CANopen node's heartbeat */
    uint8_t d[RM_WIRE_NODE_COMMAND_LENGTH];
    const rm_wire_node_command_t q = {.opcode = RM_OP_QUERY, .seq = 4, .channel_count = 1};
    assert_int_equal(rm_wire_node_command_pack(d, sizeof d, &q), sizeof d);
    assert_int_equal(rm_can_handle_frame(&x->glue, &x->core, x->now, b[RM_CAN_MSG_NODE_COMMAND] + NODE, d, sizeof d), 0);
    x->now += RM_CAN_HEARTBEAT_US;
    start_all(x, RM_Y_MICRO(100000)); /* acks, errors none, drive */
    x->now += 1000U;
    drain(x);
    int seen_ack = 0, seen_hb = 0, seen_drive = 0;
    for (size_t i = 0; i < x->nf; i++) {
        const uint32_t base = x->f[i].id & ~0xFU;
        assert_int_equal(x->f[i].id & 0xFU, NODE);
        seen_ack |= base == b[RM_CAN_MSG_COMMAND_ACK];
        seen_hb |= base == b[RM_CAN_MSG_HEARTBEAT];
        seen_drive |= base == b[RM_CAN_MSG_DRIVE_SEGMENTS];
        assert_true(base == b[RM_CAN_MSG_COMMAND_ACK] || base == b[RM_CAN_MSG_HEARTBEAT] ||
                    base == b[RM_CAN_MSG_DRIVE_SEGMENTS] || base == b[RM_CAN_MSG_CHANNEL_STATUS]);
    }
    assert_true(seen_ack && seen_hb && seen_drive);
    /* refused layouts leave the current one */
    uint16_t bad[RM_CAN_MSGS];
    memcpy(bad, b, sizeof bad);
    bad[RM_CAN_MSG_HEARTBEAT] = bad[RM_CAN_MSG_NODE_ERROR];
    assert_int_equal(rm_can_set_bases(&x->glue, bad), -RM_ERR_INVALID_ARGUMENT);
    bad[RM_CAN_MSG_HEARTBEAT] = 0x785;
    assert_int_equal(rm_can_set_bases(&x->glue, bad), -RM_ERR_INVALID_ARGUMENT);
    bad[RM_CAN_MSG_HEARTBEAT] = 0x800;
    assert_int_equal(rm_can_set_bases(&x->glue, bad), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_can_rx_ids(&x->glue, ids, 1), 1);
    assert_int_equal(ids[0], b[RM_CAN_MSG_NODE_COMMAND] + NODE);
}

/* frames the kernel dropped: counted into the heartbeat, one RX_OVERFLOW NodeError */
static void test_rx_dropped_counted_and_reported(void **state)
{
    fixture_t *x = *state;
    drain(x);
    rm_can_note_rx_dropped(&x->glue, 12700);
    rm_can_note_rx_dropped(&x->glue, 0);
    drain(x);
    assert_int_equal(count_of(x, RM_WIRE_NODE_ERROR_BASE), 1);
    assert_int_equal(error_at(x, 0).code, RM_WIRE_ERROR_RX_OVERFLOW);
    assert_int_equal(error_at(x, 0).detail, 12700);
    x->now += RM_CAN_HEARTBEAT_US;
    drain(x);
    assert_int_equal(heartbeat_at(x, 0).frames_dropped, 12700);
}

static void test_uptime_across_clock_wrap(void **state)
{
    fixture_t *x = *state;
    x->now = 0xFFFF0000U;
    assert_int_equal(rm_can_glue_init(&x->glue, NODE, CHANNELS, x->now), 0);
    drain(x);
    for (int i = 0; i < 50; i++) { /* 5 s in 100 ms steps, across the uint32 wrap */
        x->now += RM_CAN_HEARTBEAT_US;
        assert_int_equal(drain(x), 1);
    }
    assert_int_equal(heartbeat_at(x, 0).uptime_ms, 5000);
}

static void test_heartbeat_not_starved_and_reports_running(void **state)
{
    fixture_t *x = *state;
    size_t hb = 0;
    int running = 0;
    drain(x);
    /* slow ramps (10 V/ms: 40 ms per reset) so channels are still iterating at heartbeats */
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_SET_PARAM,
                                                         .param_id = RM_WIRE_PARAM_ID_SLEW,
                                                         .value = 10}), 0);
    start_all(x, RM_Y_ONE / 3);
    for (unsigned t = 0; t < 5000; t++) { /* 500 ms */
        x->now += 100U;
        drain(x);
        for (size_t i = 0; i < count_of(x, RM_WIRE_HEARTBEAT_BASE); i++) {
            const rm_wire_heartbeat_t h = heartbeat_at(x, i);
            running |= h.state == RM_CAN_NODE_RUNNING && h.active > 0;
            hb++;
        }
        plant(x);
    }
    assert_in_range(hb, 5, 6);
    assert_true(running);
}

/* ---------------------------------------------------------------- NodeCommand */
static void test_command_ack_counts_addressed_channels(void **state)
{
    fixture_t *x = *state;
    drain(x);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_SELECT_LAW, .seq = 42,
                                                         .channel_first = 2, .channel_count = 4,
                                                         .law = RM_LAW_SECANT}), 0);
    expect_single_ack(x, 42, RM_OP_SELECT_LAW, 0, 4);
}

static void test_command_count_zero_means_every_channel(void **state)
{
    fixture_t *x = *state;
    drain(x);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_CLEAR_FAULT, .seq = 43}), 0);
    expect_single_ack(x, 43, RM_OP_CLEAR_FAULT, 0, CHANNELS);
}

static void test_node_wide_param_acks_zero_channels(void **state)
{
    fixture_t *x = *state;
    drain(x);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_SET_PARAM, .seq = 44,
                                                         .param_id = RM_WIRE_PARAM_ID_SLEW,
                                                         .value = 200}), 0);
    expect_single_ack(x, 44, RM_OP_SET_PARAM, 0, 0);
    assert_int_equal(rm_core_slew(&x->core), 200);
}

static void test_law_selection_alone_sends_no_status(void **state)
{
    fixture_t *x = *state;
    drain(x);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_SELECT_LAW, .seq = 1,
                                                         .channel_count = 0, .law = RM_LAW_SECANT}), 0);
    drain(x);
    assert_int_equal(count_of(x, RM_WIRE_CHANNEL_STATUS_BASE), 0);
}

static void test_query_shows_the_selected_law(void **state)
{
    fixture_t *x = *state;
    drain(x);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_SELECT_LAW, .seq = 1,
                                                         .channel_first = 2, .channel_count = 4,
                                                         .law = RM_LAW_SECANT}), 0);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_QUERY, .seq = 2,
                                                         .channel_first = 2, .channel_count = 4}), 0);
    drain(x);
    assert_int_equal(count_of(x, RM_WIRE_CHANNEL_STATUS_BASE), 1);
    const rm_wire_channel_status_t s = status_of(find(x, RM_WIRE_CHANNEL_STATUS_BASE, 0));
    assert_int_equal(s.count, 4);
    for (uint8_t k = 0; k < s.count; k++) {
        assert_int_equal(s.slot[k].channel, 2 + k);
        assert_int_equal(s.slot[k].law, RM_LAW_SECANT);
    }
}

static void test_query_sends_status_of_every_channel(void **state)
{
    fixture_t *x = *state;
    unsigned seen = 0;
    drain(x);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_QUERY, .seq = 5}), 0);
    drain(x);
    assert_int_equal(ack_at(x, 0).detail, CHANNELS);
    assert_int_equal(count_of(x, RM_WIRE_CHANNEL_STATUS_BASE), 2); /* 7 + 1 */
    for (size_t i = 0; i < 2; i++) {
        const rm_wire_channel_status_t s = status_of(find(x, RM_WIRE_CHANNEL_STATUS_BASE, i));
        for (uint8_t k = 0; k < s.count; k++) {
            seen |= 1U << s.slot[k].channel;
            assert_int_equal(s.slot[k].state, RM_STATE_IDLE);
            assert_int_equal(s.slot[k].law, RM_LAW_SAFE_SECANT);
        }
    }
    assert_int_equal(seen, (1U << CHANNELS) - 1U);
}

static void test_get_param_acks_the_raw_value(void **state)
{
    fixture_t *x = *state;
    drain(x);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_GET_PARAM, .seq = 1,
                                                         .param_id = RM_WIRE_PARAM_ID_SLEW}), 0);
    expect_single_ack(x, 1, RM_OP_GET_PARAM, 0, 400);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_GET_PARAM, .seq = 2,
                                                         .param_id = RM_WIRE_PARAM_ID_A_MAX}), 0);
    expect_single_ack(x, 2, RM_OP_GET_PARAM, 0, 400 * RM_VOLT_ONE);
}

static void test_get_param_reads_the_channel_first(void **state)
{
    fixture_t *x = *state;
    drain(x);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_SET_PARAM, .seq = 1,
                                                         .channel_first = 5, .channel_count = 1,
                                                         .param_id = RM_WIRE_PARAM_ID_MAX_ITER,
                                                         .value = 7}), 0);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_GET_PARAM, .seq = 2,
                                                         .channel_first = 5,
                                                         .param_id = RM_WIRE_PARAM_ID_MAX_ITER}), 0);
    drain(x);
    assert_int_equal(ack_at(x, 1).detail, 7);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_GET_PARAM, .seq = 3,
                                                         .channel_first = 4,
                                                         .param_id = RM_WIRE_PARAM_ID_MAX_ITER}), 0);
    expect_single_ack(x, 3, RM_OP_GET_PARAM, 0, RM_WIRE_PARAM_MAX_ITER_DEFAULT);
}

static void test_get_param_rejects_unknown_param_and_channel(void **state)
{
    fixture_t *x = *state;
    drain(x);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_GET_PARAM, .seq = 1,
                                                         .param_id = 200}), -RM_ERR_BAD_PARAM);
    expect_single_ack(x, 1, RM_OP_GET_PARAM, RM_WIRE_ERROR_BAD_PARAM, 200);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_GET_PARAM, .seq = 2,
                                                         .channel_first = CHANNELS,
                                                         .param_id = RM_WIRE_PARAM_ID_TOL}),
                     -RM_ERR_BAD_CHANNEL);
    expect_single_ack(x, 2, RM_OP_GET_PARAM, RM_WIRE_ERROR_BAD_CHANNEL, CHANNELS);
}

static void test_reserved_and_unknown_opcodes_rejected(void **state)
{
    fixture_t *x = *state;
    const uint8_t bad[] = {0, RM_WIRE_OPCODE_VERIFY + 1, 63, RM_WIRE_OPCODE_ACK_SET_TARGETS, 255};
    drain(x);
    for (uint8_t i = 0; i < sizeof bad; i++) {
        assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = bad[i], .seq = i}),
                         -RM_ERR_BAD_OPCODE);
        expect_single_ack(x, i, bad[i], RM_WIRE_ERROR_BAD_OPCODE, bad[i]);
    }
}

static void test_bad_law_rejected(void **state)
{
    fixture_t *x = *state;
    drain(x);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_SELECT_LAW, .seq = 7,
                                                         .law = RM_LAW_COUNT}), -RM_ERR_BAD_LAW);
    expect_single_ack(x, 7, RM_OP_SELECT_LAW, RM_WIRE_ERROR_BAD_LAW, RM_LAW_COUNT);
}

static void test_bad_channel_range_rejected_nothing_started(void **state)
{
    fixture_t *x = *state;
    rm_node_summary_t s;
    drain(x);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_START, .seq = 8,
                                                         .channel_first = 6, .channel_count = 4}),
                     -RM_ERR_BAD_CHANNEL);
    expect_single_ack(x, 8, RM_OP_START, RM_WIRE_ERROR_BAD_CHANNEL, 6);
    assert_int_equal(rm_core_summary(&x->core, &s), 0);
    assert_int_equal(s.active, 0);
}

static void test_bad_param_rejected(void **state)
{
    fixture_t *x = *state;
    drain(x);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_SET_PARAM, .seq = 10,
                                                         .param_id = 200, .value = 1}),
                     -RM_ERR_BAD_PARAM);
    expect_single_ack(x, 10, RM_OP_SET_PARAM, RM_WIRE_ERROR_BAD_PARAM, 200);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_SET_PARAM, .seq = 11,
                                                         .param_id = RM_WIRE_PARAM_ID_MAX_ITER,
                                                         .value = 0}),
                     -RM_ERR_BAD_PARAM);
    expect_single_ack(x, 11, RM_OP_SET_PARAM, RM_WIRE_ERROR_BAD_PARAM, RM_WIRE_PARAM_ID_MAX_ITER);
}

static void test_command_bad_length_acked_with_its_seq(void **state)
{
    fixture_t *x = *state;
    drain(x);
    for (uint8_t len = 2; len <= RM_CAN_MAX_DLEN; len++) {
        if (len == RM_WIRE_NODE_COMMAND_LENGTH) {
            continue;
        }
        assert_int_equal(command_len(x, (rm_wire_node_command_t){.opcode = RM_OP_START, .seq = 77}, len),
                         -RM_CAN_ERR_BAD_LENGTH);
        expect_single_ack(x, 77, RM_OP_START, RM_WIRE_ERROR_BAD_LENGTH, len);
    }
    assert_true(counters(x).rx_malformed >= 62U);
}

static void test_command_without_seq_gets_node_error(void **state)
{
    fixture_t *x = *state;
    drain(x);
    assert_int_equal(command_len(x, (rm_wire_node_command_t){.opcode = RM_OP_START}, 1),
                     -RM_CAN_ERR_BAD_LENGTH);
    expect_single_error(x, RM_WIRE_ERROR_BAD_LENGTH, RM_WIRE_CHANNEL_NONE,
                        RM_WIRE_NODE_COMMAND_BASE + NODE);
    assert_int_equal(rx(x, RM_WIRE_NODE_COMMAND_BASE, NULL, 0), -RM_CAN_ERR_BAD_LENGTH);
    expect_single_error(x, RM_WIRE_ERROR_BAD_LENGTH, RM_WIRE_CHANNEL_NONE,
                        RM_WIRE_NODE_COMMAND_BASE + NODE);
}

static void test_oversize_and_null_frames_never_crash(void **state)
{
    fixture_t *x = *state;
    uint8_t d[RM_CAN_MAX_DLEN + 1] = {0};
    const uint32_t id = RM_WIRE_NODE_COMMAND_BASE + NODE;
    drain(x);
    assert_int_equal(rm_can_handle_frame(&x->glue, &x->core, x->now, id, d, RM_CAN_MAX_DLEN + 1), 0);
    assert_int_equal(rm_can_handle_frame(&x->glue, &x->core, x->now, id, NULL, 12),
                     -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_can_handle_frame(NULL, &x->core, x->now, id, d, 12), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_can_handle_frame(&x->glue, NULL, x->now, id, d, 12), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(drain(x), 0);
}

static void test_other_nodes_and_messages_ignored(void **state)
{
    fixture_t *x = *state;
    uint8_t d[RM_CAN_MAX_DLEN] = {0};
    const rm_wire_node_command_t c = {.opcode = RM_OP_START, .seq = 1};
    assert_int_equal(rm_wire_node_command_pack(d, sizeof d, &c), RM_WIRE_NODE_COMMAND_LENGTH);
    drain(x);
    const uint32_t ids[5] = {RM_WIRE_NODE_COMMAND_BASE + NODE + 1U, RM_WIRE_NODE_COMMAND_BASE,
                             RM_WIRE_COMMAND_ACK_BASE + NODE, RM_WIRE_HEARTBEAT_BASE + NODE + 1U,
                             0x1000U + RM_WIRE_NODE_COMMAND_BASE + NODE /* not 11-bit */};
    for (size_t i = 0; i < 5; i++) {
        assert_int_equal(rm_can_handle_frame(&x->glue, &x->core, x->now, ids[i], d, 12), 0);
    }
    assert_int_equal(drain(x), 0);
    assert_int_equal(counters(x).rx_ignored, 5);
    assert_int_equal(counters(x).rx_frames, 0);
}

/* ---------------------------------------------------------------- SetTargets */
static void test_set_targets_applied(void **state)
{
    fixture_t *x = *state;
    const rm_wire_set_targets_t m = {.seq = 9, .count = 3,
                                     .slot = {{.channel = 0, .target = RM_Y_ONE / 4},
                                              {.channel = 5, .target = -RM_Y_ONE / 8},
                                              {.channel = 7, .target = RM_Y_ONE / 2}}};
    drain(x);
    assert_int_equal(targets(x, &m), 0);
    expect_single_ack(x, 9, RM_WIRE_OPCODE_ACK_SET_TARGETS, 0, 3);
    assert_int_equal(channel(x, 0).target, RM_Y_ONE / 4);
    assert_int_equal(channel(x, 5).target, -RM_Y_ONE / 8);
    assert_int_equal(channel(x, 7).target, RM_Y_ONE / 2);
}

static void test_set_targets_bad_count(void **state)
{
    fixture_t *x = *state;
    rm_wire_set_targets_t m = {.seq = 1, .count = 0, .slot = {{.channel = 0, .target = 1}}};
    drain(x);
    assert_int_equal(targets(x, &m), -RM_CAN_ERR_BAD_COUNT);
    expect_single_ack(x, 1, RM_WIRE_OPCODE_ACK_SET_TARGETS, RM_WIRE_ERROR_BAD_COUNT, 0);
    m.seq = 2;
    m.count = RM_WIRE_SET_TARGETS_SLOTS + 1;
    assert_int_equal(targets(x, &m), -RM_CAN_ERR_BAD_COUNT);
    expect_single_ack(x, 2, RM_WIRE_OPCODE_ACK_SET_TARGETS, RM_WIRE_ERROR_BAD_COUNT,
                      RM_WIRE_SET_TARGETS_SLOTS + 1);
    assert_int_equal(channel(x, 0).target, 0);
}

static void test_set_targets_bad_channel_applies_nothing(void **state)
{
    fixture_t *x = *state;
    const rm_wire_set_targets_t m = {.seq = 3, .count = 4,
                                     .slot = {{.channel = 0, .target = 1}, {.channel = 1, .target = 2},
                                              {.channel = CHANNELS, .target = 3},
                                              {.channel = 3, .target = 4}}};
    drain(x);
    assert_int_equal(targets(x, &m), -RM_ERR_BAD_CHANNEL);
    expect_single_ack(x, 3, RM_WIRE_OPCODE_ACK_SET_TARGETS, RM_WIRE_ERROR_BAD_CHANNEL, CHANNELS);
    assert_int_equal(channel(x, 0).target, 0);
    assert_int_equal(channel(x, 3).target, 0);
}

static void test_set_targets_bad_length(void **state)
{
    fixture_t *x = *state;
    const rm_wire_set_targets_t m = {.seq = 4, .count = 1, .slot = {{.channel = 0, .target = 1}}};
    drain(x);
    assert_int_equal(targets_len(x, &m, RM_WIRE_SET_TARGETS_LENGTH - 1), -RM_CAN_ERR_BAD_LENGTH);
    expect_single_ack(x, 4, RM_WIRE_OPCODE_ACK_SET_TARGETS, RM_WIRE_ERROR_BAD_LENGTH,
                      RM_WIRE_SET_TARGETS_LENGTH - 1);
    assert_int_equal(rx(x, RM_WIRE_SET_TARGETS_BASE, NULL, 0), -RM_CAN_ERR_BAD_LENGTH);
    expect_single_error(x, RM_WIRE_ERROR_BAD_LENGTH, RM_WIRE_CHANNEL_NONE,
                        RM_WIRE_SET_TARGETS_BASE + NODE);
}

static void test_set_targets_sensor_lost_is_no_target(void **state)
{
    fixture_t *x = *state;
    const rm_wire_set_targets_t m = {.seq = 5, .count = 1,
                                     .slot = {{.channel = 0, .target = RM_WIRE_REMNANT_SENSOR_LOST}}};
    drain(x);
    assert_true(targets(x, &m) < 0);
    drain(x);
    assert_int_equal(count_of(x, RM_WIRE_COMMAND_ACK_BASE), 1);
    assert_true(ack_at(x, 0).result < 0);
    assert_int_equal(channel(x, 0).target, 0);
}

/* ---------------------------------------------------------------- Measurements */
static void test_measurements_bad_count(void **state)
{
    fixture_t *x = *state;
    rm_wire_measurements_t m = {.count = 0, .slot = {{.channel = 1, .remnant = 100}}};
    drain(x);
    (void)measurements(x, &m);
    expect_single_error(x, RM_WIRE_ERROR_BAD_COUNT, RM_WIRE_CHANNEL_NONE,
                        RM_WIRE_MEASUREMENTS_BASE + NODE);
    m.count = RM_WIRE_MEASUREMENTS_SLOTS + 1;
    (void)measurements(x, &m);
    expect_single_error(x, RM_WIRE_ERROR_BAD_COUNT, RM_WIRE_CHANNEL_NONE,
                        RM_WIRE_MEASUREMENTS_BASE + NODE);
}

static void test_measurements_bad_length(void **state)
{
    fixture_t *x = *state;
    const rm_wire_measurements_t m = {.count = 1, .slot = {{.channel = 1, .remnant = 100}}};
    drain(x);
    assert_int_equal(measurements_len(x, &m, 12), -RM_CAN_ERR_BAD_LENGTH);
    expect_single_error(x, RM_WIRE_ERROR_BAD_LENGTH, RM_WIRE_CHANNEL_NONE,
                        RM_WIRE_MEASUREMENTS_BASE + NODE);
}

static void test_measurement_slots_answered_one_by_one(void **state)
{
    fixture_t *x = *state;
    /* idle channel 1 and channel 2's sensor lost, neither asked for (stale); channel 9 missing */
    const rm_wire_measurements_t m = {.count = 3,
                                      .slot = {{.channel = 1, .remnant = 100},
                                               {.channel = 9, .remnant = 200},
                                               {.channel = 2, .remnant = RM_WIRE_REMNANT_SENSOR_LOST}}};
    drain(x);
    assert_int_equal(measurements(x, &m), -RM_CAN_ERR_STALE_MEASUREMENT);
    drain(x);
    assert_int_equal(count_of(x, RM_WIRE_NODE_ERROR_BASE), 3);
    assert_int_equal(error_at(x, 0).code, RM_WIRE_ERROR_STALE_MEASUREMENT);
    assert_int_equal(error_at(x, 0).channel, 1);
    assert_int_equal(error_at(x, 1).code, RM_WIRE_ERROR_BAD_CHANNEL);
    assert_int_equal(error_at(x, 1).channel, 9);
    assert_int_equal(error_at(x, 2).code, RM_WIRE_ERROR_STALE_MEASUREMENT);
    assert_int_equal(error_at(x, 2).channel, 2);
    assert_int_equal(error_at(x, 2).detail, RM_WIRE_MEASUREMENTS_BASE + NODE);
    assert_int_equal(channel(x, 2).state, RM_STATE_IDLE); /* never acted on */
    assert_int_equal(counters(x).rx_stale, 2);
}

/* Runs the node without a plant until channel c's measured segment was sent; returns the Seq of
 * the drive frame that carried it. */
static uint8_t until_measure_asked(fixture_t *x, uint16_t c)
{
    for (unsigned t = 0; t < 200000U; t++) {
        x->now += 100U;
        drain(x);
        for (size_t i = 0; i < x->nf; i++) {
            if (rm_can_base(x->f[i].id) != RM_WIRE_DRIVE_SEGMENTS_BASE) continue;
            const rm_wire_drive_segments_t d = drive_of(&x->f[i]);
            for (uint8_t k = 0; k < d.count; k++)
                if (d.slot[k].channel == c && d.slot[k].measure) return d.seq;
        }
    }
    fail_msg("no measured segment for channel %u", c);
    return 0;
}

/* 3000 forged measurements (every other Seq, duplicates of the right one) never make a channel
 * iterate; only the answer with the Seq of the frame that asked is acted on */
static void test_forged_measurements_never_iterate(void **state)
{
    fixture_t *x = *state;
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_SET_TARGET_ALL, .seq = 1,
                                                         .channel_count = 1, .value = RM_Y_MICRO(100000)}), 0);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_START, .seq = 2, .channel_count = 1}), 0);
    const uint8_t seq = until_measure_asked(x, 0);
    assert_int_equal(channel(x, 0).state, RM_STATE_AWAIT_MEASUREMENT);
    const uint8_t iteration = channel(x, 0).iteration;
    for (unsigned k = 0; k < 3000U; k++) {
        const uint8_t wrong = (uint8_t)(seq + 1U + k % 255U);
        const rm_wire_measurements_t m = {.count = 1, .seq = wrong, .slot = {{.channel = 0, .remnant = RM_Y_MICRO(-300000)}}};
        assert_int_equal(measurements(x, &m), -RM_CAN_ERR_STALE_MEASUREMENT);
        drain(x);
    }
    assert_int_equal(channel(x, 0).state, RM_STATE_AWAIT_MEASUREMENT);
    assert_int_equal(channel(x, 0).iteration, iteration);
    assert_int_equal(counters(x).rx_stale, 3000);
    const rm_wire_measurements_t ok = {.count = 1, .seq = seq, .slot = {{.channel = 0, .remnant = RM_Y_MICRO(50000)}}};
    assert_int_equal(measurements(x, &ok), 0);
    assert_int_equal(channel(x, 0).state, RM_STATE_UPDATE);
    assert_int_equal(measurements(x, &ok), -RM_CAN_ERR_STALE_MEASUREMENT); /* a duplicate */
    assert_int_equal(counters(x).rx_stale, 3001);
}

/* a fault is reported with its cause; START with a faulted channel is refused with the count;
 * CLEAR_FAULT then START starts them all, the ack counts what started */
static void test_fault_cause_start_refused_clear(void **state)
{
    fixture_t *x = *state;
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_START, .seq = 2, .channel_first = 3,
                                                         .channel_count = 1}), 0);
    const uint8_t seq = until_measure_asked(x, 3);
    const rm_wire_measurements_t lost = {.count = 1, .seq = seq, .slot = {{.channel = 3, .remnant = RM_WIRE_REMNANT_SENSOR_LOST}}};
    assert_int_equal(measurements(x, &lost), 0);
    drain(x);
    assert_int_equal(count_of(x, RM_WIRE_NODE_ERROR_BASE), 1);
    assert_int_equal(error_at(x, 0).code, RM_WIRE_ERROR_SENSOR_LOST);
    assert_int_equal(error_at(x, 0).channel, 3);
    assert_int_equal(error_at(x, 0).detail, 1);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_GET_PARAM, .seq = 5, .channel_first = 3,
                                                         .param_id = RM_WIRE_PARAM_ID_FAULT_CAUSE}), 0);
    expect_single_ack(x, 5, RM_OP_GET_PARAM, 0, RM_WIRE_ERROR_SENSOR_LOST);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_START, .seq = 6}), -RM_ERR_CHANNELS_FAULTED);
    expect_single_ack(x, 6, RM_OP_START, RM_WIRE_ERROR_CHANNELS_FAULTED, 1);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_CLEAR_FAULT, .seq = 7}), 0);
    expect_single_ack(x, 7, RM_OP_CLEAR_FAULT, 0, CHANNELS);
    assert_int_equal(channel(x, 3).state, RM_STATE_IDLE);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_START, .seq = 8, .channel_first = 3, .channel_count = 1}), 0);
    expect_single_ack(x, 8, RM_OP_START, 0, 1);
    /* started: a START of the same channel starts none and says so */
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_START, .seq = 9, .channel_first = 3, .channel_count = 1}), 0);
    expect_single_ack(x, 9, RM_OP_START, 0, 0);
}

/* the plant stops answering: no new pulse, every active channel faults, one NodeError names it */
static void test_measurements_stop_reported(void **state)
{
    fixture_t *x = *state;
    start_all(x, RM_Y_MICRO(100000));
    size_t errors = 0;
    int stopped = 0;
    for (unsigned t = 0; t < 30000U; t++) { /* 3 s, no plant */
        x->now += 100U;
        drain(x);
        for (size_t k = 0; k < count_of(x, RM_WIRE_NODE_ERROR_BASE); k++) {
            errors++;
            stopped |= error_at(x, k).code == RM_WIRE_ERROR_MEASUREMENTS_STOPPED;
        }
    }
    assert_true(stopped);
    assert_true(errors <= 2U); /* one report, not one per channel */
    rm_node_summary_t sum;
    rm_core_summary(&x->core, &sum);
    assert_int_equal(sum.faulted, CHANNELS);
    assert_int_equal(sum.active, 0);
    for (uint16_t c = 0; c < CHANNELS; c++) assert_int_equal(x->glue.v_last[c], 0); /* ramped to 0 V */
}

/* ---------------------------------------------------------------- drive, status, iterations */
static void test_start_converges_and_holds_at_0v(void **state)
{
    fixture_t *x = *state;
    rm_wire_set_targets_t m = {.seq = 1, .count = CHANNELS};
    for (uint16_t c = 0; c < CHANNELS; c++) {
        m.slot[c].channel = c;
        m.slot[c].target = RM_Y_MICRO(-400000 + 100000 * (int32_t)c); /* -0.4 .. 0.3 */
    }
    assert_int_equal(targets(x, &m), 0);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_START, .seq = 2}), 0);
    drain(x);
    assert_int_equal(count_of(x, RM_WIRE_COMMAND_ACK_BASE), 2);
    assert_int_equal(ack_at(x, 1).result, 0);
    size_t segs = plant(x);
    segs += run(x, 2000);
    assert_true(segs >= CHANNELS * 4U);
    for (uint16_t c = 0; c < CHANNELS; c++) {
        assert_int_equal(channel(x, c).state, RM_STATE_HOLD);
        assert_int_equal(channel(x, c).stop_reason, RM_STOP_CONVERGED);
        assert_int_equal(x->v[c], 0); /* every pulse ended at 0 V */
    }
    assert_int_equal(counters(x).tx_segments, segs);
}

static void test_stop_finishes_pulse_then_holds(void **state)
{
    fixture_t *x = *state;
    drain(x);
    start_all(x, RM_Y_ONE / 3);
    run(x, 3);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_STOP, .seq = 3}), 0);
    run(x, 200);
    for (uint16_t c = 0; c < CHANNELS; c++) {
        assert_int_equal(channel(x, c).state, RM_STATE_HOLD);
        assert_int_equal(x->v[c], 0);
    }
}

/* DriveSegments.Voltage is a fraction of A_max: with a 1200 V table the reset segment is
 * exactly -2^19, and the heartbeat carries A_max. */
static void test_drive_voltage_is_fraction_of_a_max(void **state)
{
    fixture_t *x = *state;
    start_node(x, CHANNELS, 1, 1200, 1200);
    drain(x);
    assert_int_equal(heartbeat_at(x, 0).a_max, 1200 * RM_VOLT_ONE);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_START, .seq = 1,
                                                         .channel_first = 0, .channel_count = 1}), 0);
    drain(x);
    const rm_wire_drive_segments_t d = drive_of(find(x, RM_WIRE_DRIVE_SEGMENTS_BASE, 0));
    assert_int_equal(d.count, 1);
    assert_int_equal(d.slot[0].channel, 0);
    assert_int_equal(d.slot[0].voltage, -(1 << 19));
}

/* ChannelStatus.Amplitude is the same fraction of A_max as the pulse was driven with. */
static void test_status_amplitude_is_fraction_of_a_max(void **state)
{
    fixture_t *x = *state;
    start_node(x, 1, 1, 1200, 1200);
    drain(x);
    start_all(x, RM_Y_ONE / 4);
    for (int i = 0; i < 200 && count_of(x, RM_WIRE_CHANNEL_STATUS_BASE) == 0; i++) {
        x->now += 1000U;
        drain(x);
        plant(x);
    }
    assert_int_equal(count_of(x, RM_WIRE_CHANNEL_STATUS_BASE), 1);
    const rm_wire_channel_status_t s = status_of(find(x, RM_WIRE_CHANNEL_STATUS_BASE, 0));
    const int32_t a_k = channel(x, 0).amplitude;
    assert_true(a_k != 0);
    assert_int_equal(s.slot[0].amplitude, rm_afrac_from_volt(a_k, 1200 * RM_VOLT_ONE));
}

/* ChannelStatus.Law is wide enough for the laws to come: a law above 3 survives the round
 * trip (a 2-bit field would report it as another law), and nothing is truncated silently. */
static void test_law_field_carries_four_bits(void **state)
{
    uint8_t d[RM_CAN_MAX_DLEN];
    rm_wire_channel_status_t back;
    rm_wire_channel_status_t s = {.count = 1, .slot = {{.channel = 1, .law = 9}}};
    (void)state;
    assert_true(RM_WIRE_CHANNEL_STATUS_LAW_BITS >= 4);
    assert_true(RM_WIRE_LAW_MAX <= RM_WIRE_CHANNEL_STATUS_LAW_MAX);
    assert_int_equal(rm_wire_channel_status_pack(d, sizeof d, &s), RM_WIRE_CHANNEL_STATUS_LENGTH);
    assert_int_equal(rm_wire_channel_status_unpack(&back, d, RM_WIRE_CHANNEL_STATUS_LENGTH), 0);
    assert_int_equal(back.slot[0].law, 9);
    s.slot[0].law = RM_WIRE_CHANNEL_STATUS_LAW_MAX + 1;
    assert_int_equal(rm_wire_channel_status_pack(d, sizeof d, &s), RM_WIRE_E_RANGE);
}

static void test_shutdown_ramps_every_channel_to_zero(void **state)
{
    fixture_t *x = *state;
    int away = 0, stopped = 0, aborting = 0;
    drain(x);
    start_all(x, RM_Y_ONE / 3);
    for (int i = 0; i < 100 && !away; i++) { /* until some channel is away from 0 V */
        x->now += 100U;
        drain(x);
        plant(x);
        for (uint16_t c = 0; c < CHANNELS; c++) {
            away |= x->v[c] != 0;
        }
    }
    assert_true(away);
    assert_int_equal(rm_can_stopped(&x->glue), 0);
    assert_int_equal(rm_can_shutdown(&x->glue, &x->core, x->now), 0);
    for (int i = 0; i < 20 && !stopped; i++) {
        x->now += RM_CAN_HEARTBEAT_US; /* a heartbeat each round */
        drain(x);
        for (size_t k = 0; k < count_of(x, RM_WIRE_HEARTBEAT_BASE); k++) {
            aborting |= heartbeat_at(x, k).state == RM_CAN_NODE_ABORTING;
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

/* Defence in depth: a channel the glue last drove away from 0 V gets a 0 V segment at shutdown
 * even if the core has nothing for it (here: the core was restarted and forgot it). */
static void test_safety_ramp_after_shutdown(void **state)
{
    fixture_t *x = *state;
    rm_core_config_t cfg;
    drain(x);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_START, .seq = 1,
                                                         .channel_first = 6, .channel_count = 1}), 0);
    drain(x);
    assert_int_equal(drive_of(find(x, RM_WIRE_DRIVE_SEGMENTS_BASE, 0)).slot[0].channel, 6);
    rm_core_config_default(&cfg);
    cfg.table = &x->table;
    cfg.channels = CHANNELS;
    assert_int_equal(rm_core_init(&x->core, &cfg), 0); /* every channel IDLE at 0 V again */
    assert_int_equal(rm_can_shutdown(&x->glue, &x->core, x->now), 0);
    drain(x);
    assert_int_equal(count_of(x, RM_WIRE_DRIVE_SEGMENTS_BASE), 1);
    const rm_wire_drive_segments_t d = drive_of(find(x, RM_WIRE_DRIVE_SEGMENTS_BASE, 0));
    assert_int_equal(d.count, 1);
    assert_int_equal(d.slot[0].channel, 6);
    assert_int_equal(d.slot[0].voltage, 0);
    assert_int_equal(d.slot[0].measure, 0);
    assert_int_equal(d.slew, rm_core_slew(&x->core));
    assert_int_equal(drain(x), 0);
    assert_int_equal(rm_can_stopped(&x->glue), 1);
}

/* Segments keep the slew they were emitted with: reset segments taken before a slew change
 * and not yet sent go out at the old slew, the next ones at the new (never mixed). */
static void test_one_slew_per_frame(void **state)
{
    fixture_t *x = *state;
    rm_can_frame_t f;
    size_t resets = 0, zeros = 0;
    start_node(x, BIG, BIG, 100, 400); /* 4 ms per reset */
    drain(x);
    start_all(x, RM_Y_ONE / 4);
    while (rm_can_poll_tx(&x->glue, &x->core, x->now, &f) == 1 &&
           rm_can_base(f.id) != RM_WIRE_DRIVE_SEGMENTS_BASE) {
    } /* the acks, then one frame of resets: the other 45 resets stay in the glue */
    assert_int_equal(drive_of(&f).slew, 100);
    resets += drive_of(&f).count;
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_SET_PARAM, .seq = 3,
                                                         .param_id = RM_WIRE_PARAM_ID_SLEW,
                                                         .value = 50}), 0);
    x->now += 5000U; /* the returns to 0 V are due */
    drain(x);
    for (size_t i = 0; i < count_of(x, RM_WIRE_DRIVE_SEGMENTS_BASE); i++) {
        const rm_wire_drive_segments_t d = drive_of(find(x, RM_WIRE_DRIVE_SEGMENTS_BASE, i));
        for (uint8_t k = 0; k < d.count; k++) {
            if (d.slot[k].voltage == -(1 << 19)) {
                assert_int_equal(d.slew, 100);
                resets++;
            } else {
                assert_int_equal(d.slot[k].voltage, 0);
                assert_int_equal(d.slew, 50);
                zeros++;
            }
        }
    }
    assert_int_equal(resets, BIG);
    assert_int_equal(zeros, BIG);
}

/* A segment for a channel the glue does not know (the core has more) is never sent. */
static void test_segment_for_missing_channel_never_sent(void **state)
{
    fixture_t *x = *state;
    assert_int_equal(rm_can_glue_init(&x->glue, NODE, 4, x->now), 0); /* the core has 8 */
    drain(x);
    assert_int_equal(rm_core_command(&x->core, &(rm_command_t){.opcode = RM_OP_START,
                                                               .channel_first = 5,
                                                               .channel_count = 1}), 0);
    drain(x);
    assert_int_equal(count_of(x, RM_WIRE_DRIVE_SEGMENTS_BASE), 0);
    assert_int_equal(count_of(x, RM_WIRE_NODE_ERROR_BASE), 1);
    assert_int_equal(error_at(x, 0).code, RM_WIRE_ERROR_BAD_CHANNEL);
    assert_int_equal(error_at(x, 0).channel, 5);
}

/* Many channels at once (60 channels and amplifiers, fast ramps), a plant that answers every
 * measured segment with 0 (never converges: iteration cap 3, then a parking pulse): full
 * DriveSegments frames, the measured segments together (few Measurements answers), each
 * channel's segments in order and none lost, exactly one status per completed iteration (7
 * per frame; none replaced before it was sent), the stop reported, the count within the cap. */
static void test_drive_frames_full_measures_grouped(void **state)
{
    fixture_t *x = *state;
    size_t drive = 0, with_meas = 0, segs = 0, meas = 0, status_frames = 0, statuses = 0;
    uint8_t phase[BIG] = {0};
    uint8_t last_state[BIG] = {0};
    start_node(x, BIG, BIG, RM_SLEW_LIMIT, 400);
    assert_int_equal(command(x, (rm_wire_node_command_t){.opcode = RM_OP_SET_PARAM, .seq = 1,
                                                         .param_id = RM_WIRE_PARAM_ID_MAX_ITER,
                                                         .value = 3}), 0);
    drain(x);
    start_all(x, RM_Y_MICRO(100000));
    for (unsigned t = 0; t < 2000U; t++) {
        x->now += 100U;
        drain(x);
        static rm_can_frame_t frames[MAXF];
        const size_t nf = x->nf;
        memcpy(frames, x->f, sizeof frames[0] * nf);
        for (size_t i = 0; i < nf; i++) {
            const rm_can_frame_t *f = &frames[i];
            if (rm_can_base(f->id) == RM_WIRE_CHANNEL_STATUS_BASE) {
                const rm_wire_channel_status_t st = status_of(f);
                status_frames++;
                statuses += st.count;
                for (uint8_t k = 0; k < st.count; k++) {
                    assert_true(st.slot[k].channel < BIG);
                    assert_true(st.slot[k].iteration <= 3); /* never above the cap */
                    last_state[st.slot[k].channel] = st.slot[k].state;
                }
            } else if (rm_can_base(f->id) == RM_WIRE_DRIVE_SEGMENTS_BASE) {
                const rm_wire_drive_segments_t d = drive_of(f);
                uint8_t nm = 0;
                drive++;
                for (uint8_t k = 0; k < d.count; k++) {
                    const uint16_t c = d.slot[k].channel;
                    assert_true(c < BIG);
                    /* the iteration's order: -A_max, 0, A, 0 (measured) */
                    switch (phase[c] % 4U) {
                    case 0: assert_int_equal(d.slot[k].voltage, -(1 << 19)); assert_int_equal(d.slot[k].measure, 0); break;
                    case 1: assert_int_equal(d.slot[k].voltage, 0); assert_int_equal(d.slot[k].measure, 0); break;
                    case 2: assert_int_equal(d.slot[k].measure, 0); break;
                    default: assert_int_equal(d.slot[k].voltage, 0); assert_int_equal(d.slot[k].measure, 1); break;
                    }
                    phase[c]++;
                    nm = (uint8_t)(nm + d.slot[k].measure);
                }
                segs += plant_frame(x, f, 1, 0);
                if (nm > 0) {
                    with_meas++;
                    meas += nm;
                }
            }
        }
    }
    /* 3 iterations + the parking pulse (the first pulse was the best) = 16 segments each */
    for (uint16_t c = 0; c < BIG; c++) {
        assert_int_equal(phase[c], 16);
        assert_int_equal(channel(x, c).state, RM_STATE_HOLD);
        assert_int_equal(channel(x, c).stop_reason, RM_STOP_ITERATION_CAP);
        assert_int_equal(channel(x, c).iteration, 3); /* the parking pulse is not counted */
        assert_int_equal(last_state[c], RM_STATE_HOLD); /* the stop was reported */
    }
    assert_int_equal(segs, BIG * 16U);
    assert_int_equal(meas, BIG * 4U);
    print_message("# %u channels: %zu segments in %zu DriveSegments frames (%zu with measured "
                  "segments), %zu statuses in %zu ChannelStatus frames\n",
                  BIG, segs, drive, with_meas, statuses, status_frames);
    assert_true(drive <= (segs + 14U) / 15U + 4U);      /* full frames (ideal 64) */
    assert_true(with_meas <= (meas + 14U) / 15U + 2U);  /* measured segments together (ideal 16) */
    assert_int_equal(statuses, BIG * 4U);                /* one per completed iteration */
    assert_true(status_frames <= (statuses + 6U) / 7U + 4U);
}

/* ---------------------------------------------------------------- queue, back-pressure */
static void test_tx_overflow_counted_and_reported(void **state)
{
    fixture_t *x = *state;
    drain(x);
    for (unsigned i = 0; i < RM_CAN_TXQ_LEN + 5U; i++) {
        (void)command(x, (rm_wire_node_command_t){.opcode = RM_OP_CLEAR_FAULT, .seq = (uint8_t)i});
    }
    assert_int_equal(counters(x).dropped, 5);
    drain(x);
    /* the acks that fitted, then one TX_OVERFLOW NodeError once there was room */
    assert_int_equal(count_of(x, RM_WIRE_COMMAND_ACK_BASE), RM_CAN_TXQ_LEN);
    assert_int_equal(count_of(x, RM_WIRE_NODE_ERROR_BASE), 1);
    assert_int_equal(error_at(x, 0).code, RM_WIRE_ERROR_TX_OVERFLOW);
    assert_int_equal(error_at(x, 0).detail, 5);
    x->now += RM_CAN_HEARTBEAT_US;
    drain(x);
    assert_int_equal(heartbeat_at(x, 0).frames_dropped, 5);
}

static void test_port_drops_counted_in_heartbeat(void **state)
{
    fixture_t *x = *state;
    drain(x);
    rm_can_note_dropped(&x->glue, 2);
    x->now += RM_CAN_HEARTBEAT_US;
    drain(x);
    assert_int_equal(heartbeat_at(x, 0).frames_dropped, 2);
    rm_can_note_dropped(&x->glue, UINT32_MAX); /* saturates */
    x->now += RM_CAN_HEARTBEAT_US;
    drain(x);
    assert_int_equal(heartbeat_at(x, 0).frames_dropped, 0xFFFF);
}

/* rm_can_rx_ready says no while the ack/error queue could not take the answers of one more
 * frame (a Measurements frame: one NodeError per slot); a frame handled anyway still fits. */
static void test_rx_ready_back_pressure(void **state)
{
    fixture_t *x = *state;
    rm_wire_measurements_t m = {.count = RM_WIRE_MEASUREMENTS_SLOTS};
    unsigned n = 0;
    drain(x);
    while (rm_can_rx_ready(&x->glue)) {
        (void)command(x, (rm_wire_node_command_t){.opcode = RM_OP_CLEAR_FAULT, .seq = (uint8_t)n});
        n++;
    }
    assert_int_equal(n, RM_CAN_TXQ_LEN - RM_CAN_RX_ROOM);
    for (uint8_t k = 0; k < m.count; k++) {
        m.slot[k].channel = (uint16_t)(k % CHANNELS); /* idle: every one unexpected */
    }
    (void)measurements(x, &m);
    assert_int_equal(counters(x).dropped, 0);
    drain(x);
    assert_int_equal(count_of(x, RM_WIRE_COMMAND_ACK_BASE), n);
    assert_int_equal(count_of(x, RM_WIRE_NODE_ERROR_BASE), RM_WIRE_MEASUREMENTS_SLOTS);
    assert_true(rm_can_rx_ready(&x->glue));
}

/* Random frames (any id of ours or not, any length, any bytes): never a crash, and every
 * NodeCommand / SetTargets frame of this node gets exactly one CommandAck with its seq. */
static void test_random_frames_one_ack_each(void **state)
{
    fixture_t *x = *state;
    uint32_t rng = 12345U;
    const uint32_t cmd = RM_WIRE_NODE_COMMAND_BASE + NODE, tgt = RM_WIRE_SET_TARGETS_BASE + NODE;
    const uint32_t ids[6] = {cmd, tgt, RM_WIRE_MEASUREMENTS_BASE + NODE,
                             RM_WIRE_NODE_COMMAND_BASE + NODE + 1U, RM_WIRE_HEARTBEAT_BASE + NODE,
                             RM_WIRE_DRIVE_SEGMENTS_BASE};
    drain(x);
    for (int i = 0; i < 3000; i++) {
        uint8_t d[RM_CAN_MAX_DLEN];
        rng = rng * 1103515245U + 12345U;
        const uint32_t id = ids[(rng >> 16) % 6U];
        rng = rng * 1103515245U + 12345U;
        uint8_t len = (uint8_t)((rng >> 16) % (RM_CAN_MAX_DLEN + 1U));
        if ((i % 4) == 0) { /* well-formed length, random content */
            len = id == cmd ? RM_WIRE_NODE_COMMAND_LENGTH : RM_CAN_MAX_DLEN;
        }
        for (size_t k = 0; k < sizeof d; k++) {
            rng = rng * 1103515245U + 12345U;
            d[k] = (uint8_t)(rng >> 24);
        }
        rm_wire_node_command_t c;
        rm_wire_set_targets_t t;
        assert_int_equal(rm_wire_node_command_unpack(&c, d, RM_WIRE_NODE_COMMAND_LENGTH), 0);
        if (id == cmd && (i % 8) == 0) { /* a valid opcode now and then */
            c.opcode = (uint8_t)(RM_OP_START + c.opcode % RM_WIRE_OPCODE_GET_PARAM);
            assert_int_equal(rm_wire_node_command_pack(d, sizeof d, &c), RM_WIRE_NODE_COMMAND_LENGTH);
        }
        assert_int_equal(rm_wire_set_targets_unpack(&t, d, RM_WIRE_SET_TARGETS_LENGTH), 0);
        (void)rm_can_handle_frame(&x->glue, &x->core, x->now, id, d, len);
        x->now += 37U;
        drain(x);
        const size_t acks = count_of(x, RM_WIRE_COMMAND_ACK_BASE);
        if ((id == cmd && len >= 2U) || (id == tgt && len >= 1U)) {
            assert_int_equal(acks, 1);
            const rm_wire_command_ack_t a = ack_at(x, 0);
            assert_int_equal(a.seq, id == cmd ? c.seq : t.seq);
            assert_int_equal(a.opcode, id == cmd ? c.opcode : RM_WIRE_OPCODE_ACK_SET_TARGETS);
            assert_true(a.result <= 0);
        } else {
            assert_int_equal(acks, 0);
        }
        plant(x);
        for (size_t k = 0; k < x->nf; k++) {
            assert_true(x->f[k].len <= RM_CAN_MAX_DLEN);
            assert_int_equal(rm_can_node(x->f[k].id), NODE);
        }
    }
    assert_int_equal(counters(x).dropped, 0);
}

#define T(name) cmocka_unit_test_setup_teardown(name, setup, teardown)
int main(void)
{
    const struct CMUnitTest tests[] = {
        T(test_rx_ids_are_the_nodes_inputs),
        T(test_init_rejects_bad_arguments),
        T(test_first_heartbeat_at_once),
        T(test_heartbeat_every_100ms_no_burst),
        T(test_uptime_across_clock_wrap),
        T(test_heartbeat_not_starved_and_reports_running),
        T(test_command_ack_counts_addressed_channels),
        T(test_command_count_zero_means_every_channel),
        T(test_node_wide_param_acks_zero_channels),
        T(test_law_selection_alone_sends_no_status),
        T(test_query_shows_the_selected_law),
        T(test_query_sends_status_of_every_channel),
        T(test_get_param_acks_the_raw_value),
        T(test_get_param_reads_the_channel_first),
        T(test_get_param_rejects_unknown_param_and_channel),
        T(test_reserved_and_unknown_opcodes_rejected),
        T(test_bad_law_rejected),
        T(test_bad_channel_range_rejected_nothing_started),
        T(test_bad_param_rejected),
        T(test_command_bad_length_acked_with_its_seq),
        T(test_command_without_seq_gets_node_error),
        T(test_oversize_and_null_frames_never_crash),
        T(test_other_nodes_and_messages_ignored),
        T(test_set_targets_applied),
        T(test_set_targets_bad_count),
        T(test_set_targets_bad_channel_applies_nothing),
        T(test_set_targets_bad_length),
        T(test_set_targets_sensor_lost_is_no_target),
        T(test_measurements_bad_count),
        T(test_measurements_bad_length),
        T(test_measurement_slots_answered_one_by_one),
        T(test_start_converges_and_holds_at_0v),
        T(test_stop_finishes_pulse_then_holds),
        T(test_drive_voltage_is_fraction_of_a_max),
        T(test_status_amplitude_is_fraction_of_a_max),
        T(test_law_field_carries_four_bits),
        T(test_shutdown_ramps_every_channel_to_zero),
        T(test_safety_ramp_after_shutdown),
        T(test_one_slew_per_frame),
        T(test_segment_for_missing_channel_never_sent),
        T(test_drive_frames_full_measures_grouped),
        T(test_forged_measurements_never_iterate),
        T(test_duplicate_node_refuses_to_drive),
        T(test_canopen_id_layout),
        T(test_auth_off_by_default),
        T(test_auth_commands),
        T(test_auth_targets),
        T(test_rx_dropped_counted_and_reported),
        T(test_fault_cause_start_refused_clear),
        T(test_measurements_stop_reported),
        T(test_tx_overflow_counted_and_reported),
        T(test_port_drops_counted_in_heartbeat),
        T(test_rx_ready_back_pressure),
        T(test_random_frames_one_ack_each),
    };
    return cmocka_run_group_tests_name("can_glue", tests, NULL, NULL);
}
