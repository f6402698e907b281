/* Invariant checker for every frame a node sends (rm_can_poll_tx), used by the fuzz harnesses.
 *
 * What no input may ever make the node send (each is a finding: the harness aborts):
 *  - a frame not of this node, of an unknown message, of the wrong length, or not FD;
 *  - DriveSegments: Count outside 1..15, a channel outside the node's channels, |Voltage raw|
 *    > 2^19 (beyond +-A_max), Slew outside 1..65535 or not a slew the core has had (a frame
 *    may carry segments ticked before a SET_PARAM slew), a used slot after Count (unused
 *    slots are 0);
 *  - ChannelStatus: Count outside 1..7, a channel outside the node, |Amplitude raw| > 2^19,
 *    State / StopReason / Law beyond their enums, Iteration > 255 (by type);
 *  - CommandAck: Result > 0; NodeError: Code >= 0;
 *  - Heartbeat: another Channels, ProtocolVersion or AMax than the node's;
 *  - after rm_can_shutdown(): any segment that is not a ramp towards 0 V, i.e. other than 0 V
 *    or a voltage of the same sign and no larger than the channel's last one sent (segments the
 *    glue had buffered before the shutdown included: sending one of those is driving after
 *    shutdown too), and any non-zero segment once rm_can_stopped() said 1. */
#ifndef REMNANT_FUZZ_FRAME_CHECK_H
#define REMNANT_FUZZ_FRAME_CHECK_H

#include <stdint.h>

#include "remnant/can/glue.h"

typedef struct fc_state {
    uint8_t node;
    uint16_t channels;
    int32_t a_max;           /* Q20.11 */
    int shutdown;            /* rm_can_shutdown() was called */
    int stopped_seen;        /* rm_can_stopped() returned 1 after the shutdown */
    int32_t v_sent[RM_MAX_CHANNELS]; /* last Voltage raw (fraction of A_max) sent per channel */
    uint8_t slew_seen[65536 / 8];    /* slews the core has had (fc_note_slew) */
    /* what the last frame was, for the harness */
    uint32_t acks, errors, drives, statuses, heartbeats;
    uint8_t last_ack_seq, last_ack_opcode;
    int16_t last_ack_result;
} fc_state_t;

void fc_init(fc_state_t *s, uint8_t node, uint16_t channels, int32_t a_max);
void fc_note_shutdown(fc_state_t *s);
/* The core's slew now (rm_core_slew): frames may carry it from now on. */
void fc_note_slew(fc_state_t *s, uint16_t slew);
/* Tell the checker what rm_can_stopped() returned now. */
void fc_note_stopped(fc_state_t *s, int stopped);

/* Checks one frame sent by the node; on a violation prints it (with
 * `what`, the harness's context) and aborts. Calls on_measured(ctx, seq, channel) for every
 * Measure = 1 segment (the harness's plant). */
void fc_check(fc_state_t *s, const rm_can_frame_t *f, const char *what,
              void (*on_measured)(void *ctx, uint8_t seq, uint16_t channel), void *ctx);

/* Report a violation found by the harness itself and abort. */
void fc_fail(const char *fmt, ...) __attribute__((format(printf, 1, 2), noreturn));

#endif
