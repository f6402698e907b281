/* Invariant checker for the frames a node sends (see frame_check.h). */
#include "frame_check.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "remnant_wire.h"

void fc_fail(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs("FUZZ INVARIANT VIOLATED: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    abort(); /* libFuzzer saves the input as crash-<sha1> */
}

void fc_init(fc_state_t *s, uint8_t node, uint16_t channels, int32_t a_max)
{
    memset(s, 0, sizeof *s);
    s->node = node;
    s->channels = channels;
    s->a_max = a_max;
}

void fc_note_shutdown(fc_state_t *s)
{
    s->shutdown = 1;
}

void fc_note_stopped(fc_state_t *s, int stopped)
{
    if (s->shutdown && stopped) {
        s->stopped_seen = 1;
    }
}

void fc_note_slew(fc_state_t *s, uint16_t slew)
{
    s->slew_seen[slew >> 3] = (uint8_t)(s->slew_seen[slew >> 3] | (1U << (slew & 7U)));
}

static int slew_known(const fc_state_t *s, uint16_t slew)
{
    return (s->slew_seen[slew >> 3] >> (slew & 7U)) & 1U;
}

static void want_len(const rm_can_frame_t *f, unsigned len, const char *msg, const char *what)
{
    if (f->len != len) {
        fc_fail("%s: %s of %u bytes (want %u) [%s]", msg, msg, f->len, len, what);
    }
}

/* The checks every slotted message shares: Count in its range, each used slot's channel in
 * the node and its voltage (a fraction of A_max, raw) within +-A_max. */
static void want_count(unsigned count, unsigned min, unsigned max, const char *msg, const char *what)
{
    if (count < min || count > max) {
        fc_fail("%s Count %u [%s]", msg, count, what);
    }
}

static void want_slot(const fc_state_t *s, const char *msg, unsigned k, uint16_t channel,
                      const char *field, int32_t afrac, const char *what)
{
    if (channel >= s->channels) {
        fc_fail("%s slot %u: channel %u of a %u-channel node [%s]", msg, k, channel, s->channels, what);
    }
    if (afrac > RM_AFRAC_ONE || afrac < -RM_AFRAC_ONE) {
        fc_fail("%s slot %u channel %u: %s raw %d beyond +-A_max (2^19) [%s]", msg, k, channel, field,
                afrac, what);
    }
}

static void check_drive(fc_state_t *s, const rm_can_frame_t *f, const char *what,
                        void (*on_measured)(void *, uint8_t, uint16_t), void *ctx)
{
    rm_wire_drive_segments_t d;
    want_len(f, RM_WIRE_DRIVE_SEGMENTS_LENGTH, "DriveSegments", what);
    if (rm_wire_drive_segments_unpack(&d, f->data, f->len) != 0) {
        fc_fail("DriveSegments does not unpack [%s]", what);
    }
    want_count(d.count, RM_WIRE_DRIVE_SEGMENTS_COUNT_MIN, RM_WIRE_DRIVE_SEGMENTS_COUNT_MAX, "DriveSegments", what);
    if (d.slew < RM_WIRE_PARAM_SLEW_MIN || d.slew > RM_SLEW_LIMIT || !slew_known(s, d.slew)) {
        fc_fail("DriveSegments Slew %u V/ms: not a slew the core had [%s]", d.slew, what);
    }
    for (unsigned k = 0; k < RM_WIRE_DRIVE_SEGMENTS_SLOTS; k++) {
        const rm_wire_drive_segments_slot_t *sl = &d.slot[k];
        if (k >= d.count) {
            if (sl->channel != 0U || sl->measure != 0U || sl->voltage != 0) {
                fc_fail("DriveSegments slot %u after Count %u is not 0 [%s]", k, d.count, what);
            }
            continue;
        }
        want_slot(s, "DriveSegments", k, sl->channel, "voltage", sl->voltage, what);
        if (s->shutdown) {
            if (sl->voltage != 0 && s->stopped_seen) {
                fc_fail("channel %u driven to raw %d after rm_can_stopped() said 1 [%s]", sl->channel,
                        sl->voltage, what);
            }
            const int32_t last = s->v_sent[sl->channel], v = sl->voltage;
            const int towards_0 = v == 0 || (last > 0 && v > 0 && v <= last) || (last < 0 && v < 0 && v >= last);
            if (!towards_0) {
                fc_fail("channel %u driven to raw %d (last sent %d) after rm_can_shutdown(): not a ramp "
                        "towards 0 V [%s]",
                        sl->channel, v, last, what);
            }
        }
        s->v_sent[sl->channel] = sl->voltage;
        if (sl->measure && on_measured != NULL) {
            on_measured(ctx, d.seq, sl->channel);
        }
    }
    s->drives++;
}

static void check_status(fc_state_t *s, const rm_can_frame_t *f, const char *what)
{
    rm_wire_channel_status_t m;
    want_len(f, RM_WIRE_CHANNEL_STATUS_LENGTH, "ChannelStatus", what);
    if (rm_wire_channel_status_unpack(&m, f->data, f->len) != 0) {
        fc_fail("ChannelStatus does not unpack [%s]", what);
    }
    want_count(m.count, RM_WIRE_CHANNEL_STATUS_COUNT_MIN, RM_WIRE_CHANNEL_STATUS_COUNT_MAX, "ChannelStatus", what);
    for (unsigned k = 0; k < m.count; k++) {
        const rm_wire_channel_status_slot_t *sl = &m.slot[k];
        want_slot(s, "ChannelStatus", k, sl->channel, "amplitude", sl->amplitude, what);
        if (sl->state > RM_WIRE_CHANNEL_STATE_MAX || sl->stop_reason > RM_WIRE_STOP_REASON_MAX ||
            sl->law > RM_WIRE_LAW_MAX) {
            fc_fail("ChannelStatus channel %u: state %u / stop reason %u / law %u outside the enums [%s]",
                    sl->channel, sl->state, sl->stop_reason, sl->law, what);
        }
    }
    s->statuses++;
}

static void check_ack(fc_state_t *s, const rm_can_frame_t *f, const char *what)
{
    rm_wire_command_ack_t a;
    want_len(f, RM_WIRE_COMMAND_ACK_LENGTH, "CommandAck", what);
    if (rm_wire_command_ack_unpack(&a, f->data, f->len) != 0 || a.result > 0) {
        fc_fail("CommandAck with Result %d [%s]", a.result, what);
    }
    s->acks++;
    s->last_ack_seq = a.seq;
    s->last_ack_opcode = a.opcode;
    s->last_ack_result = a.result;
}

static void check_error(fc_state_t *s, const rm_can_frame_t *f, const char *what)
{
    rm_wire_node_error_t e;
    want_len(f, RM_WIRE_NODE_ERROR_LENGTH, "NodeError", what);
    if (rm_wire_node_error_unpack(&e, f->data, f->len) != 0 || e.code >= 0) {
        fc_fail("NodeError with Code %d [%s]", e.code, what);
    }
    s->errors++;
}

static void check_heartbeat(fc_state_t *s, const rm_can_frame_t *f, const char *what)
{
    rm_wire_heartbeat_t h;
    want_len(f, RM_WIRE_HEARTBEAT_LENGTH, "Heartbeat", what);
    if (rm_wire_heartbeat_unpack(&h, f->data, f->len) != 0) {
        fc_fail("Heartbeat does not unpack [%s]", what);
    }
    if (h.channels != s->channels || h.protocol_version != RM_WIRE_PROTOCOL_VERSION ||
        h.a_max != (uint32_t)s->a_max || h.state > RM_WIRE_NODE_STATE_MAX) {
        fc_fail("Heartbeat: channels %u, version %u, AMax %u, state %u [%s]", h.channels,
                h.protocol_version, h.a_max, h.state, what);
    }
    s->heartbeats++;
}

void fc_check(fc_state_t *s, const rm_can_frame_t *f, const char *what,
              void (*on_measured)(void *ctx, uint8_t seq, uint16_t channel), void *ctx)
{
    if (f->id > 0x7FFU || rm_can_node(f->id) != s->node || !f->fd || f->len > RM_CAN_MAX_DLEN) {
        fc_fail("frame id 0x%03x len %u fd %u from node %u [%s]", f->id, f->len, f->fd, s->node, what);
    }
    switch (rm_can_base(f->id)) {
    case RM_WIRE_DRIVE_SEGMENTS_BASE: check_drive(s, f, what, on_measured, ctx); break;
    case RM_WIRE_CHANNEL_STATUS_BASE: check_status(s, f, what); break;
    case RM_WIRE_COMMAND_ACK_BASE: check_ack(s, f, what); break;
    case RM_WIRE_NODE_ERROR_BASE: check_error(s, f, what); break;
    case RM_WIRE_HEARTBEAT_BASE: check_heartbeat(s, f, what); break;
    default: fc_fail("frame of unknown message, id 0x%03x [%s]", f->id, what);
    }
}
