/* remnant core: hard limits no frame can exceed.
 *
 * A node is built for an amplifier hardware; these bounds are that hardware's, fixed at compile
 * time (override with -D for another amplifier). rm_core_init refuses a configuration beyond
 * them and SET_PARAM answers -RM_ERR_HARD_LIMIT (nothing changes):
 *   RM_SLEW_LIMIT    largest ramp rate, V/ms (DriveSegments.Slew of every frame <= it)
 *   RM_N_AMP_LIMIT   most amplifiers a node may drive at once (and SET_PARAM n_amp never exceeds
 *                    the count the node was initialized with: its hardware's)
 *   RM_A_MAX_LIMIT   largest A_max of a table (fixed.h, the schema's a_max_limit_v); the node's
 *                    A_max is its table's and is read-only, every segment is clamped to it.
 * The schema's parameter ranges are the wire's; these can only be tighter. */
#ifndef REMNANT_LIMITS_H
#define REMNANT_LIMITS_H

#include "remnant/fixed.h"

#ifndef RM_SLEW_LIMIT
#define RM_SLEW_LIMIT 10000U /* V/ms (10 V/us) */
#endif
#ifndef RM_N_AMP_LIMIT
#define RM_N_AMP_LIMIT 1024U /* a node has at most RM_MAX_CHANNELS channels: one each */
#endif

#if RM_SLEW_LIMIT < 1 || RM_SLEW_LIMIT > 65535
#error "RM_SLEW_LIMIT must be in 1..65535 V/ms (DriveSegments.Slew is 16 bits)"
#endif
#if RM_N_AMP_LIMIT < 1 || RM_N_AMP_LIMIT > 1024
#error "RM_N_AMP_LIMIT must be in 1..1024"
#endif

#endif
