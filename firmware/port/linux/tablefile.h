/* Everett table file for remnant-node: a blob written by `remnant table build -o PATH`
 * (the built-in default table is the core's rm_table_build_uniform). */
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

#endif
