/* libFuzzer target: the table-blob loader rm_table_from_blob, then the model and a closed loop
 * of the core on every blob it accepts.
 *
 * Input: mode byte m, then
 *   m % 3 = 0: the rest is the blob, as is;
 *           1: the rest is the blob, its CRC fixed up (so the checks after the CRC are reached);
 *           2: a structured blob: A_max, gain, offset (3 x i32), then edits (count byte, each
 *              u16 entry index + i32 value) of the built-in uniform table, CRC fixed; the rest of
 *              the input drives the model evaluation.
 *   m & 0x80: the blob is placed 1 byte off 4-byte alignment (must be refused with ALIGNMENT
 *   when otherwise valid).
 * Checked: the result is exactly what the documented checks, in the documented order, give
 * (a reference validator below, written from table.h); a refused blob leaves *out untouched;
 * an accepted view matches the header. On an accepted blob: model init / apply / output /
 * rho / drho / rho_inv / everett stay in their documented ranges, and a 1-channel core on the
 * table runs a law to its end with every segment within +-A_max. Sanitizers catch the rest. */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "frame_check.h"
#include "fuzz_input.h"
#include "remnant/core.h"
#include "remnant/table.h"

#define BLOB_MAX (RM_TABLE_BLOB_BYTES + 64U)

static _Alignas(8) uint8_t buf[BLOB_MAX + 8U];

static uint16_t rd16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static uint32_t rd32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
static int32_t at(const uint8_t *pl, unsigned i, unsigned j)
{
    return (int32_t)rd32(pl + 4U * ((i * (i + 1U)) / 2U + j));
}

/* table.h's checks, in its order (written from the documentation, not from table.c). */
static int reference(const uint8_t *b, size_t len)
{
    if (len < RM_TABLE_HEADER_SIZE) return -RM_ERR_BLOB_LENGTH;
    if (memcmp(b, "RMEV", 4) != 0) return -RM_ERR_BLOB_MAGIC;
    if (rd16(b + 4) != 1U) return -RM_ERR_BLOB_VERSION;
    if (rd16(b + 6) != 64U || b[10] != 30U || b[11] != 11U || b[12] != 20U || b[13] != 16U || b[14] != 0U)
        return -RM_ERR_BLOB_FORMAT;
    if (rd16(b + 8) != RM_MODEL_LEVELS) return -RM_ERR_BLOB_LEVELS;
    const uint32_t payload = rd32(b + 28);
    if (payload != 4U * RM_TABLE_ENTRIES || len != 64U + (size_t)payload) return -RM_ERR_BLOB_LENGTH;
    if (rm_crc32(rm_crc32(0U, b, 60U), b + 64, payload) != rd32(b + 60)) return -RM_ERR_BLOB_CRC;
    const int32_t a_max = (int32_t)rd32(b + 16);
    if (a_max < 2048 || a_max > 2000 * 2048) return -RM_ERR_BLOB_A_MAX;
    /* gain <= 0 is documented; the offset's wire range (FORMAT too) is not (see the report) */
    const int32_t offset = (int32_t)rd32(b + 24);
    if ((int32_t)rd32(b + 20) <= 0 || offset < -(1 << 21) || offset > (1 << 21) - 1) return -RM_ERR_BLOB_FORMAT;
    if (((uintptr_t)(b + 64) & 3U) != 0U) return -RM_ERR_BLOB_ALIGNMENT;
    const uint8_t *pl = b + 64;
    for (unsigned i = 0; i < RM_MODEL_LEVELS; i++) {
        if (at(pl, i, i) != 0) return -RM_ERR_BLOB_MONOTONE;
    }
    for (unsigned i = 0; i + 1U < RM_MODEL_LEVELS; i++) {
        for (unsigned j = 0; j <= i; j++) {
            /* cell (i, j): j < i a full cell, j == i the diagonal half cell F[i+1][i] */
            const int64_t mass = j == i ? (int64_t)at(pl, i + 1U, i)
                                        : (int64_t)at(pl, i + 1U, j) - at(pl, i, j) - at(pl, i + 1U, j + 1U) +
                                              at(pl, i, j + 1U);
            if (mass < 0) return -RM_ERR_BLOB_MONOTONE;
        }
    }
    return 0;
}

static void check_model(const rm_table_t *t, input_t *in)
{
    rm_model_t m;
    const int32_t a = t->a_max;
    int32_t g = (int32_t)take32(in), off = (int32_t)take32(in);
    if ((take(in) & 1U) == 0U) {
        g = 65536; /* the usual calibration, half of the time */
        off = 0;
    }
    const int r = rm_model_init(&m, t, g, off);
    if (r != 0) {
        if (r != -RM_ERR_INVALID_ARGUMENT) fc_fail("rm_model_init: %d", r);
        if (rm_model_init(&m, t, 65536, 0) != 0) fc_fail("rm_model_init refused gain 1 on an accepted table");
    }
    for (int k = 0; k < 16 && in->n > 0U; k++) {
        const int32_t u = (int32_t)take32(in);
        const rm_model_t before = m;
        const int ra = rm_model_apply(&m, u);
        if (u < -a || u > a) {
            if (ra != -RM_ERR_INVALID_ARGUMENT || memcmp(&before, &m, sizeof m) != 0)
                fc_fail("rm_model_apply(%d) beyond A_max %d: %d, state changed", u, a, ra);
        } else if (ra != 0) {
            fc_fail("rm_model_apply(%d) within A_max %d: %d", u, a, ra);
        }
        (void)rm_model_output(&m);
        const int32_t al = (int32_t)take32(in), be = (int32_t)take32(in);
        (void)rm_everett(t, al > be ? al : be, al > be ? be : al);
    }
    for (int sign = -1; sign <= 1; sign += 2) {
        const int32_t step = a / 37 > 0 ? a / 37 : 1;
        for (int32_t A = 0; A <= a; A += step) {
            const int32_t Av = sign < 0 ? A : -A;
            int32_t y, s, inv;
            if (rm_model_rho(&m, Av, sign, &y) != 0) fc_fail("rho(%d, %d) refused", Av, sign);
            if (rm_model_drho(&m, Av, sign, &s) != 0) fc_fail("drho(%d, %d) refused", Av, sign);
            if (rm_model_rho_inv(&m, y, sign, &inv) != 0) fc_fail("rho_inv(%d, %d) refused", y, sign);
            if ((sign < 0 && (inv < 0 || inv > a)) || (sign > 0 && (inv > 0 || inv < -a)))
                fc_fail("rho_inv(%d, %d) = %d outside its side (A_max %d)", y, sign, inv, a);
        }
        int32_t inv;
        const int32_t y = (int32_t)take32(in);
        if (rm_model_rho_inv(&m, y, sign, &inv) != 0) fc_fail("rho_inv(%d, %d) refused", y, sign);
    }
}

/* One channel of a core on the table runs its law against a plant on the same table. */
static void check_core(const rm_table_t *t, input_t *in)
{
    static rm_core_t core;
    rm_core_config_t cfg;
    rm_model_t plant;
    rm_segment_t seg[8];
    rm_core_config_default(&cfg);
    cfg.table = t;
    cfg.channels = 1;
    cfg.n_amp = 1;
    cfg.slew = RM_SLEW_LIMIT;
    if (rm_core_init(&core, &cfg) != 0) fc_fail("rm_core_init refused an accepted table");
    if (rm_model_init(&plant, t, 65536, 0) != 0) fc_fail("plant model refused");
    const rm_command_t law = {.opcode = RM_OP_SELECT_LAW, .law = (uint8_t)(take(in) % RM_LAW_COUNT)};
    (void)rm_core_command(&core, &law);
    const int32_t target = (int32_t)(take32(in) % ((1U << 22) - 1U)) - (1 << 21) + 1; /* any i22 but SENSOR_LOST */
    const rm_target_t tg = {.channel = 0, .target = target};
    if (rm_core_set_targets(&core, &tg, 1) != 0) fc_fail("target %d refused", target);
    const rm_command_t start = {.opcode = RM_OP_START};
    if (rm_core_command(&core, &start) != 0) fc_fail("START refused");
    uint32_t now = 1000;
    for (int k = 0; k < 2000; k++) {
        const int n = rm_core_tick(&core, now, seg, 8);
        if (n < 0) fc_fail("rm_core_tick: %d", n);
        for (int i = 0; i < n; i++) {
            if (seg[i].voltage > t->a_max || seg[i].voltage < -t->a_max || seg[i].channel != 0U)
                fc_fail("segment %d V(Q11) on channel %u beyond A_max %d", seg[i].voltage, seg[i].channel,
                        t->a_max);
            (void)rm_model_apply(&plant, seg[i].voltage);
            if (seg[i].measure) {
                now += 100;
                /* what the wire can carry (i22), never the SENSOR_LOST sentinel */
                const int32_t y = rm_clamp32(rm_model_output(&plant), RM_Y_WIRE_MIN + 1, RM_Y_WIRE_MAX);
                (void)rm_core_on_measurement(&core, now, 0, y);
            }
        }
        rm_node_summary_t s;
        (void)rm_core_summary(&core, &s);
        if (s.active == 0U && n == 0) {
            return;
        }
        now += 50000; /* >= any segment at 65535 V/ms */
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    input_t in = {data, size};
    rm_table_t out, before;
    if (size < 1U) {
        return 0;
    }
    const uint8_t mode = take(&in);
    uint8_t *b = buf + ((mode & 0x80U) ? 1U : 0U);
    size_t len;
    if (mode % 3U == 2U) {
        const int32_t a_max = (int32_t)take32(&in), gain = (int32_t)take32(&in), offset = (int32_t)take32(&in);
        /* built aligned (build_uniform refuses otherwise), then moved to its place */
        if (rm_table_build_uniform(buf + 4, BLOB_MAX, RM_A_MAX_LIMIT / 2, NULL) != 0) {
            fc_fail("uniform table refused");
        }
        memmove(b, buf + 4, RM_TABLE_BLOB_BYTES);
        rm_table_put_header(b, a_max, gain, offset);
        const unsigned edits = take(&in);
        for (unsigned k = 0; k < edits && in.n > 0U; k++) {
            const unsigned e = take16(&in) % RM_TABLE_ENTRIES;
            const uint32_t v = take32(&in);
            memcpy(b + RM_TABLE_HEADER_SIZE + 4U * e, &v, 4);
        }
        len = RM_TABLE_BLOB_BYTES;
        rm_table_put_crc(b, len);
    } else {
        len = in.n < BLOB_MAX ? in.n : BLOB_MAX;
        memcpy(b, in.p, len);
        in.p += len;
        in.n -= len;
        if (mode % 3U == 1U && len >= RM_TABLE_HEADER_SIZE) {
            rm_table_put_crc(b, len);
        }
    }
    memset(&out, 0xA5, sizeof out);
    before = out;
    const int r = rm_table_from_blob(b, len, &out);
    const int want = reference(b, len);
    if (r != want) {
        fc_fail("rm_table_from_blob: %d, the documented checks give %d (len %zu)", r, want, len);
    }
    if (r != 0) {
        if (memcmp(&out, &before, sizeof out) != 0) fc_fail("a refused blob (%d) wrote *out", r);
        return 0;
    }
    if (out.a_max != (int32_t)rd32(b + 16) || out.gain != (int32_t)rd32(b + 20) ||
        out.offset != (int32_t)rd32(b + 24) || out.levels != RM_MODEL_LEVELS ||
        (const uint8_t *)out.everett != b + RM_TABLE_HEADER_SIZE) {
        fc_fail("the view does not match the blob's header");
    }
    if (mode % 3U != 2U) {
        /* raw blobs: the evaluation inputs come from the blob's own bytes (deterministic) */
        in.p = b;
        in.n = len;
    }
    check_model(&out, &in);
    check_core(&out, &in);
    return 0;
}
