/* Everett table for remnant-node (see tablefile.h). */
#define _GNU_SOURCE
#include "tablefile.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_BLOB_BYTES (64UL << 20)

const char *rm_core_strerror(int code)
{
    switch (code < 0 ? -code : code) {
    case RM_OK: return "no error";
    case RM_ERR_INVALID_ARGUMENT: return "invalid argument";
    case RM_ERR_DIV_ZERO: return "division by zero";
    case RM_ERR_TINY_DENOMINATOR: return "denominator below the noise floor";
    case RM_ERR_OVERFLOW: return "overflow";
    case RM_ERR_BLOB_MAGIC: return "not a table blob (bad magic)";
    case RM_ERR_BLOB_VERSION: return "unknown table blob version";
    case RM_ERR_BLOB_LEVELS: return "grid levels differ from the firmware's RM_MODEL_LEVELS";
    case RM_ERR_BLOB_LENGTH: return "bad blob length";
    case RM_ERR_BLOB_CRC: return "CRC-32 mismatch";
    case RM_ERR_BLOB_MONOTONE: return "Everett table not monotone";
    case RM_ERR_BLOB_A_MAX: return "A_max out of range";
    case RM_ERR_BLOB_FORMAT: return "Q formats or layout differ from the firmware's";
    case RM_ERR_BLOB_ALIGNMENT: return "payload not 4-byte aligned";
    case RM_ERR_BAD_CHANNEL: return "bad channel";
    case RM_ERR_BAD_OPCODE: return "bad opcode";
    case RM_ERR_BAD_LAW: return "bad law";
    case RM_ERR_BAD_PARAM: return "bad parameter";
    case RM_ERR_STATE: return "not valid in the current state";
    default: return "unknown error";
    }
}

static uint8_t *alloc_blob(size_t n)
{
    /* 4-byte alignment is required (zero-copy int32 view); malloc gives at least 16 */
    return (uint8_t *)malloc(n == 0 ? 1 : n);
}

int rm_tablefile_load(const char *path, rm_table_t *table, uint8_t **blob_out, char *msg,
                      size_t msg_size)
{
    FILE *f = fopen(path, "rb");
    uint8_t *blob = NULL;
    long size;
    int r;

    *blob_out = NULL;
    if (f == NULL) {
        int e = errno;
        snprintf(msg, msg_size, "cannot read table '%s': %s", path, strerror(e));
        return -e;
    }
    if (fseek(f, 0, SEEK_END) != 0 || (size = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) {
        int e = errno;
        fclose(f);
        snprintf(msg, msg_size, "cannot read table '%s': %s", path, strerror(e));
        return -e;
    }
    if ((unsigned long)size > MAX_BLOB_BYTES) {
        fclose(f);
        snprintf(msg, msg_size, "bad table '%s': %ld bytes is too large", path, size);
        return -RM_ERR_BLOB_LENGTH;
    }
    blob = alloc_blob((size_t)size);
    if (blob == NULL || fread(blob, 1, (size_t)size, f) != (size_t)size) {
        int e = blob == NULL ? ENOMEM : (ferror(f) ? EIO : EIO);
        fclose(f);
        free(blob);
        snprintf(msg, msg_size, "cannot read table '%s': %s", path, strerror(e));
        return -e;
    }
    fclose(f);
    r = rm_table_from_blob(blob, (size_t)size, table);
    if (r != 0) {
        free(blob);
        snprintf(msg, msg_size, "bad table '%s': %s (error %d; expected %u bytes for %u levels)",
                 path, rm_core_strerror(r), r, (unsigned)RM_TABLE_BLOB_BYTES,
                 (unsigned)RM_MODEL_LEVELS);
        return r;
    }
    *blob_out = blob;
    return 0;
}

int rm_tablefile_uniform(int32_t a_max_volts, rm_table_t *table, uint8_t **blob_out, char *msg,
                         size_t msg_size)
{
    const uint32_t n = RM_MODEL_LEVELS;
    const int64_t den = (int64_t)(n - 1U) * (int64_t)(n - 1U);
    uint8_t *blob = alloc_blob(RM_TABLE_BLOB_BYTES);
    int r;

    *blob_out = NULL;
    if (blob == NULL) {
        snprintf(msg, msg_size, "built-in table: %s", strerror(ENOMEM));
        return -ENOMEM;
    }
    memset(blob, 0, RM_TABLE_BLOB_BYTES);
    rm_table_put_header(blob, a_max_volts * RM_VOLT_ONE, RM_GAIN_ONE, 0);
    for (uint32_t i = 0; i < n; i++) {
        for (uint32_t j = 0; j <= i; j++) {
            const int64_t d = (int64_t)(i - j);
            const int64_t num = d * d * ((int64_t)1 << RM_EV_FRAC_BITS);
            rm_table_put_value(blob, i, j, (int32_t)((num + den / 2) / den));
        }
    }
    rm_table_put_crc(blob, RM_TABLE_BLOB_BYTES);
    r = rm_table_from_blob(blob, RM_TABLE_BLOB_BYTES, table);
    if (r != 0) {
        free(blob);
        snprintf(msg, msg_size, "built-in table rejected: %s (error %d)", rm_core_strerror(r), r);
        return r;
    }
    *blob_out = blob;
    return 0;
}
