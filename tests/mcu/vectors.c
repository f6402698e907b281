/* The vector program: fixed-point results of the core, the wire codec and the CAN glue,
 * printed as "key value" lines. The same source is built for the host and for each Cortex-M
 * (run on an emulated mps2 board with semihosting); scripts/mcu-test compares the outputs bit
 * for bit, so a result that depends on the compiler, the ABI or the integer helpers of a core
 * without a divider (Cortex-M0+) shows up as a differing line.
 * Sections: fixed-point helpers, the built-in table, model outputs, law steps, codec round
 * trips, and a 16-channel node run through rm_can_handle_frame / rm_can_poll_tx against a toy
 * plant (one model per channel, its own gain), every frame hashed. Returns the number of
 * failed self-checks (codec round trips, the run converging). */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "remnant/can/glue.h"
#include "remnant/remnant_core.h"
#include "remnant_wire.h"
#include "toy_plant.h"
#include "vec_out.h"

#define VOLT(v) ((int32_t)(v) * RM_VOLT_ONE)
#define A_MAX_V 400

static int g_failed;

static void check(const char *what, int ok)
{
    if (!ok) {
        g_failed++;
        vec_int(what, 0); /* also in the vector file: a failing build differs from the host */
    }
}

/* ---------------------------------------------------------------- deterministic inputs */
static uint32_t g_lcg = 12345U;

static uint32_t rnd(void)
{
    g_lcg = g_lcg * 1664525U + 1013904223U;
    return g_lcg;
}

/* A value that fits a field of `bits` bits, signed or not (bits <= 32). */
static int64_t rnd_field(unsigned bits, int is_signed)
{
    const uint64_t span = (uint64_t)1 << bits;
    const uint64_t u = (((uint64_t)rnd() << 32) | rnd()) % span;
    return is_signed ? (int64_t)u - (int64_t)(span / 2U) : (int64_t)u;
}

static int32_t rnd_range(int32_t lo, int32_t hi)
{
    const uint64_t span = (uint64_t)((int64_t)hi - lo) + 1U;
    return (int32_t)((int64_t)lo + (int64_t)(rnd() % span));
}

/* ---------------------------------------------------------------- fixed point */
static void fixed_vectors(void)
{
    for (unsigned i = 0; i < 24; i++) {
        const int32_t a = (int32_t)rnd();
        const int32_t b = (int32_t)(rnd() >> (i % 16U));
        int32_t q = 0;
        vec_int_at("fixed.mul_q16", i, rm_mul_q(a, b, 16));
        vec_int_at("fixed.shr_round7", i, rm_shr_round64((int64_t)a * 3, 7));
        const int r = rm_div_round((int64_t)a << 8, (int64_t)(b / 256), 2, &q);
        vec_int_at("fixed.div_round.r", i, r);
        vec_int_at("fixed.div_round.q", i, r == 0 ? q : 0);
        const int32_t v = rnd_range(-VOLT(1500), VOLT(1500));
        const int32_t f = rm_afrac_from_volt(v, VOLT(1500));
        vec_int_at("fixed.afrac", i, f);
        vec_int_at("fixed.volt", i, rm_volt_from_afrac(f, VOLT(1500)));
        vec_int_at("fixed.ev_to_y", i, rm_ev_to_y(a));
    }
}

/* ---------------------------------------------------------------- table and model */
static _Alignas(4) uint8_t g_blob[RM_TABLE_BLOB_BYTES];
static _Alignas(4) uint8_t g_blob_hv[RM_TABLE_BLOB_BYTES];
static rm_table_t g_table, g_table_hv;

static void table_vectors(void)
{
    check("table.build", rm_table_build_uniform(g_blob, sizeof g_blob, VOLT(A_MAX_V), &g_table) == 0);
    check("table.build_hv", rm_table_build_uniform(g_blob_hv, sizeof g_blob_hv, VOLT(1500), &g_table_hv) == 0);
    vec_hex("table.crc", rm_crc32(0, g_blob, sizeof g_blob));
    vec_hex("table_hv.crc", rm_crc32(0, g_blob_hv, sizeof g_blob_hv));
    vec_int("table.pos_mul", g_table.pos_mul);
    vec_int("table_hv.pos_mul", g_table_hv.pos_mul);
    for (unsigned i = 0; i < 16; i++) {
        const int32_t al = rnd_range(-VOLT(A_MAX_V), VOLT(A_MAX_V));
        const int32_t be = rnd_range(-VOLT(A_MAX_V), al);
        vec_int_at("everett", i, rm_everett(&g_table, al, be));
    }
}

static void model_vectors(void)
{
    const rm_table_t *tables[2] = {&g_table, &g_table_hv};
    for (unsigned t = 0; t < 2; t++) {
        rm_model_t m;
        const int32_t a_max = tables[t]->a_max;
        check("model.init", rm_model_init(&m, tables[t], 72090 /* 1.1 */, -5000) == 0);
        /* a random input history: decreasing loops and a few resets (merges past depth) */
        for (unsigned i = 0; i < 40; i++) {
            int32_t u = (i % 13U == 12U) ? a_max : rnd_range(-a_max, a_max);
            if (i % 17U == 16U) {
                u = -a_max;
            }
            check("model.apply", rm_model_apply(&m, u) == 0);
            vec_int_at(t == 0 ? "model.y" : "model_hv.y", i, rm_model_output(&m));
        }
        vec_int(t == 0 ? "model.merges" : "model_hv.merges", m.merges);
        for (unsigned i = 0; i <= 16; i++) {
            const int32_t A = (int32_t)(((int64_t)a_max * i) / 16);
            int32_t y = 0, s = 0, back = 0;
            const int sign = (i & 1U) ? 1 : -1;
            const int32_t As = sign < 0 ? A : -A;
            check("model.rho", rm_model_rho(&m, As, sign, &y) == 0);
            check("model.drho", rm_model_drho(&m, As, sign, &s) == 0);
            check("model.rho_inv", rm_model_rho_inv(&m, y, sign, &back) == 0);
            vec_int_at(t == 0 ? "model.rho" : "model_hv.rho", i, y);
            vec_int_at(t == 0 ? "model.drho" : "model_hv.drho", i, s);
            vec_int_at(t == 0 ? "model.rho_inv" : "model_hv.rho_inv", i, back);
        }
    }
}

/* ---------------------------------------------------------------- laws */
static void law_vectors(void)
{
    static const int32_t targets[] = {-524288, -104858, 0, 209715, 629146}; /* -0.5 .. 0.6 FS */
    rm_model_t model, plant;
    check("law.model", rm_model_init(&model, &g_table, 65536, 0) == 0);
    check("law.plant", rm_model_init(&plant, &g_table, 70779 /* 1.08 */, 3000) == 0);
    for (unsigned law = 0; law < RM_LAW_COUNT; law++) {
        for (unsigned t = 0; t < sizeof targets / sizeof targets[0]; t++) {
            rm_law_params_t p;
            rm_law_state_t s;
            int32_t a = 0;
            unsigned steps = 0;
            rm_law_params_default(&p);
            int r = rm_law_begin(&s, (rm_law_id_t)law, &p, &model, targets[t], &a);
            vec_int_at("law.begin", law * 16U + t, r == 0 ? a : r);
            while (r == 0 && steps < 40U) {
                rm_law_step_t st;
                int32_t y = 0;
                check("law.rho", rm_model_rho(&plant, a, s.reset_sign, &y) == 0);
                r = rm_law_update(&s, &p, &model, y, &st);
                steps++;
                if (r != 0 || st.stop_reason != RM_STOP_NONE) {
                    vec_int_at("law.stop", law * 16U + t, r != 0 ? r : st.stop_reason);
                    vec_int_at("law.e", law * 16U + t, st.e);
                    break;
                }
                a = st.a_next;
                vec_int_at("law.a", law * 64U * 16U + t * 64U + steps, a);
            }
            vec_int_at("law.steps", law * 16U + t, steps);
        }
    }
}

/* ---------------------------------------------------------------- codec round trips */
#define ROUND_TRIP(name, type, len)                                                           \
    do {                                                                                      \
        uint8_t buf[64];                                                                      \
        type back;                                                                            \
        memset(&back, 0, sizeof back);                                                       \
        const int pr = rm_wire_##name##_pack(buf, sizeof buf, &msg);                           \
        check(#name ".pack", pr == (len));                                                    \
        check(#name ".unpack", rm_wire_##name##_unpack(&back, buf, (size_t)(len)) == 0);      \
        check(#name ".equal", memcmp(&back, &msg, sizeof msg) == 0);                          \
        vec_hex(#name ".crc", rm_crc32(0, buf, (size_t)(len)));                               \
    } while (0)

#define F(bits, sgn) rnd_field((bits), (sgn))

static void codec_vectors(void)
{
    for (unsigned round = 0; round < 8; round++) {
        {
            rm_wire_node_command_t msg;
            memset(&msg, 0, sizeof msg); /* padding compared by memcmp */
            msg.opcode = (uint8_t)F(8, 0);
            msg.seq = (uint8_t)F(8, 0);
            msg.channel_first = (uint16_t)rnd_range(0, 1023);
            msg.channel_count = (uint16_t)rnd_range(0, 1024);
            msg.law = (uint8_t)F(8, 0);
            msg.param_id = (uint8_t)F(8, 0);
            msg.value = (int32_t)F(32, 1);
            ROUND_TRIP(node_command, rm_wire_node_command_t, RM_WIRE_NODE_COMMAND_LENGTH);
        }
        {
            rm_wire_command_ack_t msg;
            memset(&msg, 0, sizeof msg);
            msg.seq = (uint8_t)F(8, 0);
            msg.opcode = (uint8_t)F(8, 0);
            msg.result = (int16_t)F(16, 1);
            msg.detail = (int32_t)F(32, 1);
            ROUND_TRIP(command_ack, rm_wire_command_ack_t, RM_WIRE_COMMAND_ACK_LENGTH);
        }
        {
            rm_wire_set_targets_t msg;
            memset(&msg, 0, sizeof msg);
            msg.seq = (uint8_t)F(8, 0);
            msg.count = (uint8_t)rnd_range(1, RM_WIRE_SET_TARGETS_SLOTS);
            for (unsigned k = 0; k < RM_WIRE_SET_TARGETS_SLOTS; k++) {
                msg.slot[k].channel = (uint16_t)F(RM_WIRE_SET_TARGETS_CHANNEL_BITS, 0);
                msg.slot[k].target = (int32_t)F(RM_WIRE_SET_TARGETS_TARGET_BITS, 1);
            }
            ROUND_TRIP(set_targets, rm_wire_set_targets_t, RM_WIRE_SET_TARGETS_LENGTH);
        }
        {
            rm_wire_drive_segments_t msg;
            memset(&msg, 0, sizeof msg);
            msg.count = (uint8_t)rnd_range(1, RM_WIRE_DRIVE_SEGMENTS_SLOTS);
            msg.seq = (uint8_t)F(8, 0);
            msg.slew = (uint16_t)F(16, 0);
            for (unsigned k = 0; k < RM_WIRE_DRIVE_SEGMENTS_SLOTS; k++) {
                msg.slot[k].channel = (uint16_t)F(RM_WIRE_DRIVE_SEGMENTS_CHANNEL_BITS, 0);
                msg.slot[k].measure = (uint8_t)F(1, 0);
                msg.slot[k].voltage = (int32_t)F(RM_WIRE_DRIVE_SEGMENTS_VOLTAGE_BITS, 1);
            }
            ROUND_TRIP(drive_segments, rm_wire_drive_segments_t, RM_WIRE_DRIVE_SEGMENTS_LENGTH);
        }
        {
            rm_wire_measurements_t msg;
            memset(&msg, 0, sizeof msg);
            msg.count = (uint8_t)rnd_range(1, RM_WIRE_MEASUREMENTS_SLOTS);
            msg.seq = (uint8_t)F(8, 0);
            for (unsigned k = 0; k < RM_WIRE_MEASUREMENTS_SLOTS; k++) {
                msg.slot[k].channel = (uint16_t)F(RM_WIRE_MEASUREMENTS_CHANNEL_BITS, 0);
                msg.slot[k].remnant = (int32_t)F(RM_WIRE_MEASUREMENTS_REMNANT_BITS, 1);
            }
            ROUND_TRIP(measurements, rm_wire_measurements_t, RM_WIRE_MEASUREMENTS_LENGTH);
        }
        {
            rm_wire_channel_status_t msg;
            memset(&msg, 0, sizeof msg);
            msg.count = (uint8_t)rnd_range(1, RM_WIRE_CHANNEL_STATUS_SLOTS);
            for (unsigned k = 0; k < RM_WIRE_CHANNEL_STATUS_SLOTS; k++) {
                msg.slot[k].channel = (uint16_t)F(RM_WIRE_CHANNEL_STATUS_CHANNEL_BITS, 0);
                msg.slot[k].state = (uint8_t)F(RM_WIRE_CHANNEL_STATUS_STATE_BITS, 0);
                msg.slot[k].stop_reason = (uint8_t)F(RM_WIRE_CHANNEL_STATUS_STOP_REASON_BITS, 0);
                msg.slot[k].law = (uint8_t)F(RM_WIRE_CHANNEL_STATUS_LAW_BITS, 0);
                msg.slot[k].iteration = (uint8_t)F(RM_WIRE_CHANNEL_STATUS_ITERATION_BITS, 0);
                msg.slot[k].amplitude = (int32_t)F(RM_WIRE_CHANNEL_STATUS_AMPLITUDE_BITS, 1);
                msg.slot[k].error = (int32_t)F(RM_WIRE_CHANNEL_STATUS_ERROR_BITS, 1);
            }
            ROUND_TRIP(channel_status, rm_wire_channel_status_t, RM_WIRE_CHANNEL_STATUS_LENGTH);
        }
        {
            rm_wire_node_error_t msg;
            memset(&msg, 0, sizeof msg);
            msg.code = (int16_t)F(16, 1);
            msg.channel = (uint16_t)F(16, 0);
            msg.detail = (uint32_t)F(32, 0);
            ROUND_TRIP(node_error, rm_wire_node_error_t, RM_WIRE_NODE_ERROR_LENGTH);
        }
        {
            rm_wire_heartbeat_t msg;
            memset(&msg, 0, sizeof msg);
            msg.state = (uint8_t)F(8, 0);
            msg.protocol_version = (uint8_t)F(8, 0);
            msg.channels = (uint16_t)F(16, 0);
            msg.uptime_ms = (uint32_t)F(32, 0);
            msg.holding = (uint16_t)F(16, 0);
            msg.active = (uint16_t)F(16, 0);
            msg.faulted = (uint16_t)F(16, 0);
            msg.frames_dropped = (uint16_t)F(16, 0);
            msg.a_max = (uint32_t)F(32, 0);
            ROUND_TRIP(heartbeat, rm_wire_heartbeat_t, RM_WIRE_HEARTBEAT_LENGTH);
        }
    }
    { /* an out-of-range field is refused and leaves the buffer alone */
        uint8_t buf[64] = {0};
        rm_wire_drive_segments_t msg;
        memset(&msg, 0, sizeof msg);
        msg.count = 1;
        msg.slot[0].channel = 1024; /* 10 bits */
        check("codec.range", rm_wire_drive_segments_pack(buf, sizeof buf, &msg) == RM_WIRE_E_RANGE);
        check("codec.untouched", buf[0] == 0U);
    }
}

/* ---------------------------------------------------------------- a node run */
#define RUN_NODE 2U
#define RUN_CHANNELS 16U
#define RUN_AMPS 4U
#define RUN_STEP_US 100U
#define RUN_MS 4000U

typedef struct run {
    rm_core_t core;
    rm_can_glue_t glue;
    rm_model_t model[RUN_CHANNELS]; /* the toy plant: one model per channel, its own gain */
    toy_plant_t plant;
    uint32_t now;
    uint32_t frames, crc;
} run_t;

static run_t g_run; /* static: the core is large for the emulated board's stack */

static void run_rx(run_t *x, uint32_t base, const uint8_t *data, uint8_t len)
{
    const int r = rm_can_handle_frame(&x->glue, &x->core, x->now, rm_can_id(base, RUN_NODE), data, len);
    x->crc = rm_crc32(x->crc, (const uint8_t *)&r, sizeof r);
}

/* The plant: applies each segment to its channel's model; answers measured ones. */
static void plant_frame(run_t *x, const rm_can_frame_t *f)
{
    uint8_t buf[RM_WIRE_MEASUREMENTS_LENGTH];
    const uint32_t faults = x->plant.faults;
    const int r = toy_plant_frame(&x->plant, f, buf);
    check("run.plant_frame", r >= 0);
    check("run.plant_faults", x->plant.faults == faults);
    if (r == 1) {
        run_rx(x, RM_WIRE_MEASUREMENTS_BASE, buf, sizeof buf);
    }
}

static void run_poll(run_t *x)
{
    rm_can_frame_t f;
    while (rm_can_poll_tx(&x->glue, &x->core, x->now, &f) == 1) {
        x->frames++;
        x->crc = rm_crc32(x->crc, (const uint8_t *)&f.id, sizeof f.id);
        x->crc = rm_crc32(x->crc, &f.len, 1);
        x->crc = rm_crc32(x->crc, f.data, f.len);
        if (rm_can_base(f.id) == RM_WIRE_DRIVE_SEGMENTS_BASE) {
            plant_frame(x, &f);
        }
    }
}

static void run_command(run_t *x, rm_wire_node_command_t c)
{
    uint8_t buf[RM_WIRE_NODE_COMMAND_LENGTH];
    check("run.cmd_pack", rm_wire_node_command_pack(buf, sizeof buf, &c) == RM_WIRE_NODE_COMMAND_LENGTH);
    run_rx(x, RM_WIRE_NODE_COMMAND_BASE, buf, sizeof buf);
}

static void run_vectors(void)
{
    run_t *x = &g_run;
    rm_core_config_t cfg;
    rm_wire_set_targets_t st;
    uint8_t buf[RM_WIRE_SET_TARGETS_LENGTH];
    const uint8_t garbage[5] = {1, 2, 3, 4, 5};

    memset(x, 0, sizeof *x);
    x->now = 0xFFFF0000U; /* the clock wraps during the run */
    rm_core_config_default(&cfg);
    cfg.table = &g_table;
    cfg.channels = RUN_CHANNELS;
    cfg.n_amp = RUN_AMPS;
    cfg.slew = 800;
    check("run.core_init", rm_core_init(&x->core, &cfg) == 0);
    check("run.glue_init", rm_can_glue_init(&x->glue, RUN_NODE, RUN_CHANNELS, x->now) == 0);
    for (unsigned c = 0; c < RUN_CHANNELS; c++) {
        const int32_t gain = 65536 - 6000 + (int32_t)(c * 800U); /* 0.91 .. 1.09 */
        check("run.plant", rm_model_init(&x->model[c], &g_table, gain, (int32_t)c * 500 - 4000) == 0);
    }
    x->plant = (toy_plant_t){.model = x->model, .channels = RUN_CHANNELS, .a_max = g_table.a_max};
    /* targets -0.6 .. 0.6 FS, one SetTargets frame per 15 channels */
    for (unsigned first = 0; first < RUN_CHANNELS; first += RM_WIRE_SET_TARGETS_SLOTS) {
        memset(&st, 0, sizeof st);
        st.seq = (uint8_t)(10U + first);
        for (unsigned c = first; c < RUN_CHANNELS && st.count < RM_WIRE_SET_TARGETS_SLOTS; c++) {
            st.slot[st.count].channel = (uint16_t)c;
            st.slot[st.count].target = -629146 + (int32_t)(c * 83886U);
            st.count++;
        }
        check("run.targets_pack", rm_wire_set_targets_pack(buf, sizeof buf, &st) == RM_WIRE_SET_TARGETS_LENGTH);
        run_rx(x, RM_WIRE_SET_TARGETS_BASE, buf, sizeof buf);
    }
    run_rx(x, RM_WIRE_NODE_COMMAND_BASE, garbage, sizeof garbage); /* malformed: an error */
    run_command(x, (rm_wire_node_command_t){.opcode = RM_OP_SELECT_LAW, .seq = 1, .channel_first = 0,
                                            .channel_count = 4, .law = RM_LAW_BASELINE});
    run_command(x, (rm_wire_node_command_t){.opcode = RM_OP_SELECT_LAW, .seq = 2, .channel_first = 4,
                                            .channel_count = 4, .law = RM_LAW_NEWTON});
    run_command(x, (rm_wire_node_command_t){.opcode = RM_OP_START, .seq = 3});
    for (unsigned t = 0; t < RUN_MS * 1000U / RUN_STEP_US; t++) {
        x->now += RUN_STEP_US;
        run_poll(x);
    }
    run_command(x, (rm_wire_node_command_t){.opcode = RM_OP_QUERY, .seq = 4});
    for (unsigned t = 0; t < 100U; t++) {
        x->now += RUN_STEP_US;
        run_poll(x);
    }
    vec_int("run.frames", x->frames);
    vec_int("run.segments", x->plant.segments);
    vec_int("run.measured", x->plant.measured);
    vec_hex("run.crc", x->crc);
    unsigned holding = 0;
    for (unsigned c = 0; c < RUN_CHANNELS; c++) {
        rm_channel_status_t s;
        check("run.status", rm_core_channel_status(&x->core, (uint16_t)c, &s) == 0);
        vec_int_at("run.state", c, s.state);
        vec_int_at("run.stop", c, s.stop_reason);
        vec_int_at("run.iteration", c, s.iteration);
        vec_int_at("run.amplitude", c, s.amplitude);
        vec_int_at("run.error", c, s.error);
        holding += s.state == RM_STATE_HOLD ? 1U : 0U;
    }
    check("run.all_hold", holding == RUN_CHANNELS);
    /* shutdown reaches 0 V on every channel */
    check("run.shutdown", rm_can_shutdown(&x->glue, &x->core, x->now) == 0);
    for (unsigned t = 0; t < 2000U && !rm_can_stopped(&x->glue); t++) {
        x->now += RUN_STEP_US;
        run_poll(x);
    }
    check("run.stopped", rm_can_stopped(&x->glue) == 1);
    vec_hex("run.crc_after_shutdown", x->crc);
}

int main(void)
{
    vec_int("rm_max_channels", RM_MAX_CHANNELS);
    fixed_vectors();
    table_vectors();
    model_vectors();
    law_vectors();
    codec_vectors();
    run_vectors();
    vec_int("failed", g_failed);
    return g_failed == 0 ? 0 : 1;
}
