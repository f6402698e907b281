/* Everett table file for remnant-node (see tablefile.h). */
#define _GNU_SOURCE
#include "tablefile.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_BLOB_BYTES (64UL << 20)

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
