/* remnant core: the built-in default table (table.h, rm_table_build_uniform): a uniform
 * Preisach density, for a node started without a table blob. */
#include <string.h>
#include "remnant/table.h"

int rm_table_build_uniform(uint8_t *blob, size_t size, int32_t a_max, rm_table_t *out)
{
    if (blob == NULL || size < RM_TABLE_BLOB_BYTES) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    if (a_max < RM_VOLT_ONE || a_max > RM_A_MAX_LIMIT) {
        return -RM_ERR_BLOB_A_MAX;
    }
    const uint32_t n = RM_MODEL_LEVELS;
    const int64_t den = (int64_t)(n - 1U) * (int64_t)(n - 1U);
    memset(blob, 0, RM_TABLE_BLOB_BYTES);
    rm_table_put_header(blob, a_max, RM_GAIN_ONE, 0);
    for (uint32_t i = 0; i < n; i++) {
        for (uint32_t j = 0; j <= i; j++) {
            const int64_t d = (int64_t)(i - j);
            const int64_t num = d * d * ((int64_t)1 << RM_EV_FRAC_BITS); /* F[i][j] = ((i - j) / (n - 1))^2 */
            rm_table_put_value(blob, i, j, (int32_t)((num + den / 2) / den));
        }
    }
    rm_table_put_crc(blob, RM_TABLE_BLOB_BYTES);
    rm_table_t t;
    const int rc = rm_table_from_blob(blob, RM_TABLE_BLOB_BYTES, &t); /* alignment, and our own check */
    if (rc < 0) {
        return rc;
    }
    if (out != NULL) {
        *out = t;
    }
    return 0;
}
