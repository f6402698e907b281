/* libFuzzer target: the node's frame entry point, rm_can_handle_frame + rm_can_poll_tx, with
 * the real core, the generated codec and the invariant checker (frame_check.h) on EVERY frame
 * the node sends.
 *
 * Input: a 7-byte node configuration, then records until the input ends:
 *   config: node (b0 & 15), channels 1 + b1 % 24, n_amp 1 + b2 % channels, slew u16 (b3 b4,
 *           0 -> 1), A_max 1 + (u16 b5 b6) % 2000 V; the clock starts near the uint32 wrap
 *           when b0 & 0x80.
 *   record: op, dt, then op's payload (missing bytes read as 0):
 *     dt: the clock advances dt^2 * 16 us first (0 .. ~1 s);
 *     op % 8 = 0: NodeCommand to this node, 12 bytes (every field raw: opcode, seq, ...)
 *              1: SetTargets to this node, 64 bytes
 *              2: Measurements to this node, 64 bytes (anything, unexpected or not)
 *              3: the plant answers the measured segments sent so far (Measurements with the
 *                 DriveSegments' Seq), one remnant per segment from 3 bytes (i22, raw -2^21 =
 *                 SENSOR_LOST)
 *              4: any frame: id u16 (& 0x7FF: other nodes, other messages), len (% 65), bytes
 *              5: rm_can_shutdown()
 *              6: the port runs for u16 * 1024 us: polls every 500 us (200 polls at most,
 *                 then one jump over the rest: timeouts), the auto plant answering
 *              7: the automatic plant on/off: every measured segment answered at once with a
 *                 remnant that follows the drive (so channels iterate, converge, stop)
 * After each record every frame the node has to send is drained and checked; every
 * NodeCommand / SetTargets addressed to the node must be answered by exactly one CommandAck
 * with its Seq. At the end, after a shutdown, the node must reach rm_can_stopped() within a
 * bounded (simulated) time. */
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "frame_check.h"
#include "fuzz_input.h"
#include "remnant/can/glue.h"
#include "remnant_wire.h"

#define MAX_CHANNELS_FUZZ 24U
#define PENDING_MAX 256U
#define DRAIN_MAX 512 /* frames per drain: more means the node never stops sending */

typedef struct pending {
    uint8_t seq;
    uint16_t channel;
} pending_t;

typedef struct harness {
    rm_core_t core;
    rm_can_glue_t glue;
    rm_table_t table;
    _Alignas(4) uint8_t blob[RM_TABLE_BLOB_BYTES];
    fc_state_t fc;
    uint32_t now;
    pending_t pend[PENDING_MAX];
    unsigned npend;
    int auto_plant;
    unsigned lost_pending; /* measured segments the list had no room for */
    uint32_t fresh;        /* the harness's freshness counter for the secured frames it signs */
} harness_t;

/* the key of a node set up with it (config byte 0, bit 6) */
static const uint8_t FUZZ_KEY[16] = {0x2b, 0x7e, 0x15, 0x16, 0x28, 0xae, 0xd2, 0xa6,
                                     0xab, 0xf7, 0x15, 0x88, 0x09, 0xcf, 0x4f, 0x3c};

static harness_t H;
static int trace; /* FUZZ_GLUE_TRACE set: every record and frame on stderr (reproducers) */

static void trace_frame(const harness_t *h, const char *dir, uint32_t id, const uint8_t *d, uint8_t len)
{
    if (!trace) {
        return;
    }
    fprintf(stderr, "t=%10u %s id 0x%03x len %2u:", h->now, dir, id, len);
    for (uint8_t k = 0; k < len && k < 24U; k++) {
        fprintf(stderr, " %02x", d[k]);
    }
    if (rm_can_base(id) == RM_WIRE_DRIVE_SEGMENTS_BASE && len == RM_WIRE_DRIVE_SEGMENTS_LENGTH) {
        rm_wire_drive_segments_t m;
        (void)rm_wire_drive_segments_unpack(&m, d, len);
        fprintf(stderr, " | seq %u:", m.seq);
        for (unsigned k = 0; k < m.count && k < RM_WIRE_DRIVE_SEGMENTS_SLOTS; k++) {
            fprintf(stderr, " ch%u%s %d", m.slot[k].channel, m.slot[k].measure ? "(m)" : "", m.slot[k].voltage);
        }
    }
    fputc('\n', stderr);
}

static void on_measured(void *ctx, uint8_t seq, uint16_t channel)
{
    harness_t *h = ctx;
    if (h->npend < PENDING_MAX) {
        h->pend[h->npend].seq = seq;
        h->pend[h->npend].channel = channel;
        h->npend++;
    } else {
        h->lost_pending++;
    }
}

static void note_core(harness_t *h)
{
    fc_note_slew(&h->fc, rm_core_slew(&h->core));
    fc_note_stopped(&h->fc, rm_can_stopped(&h->glue));
}

/* Sends every frame the node has now; returns how many. */
static int drain(harness_t *h, const char *what)
{
    rm_can_frame_t f;
    int n = 0;
    for (; n < DRAIN_MAX; n++) {
        memset(&f, 0, sizeof f);
        if (!rm_can_poll_tx(&h->glue, &h->core, h->now, &f)) {
            break;
        }
        trace_frame(h, "tx", f.id, f.data, f.len);
        fc_check(&h->fc, &f, what, on_measured, h);
        note_core(h);
    }
    note_core(h);
    return n;
}

static void deliver(harness_t *h, uint32_t id, const uint8_t *d, uint8_t len, const char *what)
{
    trace_frame(h, "rx", id, d, len);
    (void)rm_can_handle_frame(&h->glue, &h->core, h->now, id, d, len);
    note_core(h);
    (void)drain(h, what);
}

/* A command-like frame to the node: exactly one CommandAck with its Seq must come back. */
static void deliver_acked(harness_t *h, uint32_t base, const uint8_t *d, uint8_t len,
                          uint8_t seq, const char *what)
{
    const uint32_t acks = h->fc.acks;
    deliver(h, rm_can_id(base, h->fc.node), d, len, what);
    if (h->fc.acks != acks + 1U || h->fc.last_ack_seq != seq) {
        fc_fail("%s: %u CommandAck(s) (last seq %u) for seq %u", what, h->fc.acks - acks,
                h->fc.last_ack_seq, seq);
    }
}

/* The Mac field of a secured frame: the first 4 bytes of the CMAC over the identifier and the
 * frame packed with Mac = 0 (schema), as its little-endian u32. */
static uint32_t fuzz_mac(uint32_t id, const uint8_t *d, uint8_t len)
{
    rm_cmac_key_t k;
    uint8_t msg[2 + RM_CAN_MAX_DLEN], tag[16];
    rm_cmac_init(&k, FUZZ_KEY);
    msg[0] = (uint8_t)id;
    msg[1] = (uint8_t)(id >> 8);
    memcpy(&msg[2], d, len);
    rm_cmac(&k, msg, 2U + (size_t)len, tag);
    return (uint32_t)tag[0] | ((uint32_t)tag[1] << 8) | ((uint32_t)tag[2] << 16) | ((uint32_t)tag[3] << 24);
}

/* A secured frame from fuzz bytes d (len bytes): with sign, Freshness and Mac made valid with the
 * harness key (the node executes it when it has that key), else sent as the fuzzer wrote it. */
static void deliver_secured(harness_t *h, uint32_t base, uint8_t *d, uint8_t len, int sign, const char *what)
{
    const uint32_t id = rm_can_id(base, h->fc.node);
    if (sign && base == RM_WIRE_SECURED_COMMAND_BASE) {
        rm_wire_secured_command_t m;
        (void)rm_wire_secured_command_unpack(&m, d, len);
        m.freshness = ++h->fresh;
        m.mac = 0;
        (void)rm_wire_secured_command_pack(d, len, &m);
        m.mac = fuzz_mac(id, d, len);
        (void)rm_wire_secured_command_pack(d, len, &m);
    } else if (sign) {
        rm_wire_secured_targets_t m;
        (void)rm_wire_secured_targets_unpack(&m, d, len);
        m.freshness = ++h->fresh;
        m.mac = 0;
        (void)rm_wire_secured_targets_pack(d, len, &m);
        m.mac = fuzz_mac(id, d, len);
        (void)rm_wire_secured_targets_pack(d, len, &m);
    }
    deliver_acked(h, base, d, len, base == RM_WIRE_SECURED_COMMAND_BASE ? d[1] : d[0], what);
}

/* The plant's answer for one measured channel: a remnant that moves with the channel's last
 * pulse amplitude (crudely), so the laws see a consistent response and iterate deeply. */
static int32_t auto_remnant(const harness_t *h, uint16_t channel)
{
    rm_channel_status_t st;
    if (rm_core_channel_status(&h->core, channel, &st) != 0 || h->core.a_max <= 0) {
        return 0;
    }
    const int64_t y = (int64_t)st.amplitude * (1 << 20) / h->core.a_max; /* A / A_max in FS */
    return rm_clamp32(rm_sat32(y), -RM_Y_WIRE_MAX, RM_Y_WIRE_MAX);
}

/* Answers the pending measured segments, grouped by DriveSegments Seq, 15 per frame. */
static void plant_answer(harness_t *h, input_t *in, int automatic)
{
    unsigned k = 0;
    while (k < h->npend) {
        rm_wire_measurements_t m;
        memset(&m, 0, sizeof m);
        m.seq = h->pend[k].seq;
        while (k < h->npend && m.count < RM_WIRE_MEASUREMENTS_SLOTS && h->pend[k].seq == m.seq) {
            int32_t y;
            if (automatic) {
                y = auto_remnant(h, h->pend[k].channel);
            } else {
                uint8_t b[3];
                take_n(in, b, 3);
                y = (int32_t)(((uint32_t)b[0] | ((uint32_t)b[1] << 8) | ((uint32_t)b[2] << 16)) & 0x3FFFFFU);
                if (y >= (1 << 21)) {
                    y -= 1 << 22; /* i22: raw -2^21 is SENSOR_LOST */
                }
            }
            m.slot[m.count].channel = h->pend[k].channel;
            m.slot[m.count].remnant = y;
            m.count++;
            k++;
        }
        uint8_t d[RM_WIRE_MEASUREMENTS_LENGTH];
        if (rm_wire_measurements_pack(d, sizeof d, &m) != RM_WIRE_MEASUREMENTS_LENGTH) {
            fc_fail("harness: Measurements do not pack");
        }
        /* the answer may make the node send more measured segments: they join the list */
        deliver(h, rm_can_id(RM_WIRE_MEASUREMENTS_BASE, h->fc.node), d, sizeof d,
                automatic ? "auto plant" : "plant answer");
    }
    /* answered: drop them (those added while answering stay) */
    memmove(h->pend, h->pend + k, (h->npend - k) * sizeof h->pend[0]);
    h->npend -= k;
}

/* The port's loop for `us` microseconds: poll every RUN_STEP_US, at most RUN_STEPS times,
 * then jump over what is left. */
#define RUN_STEP_US 500U
#define RUN_STEPS 200U
static void run_for(harness_t *h, uint32_t us)
{
    for (unsigned k = 0; k < RUN_STEPS && us > 0U; k++) {
        const uint32_t dt = us < RUN_STEP_US ? us : RUN_STEP_US;
        h->now += dt;
        us -= dt;
        (void)drain(h, "run");
        if (h->auto_plant && h->npend > 0U) {
            plant_answer(h, NULL, 1);
        }
    }
    h->now += us;
    (void)drain(h, "run");
}

static void setup(harness_t *h, input_t *in)
{
    uint8_t c[7];
    take_n(in, c, sizeof c);
    const uint8_t node = (uint8_t)(c[0] & 15U);
    const uint16_t channels = (uint16_t)(1U + c[1] % MAX_CHANNELS_FUZZ);
    const uint16_t n_amp = (uint16_t)(1U + c[2] % channels);
    uint16_t slew = (uint16_t)(c[3] | (c[4] << 8));
    const int32_t a_max_v = 1 + (int32_t)((unsigned)(c[5] | (c[6] << 8)) % 2000U);
    rm_core_config_t cfg;

    slew = (uint16_t)(1U + (slew - 1U) % RM_SLEW_LIMIT); /* within the build's hard limit */
    h->now = (c[0] & 0x80U) ? 0xFFFF0000U : 1000U;
    h->fresh = 0;
    if (rm_table_build_uniform(h->blob, sizeof h->blob, a_max_v * RM_VOLT_ONE, &h->table) != 0) {
        fc_fail("harness: uniform table for %d V refused", a_max_v);
    }
    rm_core_config_default(&cfg);
    cfg.table = &h->table;
    cfg.channels = channels;
    cfg.n_amp = n_amp;
    cfg.slew = slew;
    if (rm_core_init(&h->core, &cfg) != 0 || rm_can_glue_init(&h->glue, node, channels, h->now) != 0) {
        fc_fail("harness: init refused (channels %u, n_amp %u, slew %u)", channels, n_amp, slew);
    }
    fc_init(&h->fc, node, channels, h->core.a_max);
    if (c[0] & 0x40U) {
        rm_can_set_key(&h->glue, FUZZ_KEY); /* moving commands only when secured */
    }
    h->npend = 0;
    h->auto_plant = 0;
    h->lost_pending = 0;
    note_core(h);
}

/* After a shutdown: the node must get to rm_can_stopped() (every channel at 0 V, nothing left)
 * within bounded simulated time, answering what the plant is asked on the way. */
static void finish_shutdown(harness_t *h)
{
    uint32_t step = 1000U;
    for (int k = 0; k < 200; k++) {
        (void)drain(h, "shutdown drain");
        if (h->npend > 0U) {
            plant_answer(h, NULL, 1);
        }
        if (rm_can_stopped(&h->glue)) {
            return;
        }
        h->now += step;
        if (step < (1U << 29)) {
            step *= 2U;
        }
    }
    fc_fail("rm_can_stopped() never became 1 after rm_can_shutdown()");
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    harness_t *h = &H;
    input_t in = {data, size};
    uint8_t d[RM_CAN_MAX_DLEN];

    if (size < 7U) {
        return 0;
    }
    trace = getenv("FUZZ_GLUE_TRACE") != NULL;
    setup(h, &in);
    (void)drain(h, "start-up");
    while (in.n > 0U) {
        const uint8_t op = take(&in);
        const uint8_t dt = take(&in);
        h->now += (uint32_t)dt * dt * 16U;
        memset(d, 0, sizeof d);
        switch (op % 10U) {
        case 0:
            take_n(&in, d, RM_WIRE_NODE_COMMAND_LENGTH);
            deliver_acked(h, RM_WIRE_NODE_COMMAND_BASE, d, RM_WIRE_NODE_COMMAND_LENGTH, d[1],
                          h->fc.shutdown ? "NodeCommand after shutdown" : "NodeCommand");
            break;
        case 1:
            take_n(&in, d, RM_WIRE_SET_TARGETS_LENGTH);
            deliver_acked(h, RM_WIRE_SET_TARGETS_BASE, d, RM_WIRE_SET_TARGETS_LENGTH, d[0],
                          h->fc.shutdown ? "SetTargets after shutdown" : "SetTargets");
            break;
        case 2:
            take_n(&in, d, RM_WIRE_MEASUREMENTS_LENGTH);
            deliver(h, rm_can_id(RM_WIRE_MEASUREMENTS_BASE, h->fc.node), d,
                    RM_WIRE_MEASUREMENTS_LENGTH, "Measurements (raw)");
            break;
        case 3: plant_answer(h, &in, 0); break;
        case 4: {
            const uint32_t id = take16(&in) & 0x7FFU;
            const uint8_t len = (uint8_t)(take(&in) % (RM_CAN_MAX_DLEN + 1U));
            take_n(&in, d, len);
            deliver(h, id, d, len, "raw frame");
            break;
        }
        case 5:
            if (trace) {
                fprintf(stderr, "t=%10u rm_can_shutdown()\n", h->now);
            }
            (void)rm_can_shutdown(&h->glue, &h->core, h->now);
            fc_note_shutdown(&h->fc);
            note_core(h);
            (void)drain(h, "shutdown");
            break;
        case 6: run_for(h, (uint32_t)take16(&in) * 1024U); break;
        case 8: {
            const int sign = take(&in) & 1U;
            take_n(&in, d, RM_WIRE_SECURED_COMMAND_LENGTH);
            deliver_secured(h, RM_WIRE_SECURED_COMMAND_BASE, d, RM_WIRE_SECURED_COMMAND_LENGTH, sign,
                            h->fc.shutdown ? "SecuredCommand after shutdown" : "SecuredCommand");
            break;
        }
        case 9: {
            const int sign = take(&in) & 1U;
            take_n(&in, d, RM_WIRE_SECURED_TARGETS_LENGTH);
            deliver_secured(h, RM_WIRE_SECURED_TARGETS_BASE, d, RM_WIRE_SECURED_TARGETS_LENGTH, sign,
                            h->fc.shutdown ? "SecuredTargets after shutdown" : "SecuredTargets");
            break;
        }
        default: h->auto_plant = !h->auto_plant; break;
        }
        if (h->auto_plant && h->npend > 0U) {
            plant_answer(h, NULL, 1);
        }
    }
    if (h->fc.shutdown) {
        finish_shutdown(h);
    }
    if (getenv("FUZZ_GLUE_VERBOSE") != NULL) { /* what one input did (reproducers, seeds) */
        fprintf(stderr, "fuzz_glue: %u drive, %u status, %u ack, %u error, %u heartbeat frames; shutdown %d\n",
                h->fc.drives, h->fc.statuses, h->fc.acks, h->fc.errors, h->fc.heartbeats, h->fc.shutdown);
    }
    return 0;
}
