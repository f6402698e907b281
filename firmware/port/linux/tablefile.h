/* Everett table for remnant-node: a blob file (remnant table build -o PATH) or the built-in
 * uniform table. */
#ifndef REMNANT_PORT_LINUX_TABLEFILE_H
#define REMNANT_PORT_LINUX_TABLEFILE_H

#include <stddef.h>
#include <stdint.h>

#include "remnant/table.h"

#define RM_DEFAULT_A_MAX_V 400 /* built-in table: the plant simulator's default A_max */

/* Reads and validates the blob at path; *blob_out is the (heap) buffer the view points into
 * and must outlive the table. Returns 0, or a negated error (core RM_ERR_* or -errno) with a
 * message written to msg. */
int rm_tablefile_load(const char *path, rm_table_t *table, uint8_t **blob_out, char *msg,
                      size_t msg_size);

/* The built-in table: uniform Preisach density on the RM_MODEL_LEVELS grid, A_max in volts,
 * gain 1, offset 0 (Everett F[i][j] = ((i - j) / (n - 1))^2). Same ownership as above. */
int rm_tablefile_uniform(int32_t a_max_volts, rm_table_t *table, uint8_t **blob_out, char *msg,
                         size_t msg_size);

/* Human-readable text of a core error code (negated or not). */
const char *rm_core_strerror(int code);

#endif
