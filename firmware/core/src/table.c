/* remnant core: table blob validation (zero-copy view) and CRC-32. */
#include <string.h>
#include "remnant/table.h"

#if defined(__BYTE_ORDER__) && (__BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__)
#error "the zero-copy table view needs a little-endian target"
#endif

uint32_t rm_crc32(uint32_t crc, const uint8_t *data, size_t len)
{
    uint32_t c = ~crc;
    for (size_t i = 0; i < len; i++) {
        c ^= data[i];
        for (unsigned b = 0; b < 8U; b++) {
            const uint32_t mask = (uint32_t)(-(int32_t)(c & 1U));
            c = (c >> 1) ^ (0xEDB88320U & mask);
        }
    }
    return ~c;
}

static uint16_t rd16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static uint32_t rd32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

int rm_table_from_blob(const uint8_t *blob, size_t len, rm_table_t *out)
{
    if (blob == NULL || out == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    if (len < RM_TABLE_HEADER_SIZE) {
        return -RM_ERR_BLOB_LENGTH;
    }
    if (memcmp(blob, RM_TABLE_MAGIC, 4) != 0) {
        return -RM_ERR_BLOB_MAGIC;
    }
    if (rd16(blob + 4) != RM_TABLE_VERSION) {
        return -RM_ERR_BLOB_VERSION;
    }
    if (rd16(blob + 6) != RM_TABLE_HEADER_SIZE || blob[10] != RM_EV_FRAC_BITS || blob[11] != RM_VOLT_FRAC_BITS ||
        blob[12] != RM_Y_FRAC_BITS || blob[13] != RM_GAIN_FRAC_BITS || blob[14] != RM_TABLE_LAYOUT_PACKED_LOWER) {
        return -RM_ERR_BLOB_FORMAT;
    }
    if (rd16(blob + 8) != RM_MODEL_LEVELS) {
        return -RM_ERR_BLOB_LEVELS;
    }
    const uint32_t payload = rd32(blob + 28);
    if (payload != RM_TABLE_PAYLOAD_BYTES || len != (size_t)RM_TABLE_HEADER_SIZE + payload) {
        return -RM_ERR_BLOB_LENGTH;
    }
    uint32_t crc = rm_crc32(0U, blob, 60U);
    crc = rm_crc32(crc, blob + RM_TABLE_HEADER_SIZE, payload);
    if (crc != rd32(blob + 60)) {
        return -RM_ERR_BLOB_CRC;
    }
    const int32_t a_max = (int32_t)rd32(blob + 16);
    if (a_max < RM_VOLT_ONE || a_max > RM_A_MAX_LIMIT) {
        return -RM_ERR_BLOB_A_MAX;
    }
    const int32_t gain = (int32_t)rd32(blob + 20);
    const int32_t offset = (int32_t)rd32(blob + 24);
    if (gain <= 0 || offset < RM_Y_WIRE_MIN || offset > RM_Y_WIRE_MAX) {
        return -RM_ERR_BLOB_FORMAT;
    }
    const uint8_t *pl = blob + RM_TABLE_HEADER_SIZE;
    if (((uintptr_t)pl & 3U) != 0U) {
        return -RM_ERR_BLOB_ALIGNMENT;
    }
    rm_table_t t;
    t.everett = (const int32_t *)(const void *)pl;
    t.a_max = a_max;
    t.gain = gain;
    t.offset = offset;
    t.levels = RM_MODEL_LEVELS;
    t.pos_mul = (((int64_t)(RM_MODEL_LEVELS - 1) << 40) + a_max) / (2 * (int64_t)a_max); /* < 2^55 */
    /* Monotone: F[i][i] == 0, all values >= 0 and every cell mass >= 0. */
    const unsigned n = RM_MODEL_LEVELS;
    for (unsigned i = 0; i < n; i++) {
        if (rm_table_at(&t, i, i) != 0) {
            return -RM_ERR_BLOB_MONOTONE;
        }
        for (unsigned j = 0; j < i; j++) {
            if (rm_table_at(&t, i, j) < 0) {
                return -RM_ERR_BLOB_MONOTONE;
            }
        }
    }
    for (unsigned p = 0; p + 1U < n; p++) {
        if (rm_table_at(&t, p + 1U, p) < 0) {
            return -RM_ERR_BLOB_MONOTONE;
        }
        for (unsigned q = 0; q < p; q++) {
            const int64_t mass = (int64_t)rm_table_at(&t, p + 1U, q) - rm_table_at(&t, p, q) -
                                 rm_table_at(&t, p + 1U, q + 1U) + rm_table_at(&t, p, q + 1U);
            if (mass < 0) {
                return -RM_ERR_BLOB_MONOTONE;
            }
        }
    }
    *out = t;
    return 0;
}

static void wr16(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)(v & 0xFFU);
    p[1] = (uint8_t)((v >> 8) & 0xFFU);
}

static void wr32(uint8_t *p, uint32_t v)
{
    wr16(p, v & 0xFFFFU);
    wr16(p + 2, v >> 16);
}

void rm_table_put_header(uint8_t *blob, int32_t a_max, int32_t gain, int32_t offset)
{
    if (blob == NULL) {
        return;
    }
    memset(blob, 0, RM_TABLE_HEADER_SIZE);
    memcpy(blob, RM_TABLE_MAGIC, 4);
    wr16(blob + 4, RM_TABLE_VERSION);
    wr16(blob + 6, RM_TABLE_HEADER_SIZE);
    wr16(blob + 8, RM_MODEL_LEVELS);
    blob[10] = RM_EV_FRAC_BITS;
    blob[11] = RM_VOLT_FRAC_BITS;
    blob[12] = RM_Y_FRAC_BITS;
    blob[13] = RM_GAIN_FRAC_BITS;
    blob[14] = RM_TABLE_LAYOUT_PACKED_LOWER;
    wr32(blob + 16, (uint32_t)a_max);
    wr32(blob + 20, (uint32_t)gain);
    wr32(blob + 24, (uint32_t)offset);
    wr32(blob + 28, (uint32_t)RM_TABLE_PAYLOAD_BYTES);
}

void rm_table_put_value(uint8_t *blob, unsigned i, unsigned j, int32_t f)
{
    if (blob != NULL) {
        wr32(blob + RM_TABLE_HEADER_SIZE + 4U * ((i * (i + 1U)) / 2U + j), (uint32_t)f);
    }
}

void rm_table_put_crc(uint8_t *blob, size_t len)
{
    if (blob == NULL || len < RM_TABLE_HEADER_SIZE) {
        return;
    }
    uint32_t crc = rm_crc32(0U, blob, 60U);
    crc = rm_crc32(crc, blob + RM_TABLE_HEADER_SIZE, len - RM_TABLE_HEADER_SIZE);
    wr32(blob + 60, crc);
}
