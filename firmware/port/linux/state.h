/* remnant-node --state FILE: what a restarted node restores (targets, laws, every writable
 * parameter, which channels were engaged, the command freshness counter), as text, written
 * atomically (temporary file, fsync, rename) whenever it changed.
 *
 * Format (one item per line, raw values in the parameters' wire formats, names the schema's):
 *   remnant-state 1 channels C
 *   freshness F
 *   node NAME RAW                      (every writable node parameter)
 *   ch I engaged E law L target T NAME RAW ...   (every writable channel parameter)
 * On start the node applies it through the same checks as SET_PARAM / SELECT_LAW / SetTargets
 * (a value beyond a limit is an error, exit 1), then verifies each engaged channel with a
 * measurement only (rm_core_restore: no pulse) and re-engages only those outside tol. */
#ifndef REMNANT_PORT_LINUX_STATE_H
#define REMNANT_PORT_LINUX_STATE_H

#include <stddef.h>
#include <stdint.h>

#include "node.h"

/* The node's state as text into buf (cap bytes); returns its length, or -1 if it does not fit. */
long rm_state_format(const rm_node_t *n, char *buf, size_t cap);

/* Applies a state text to a freshly initialized node. 0, or -1 with a one-line reason in msg. */
int rm_state_apply(rm_node_t *n, char *text, char *msg, size_t msg_size);

/* Loads path into the node: 0 (also when the file does not exist yet: *found = 0), or -1 with a
 * reason in msg. */
int rm_state_load(const char *path, rm_node_t *n, int *found, char *msg, size_t msg_size);

/* Writes the node's state to path if it changed since the last write (atomically). 1 written,
 * 0 unchanged, -1 on an error (reason in msg). */
int rm_state_save(const char *path, const rm_node_t *n, char *msg, size_t msg_size);

#endif
