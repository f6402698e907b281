/* remnant core: Everett tables and their binary blob format.
 *
 * The grid: RM_MODEL_LEVELS nodes t_k = -A_max + k * 2 A_max / (n - 1), k = 0..n-1, n =
 * RM_MODEL_LEVELS. The table holds the Everett function at the nodes,
 *   F[i][j] = E(t_i, t_j) = mass of the Preisach weights in {t_j <= beta <= alpha <= t_i}, j <= i,
 * normalized so the total mass F[n-1][0] is about 1.0 (Q1.30); the physical output is
 * table gain * normalized output + table offset. F[i][i] = 0.
 * The model (model.h) treats the weight as a piecewise-constant density on the grid cells
 * (cell mass = the mixed difference of F); every cell mass must be >= 0 ("monotone" table).
 *
 * Blob layout (all little endian), produced by host_tools/remnant/table_blob.py:
 *   off size field
 *     0  4   magic "RMEV"
 *     4  2   version (RM_TABLE_VERSION = 1)
 *     6  2   header size in bytes (RM_TABLE_HEADER_SIZE = 64)
 *     8  2   levels n (must equal RM_MODEL_LEVELS)
 *    10  1   Everett fractional bits (30)
 *    11  1   voltage fractional bits (11)
 *    12  1   remnant fractional bits (20)
 *    13  1   gain fractional bits (16)
 *    14  1   layout (0 = packed lower triangle, row i holds F[i][0..i], row-major)
 *    15  1   reserved (0)
 *    16  4   A_max, int32 Q20.11, in [1 V, RM_A_MAX_LIMIT] (2000 V)
 *    20  4   gain, int32 Q16.16 (> 0)
 *    24  4   offset, int32 Q11.20
 *    28  4   payload length in bytes = 4 * n (n + 1) / 2
 *    32 24   reserved (0)
 *    56  4   flags (0)
 *    60  4   CRC-32 (IEEE 802.3, as zlib.crc32) over bytes 0..59 and the payload
 *    64  ..  payload: int32 Q1.30 values F[i][j], offset 4 * (i (i + 1) / 2 + j)
 */
#ifndef REMNANT_TABLE_H
#define REMNANT_TABLE_H

#include <stddef.h>
#include <stdint.h>
#include "remnant/fixed.h"

#ifdef __cplusplus
extern "C" {
#endif

#ifndef RM_MODEL_LEVELS
#define RM_MODEL_LEVELS 64
#endif
#if RM_MODEL_LEVELS < 2 || RM_MODEL_LEVELS > 1024
#error "RM_MODEL_LEVELS must be in 2..1024"
#endif

#define RM_TABLE_MAGIC "RMEV"
#define RM_TABLE_VERSION 1U
#define RM_TABLE_HEADER_SIZE 64U
#define RM_TABLE_LAYOUT_PACKED_LOWER 0U
#define RM_TABLE_ENTRIES ((size_t)RM_MODEL_LEVELS * (RM_MODEL_LEVELS + 1) / 2)
#define RM_TABLE_PAYLOAD_BYTES (4U * RM_TABLE_ENTRIES)
#define RM_TABLE_BLOB_BYTES (RM_TABLE_HEADER_SIZE + RM_TABLE_PAYLOAD_BYTES)

/* A validated, read-only view of an Everett table. `everett` points INTO the blob (zero copy,
 * so the blob may live in flash); the blob must outlive the view. The struct itself is small
 * (can be const, in flash, or in the caller's RAM). */
typedef struct rm_table {
    const int32_t *everett; /* packed lower triangle, RM_TABLE_ENTRIES values, Q1.30 */
    int32_t a_max;          /* Q20.11 */
    int32_t gain;           /* Q16.16 */
    int32_t offset;         /* Q11.20 */
    int64_t pos_mul;        /* grid cells per volt-LSB, Q.40: (n-1) * 2^40 / (2 A_max) (derived; Q.32
                             * lost 1e-5 of the position at 1500 V) */
    uint16_t levels;        /* RM_MODEL_LEVELS */
} rm_table_t;

/* Validate a blob and fill *out with a zero-copy view of it. Checks, in this order: arguments
 * (-RM_ERR_INVALID_ARGUMENT), length >= header (-RM_ERR_BLOB_LENGTH), magic (-RM_ERR_BLOB_MAGIC),
 * version (-RM_ERR_BLOB_VERSION), header size/formats/layout (-RM_ERR_BLOB_FORMAT), levels
 * (-RM_ERR_BLOB_LEVELS), payload length field and total length == header + payload
 * (-RM_ERR_BLOB_LENGTH), CRC (-RM_ERR_BLOB_CRC), A_max (-RM_ERR_BLOB_A_MAX), gain <= 0
 * (-RM_ERR_BLOB_FORMAT), payload alignment (-RM_ERR_BLOB_ALIGNMENT: the payload must be
 * 4-byte aligned, i.e. the blob itself), Everett monotonicity: F[i][i] == 0 and every cell
 * mass >= 0 (-RM_ERR_BLOB_MONOTONE). *out is written only on success. Little-endian targets. */
int rm_table_from_blob(const uint8_t *blob, size_t len, rm_table_t *out);

/* CRC-32 (IEEE, reflected, init and final xor 0xFFFFFFFF); `crc` = 0 to start, or a previous
 * result to continue. */
uint32_t rm_crc32(uint32_t crc, const uint8_t *data, size_t len);

/* Blob writing (the node's built-in table, tests; the host tool writes the same bytes):
 * rm_table_put_header() writes the 64-byte header of an RM_MODEL_LEVELS packed-lower-triangle
 * table (A_max Q20.11, gain Q16.16, offset Q11.20, payload length RM_TABLE_PAYLOAD_BYTES, every
 * reserved byte and the CRC 0); rm_table_put_value() stores payload value F[i][j];
 * rm_table_put_crc() fills in the CRC once header and payload (len bytes in all) are written. */
void rm_table_put_header(uint8_t *blob, int32_t a_max, int32_t gain, int32_t offset);
void rm_table_put_value(uint8_t *blob, unsigned i, unsigned j, int32_t f);
void rm_table_put_crc(uint8_t *blob, size_t len);

/* The built-in default table: a uniform Preisach density on the RM_MODEL_LEVELS grid
 * (F[i][j] = ((i - j) / (n - 1))^2, rounded), A_max Q20.11 in [1 V, RM_A_MAX_LIMIT], gain 1,
 * offset 0. Writes the RM_TABLE_BLOB_BYTES blob into blob (4-byte aligned, size >=
 * RM_TABLE_BLOB_BYTES; it may then be copied to flash) and, if out != NULL, a view of it
 * (rm_table_from_blob). 0, -RM_ERR_INVALID_ARGUMENT (NULL blob, size too small),
 * -RM_ERR_BLOB_A_MAX, -RM_ERR_BLOB_ALIGNMENT. */
int rm_table_build_uniform(uint8_t *blob, size_t size, int32_t a_max, rm_table_t *out);

/* F[i][j] (j <= i < levels), Q1.30. No range check (internal hot path). */
static inline int32_t rm_table_at(const rm_table_t *t, unsigned i, unsigned j)
{
    return t->everett[(i * (i + 1U)) / 2U + j];
}

#ifdef __cplusplus
}
#endif
#endif
