/* remnant CAN glue: frames to send (acks, heartbeat, drive segments, channel status). */
#include <string.h>

#include "glue_internal.h"

_Static_assert((int)RM_CAN_NODE_IDLE == (int)RM_WIRE_NODE_STATE_IDLE &&
               (int)RM_CAN_NODE_RUNNING == (int)RM_WIRE_NODE_STATE_RUNNING &&
               (int)RM_CAN_NODE_ABORTING == (int)RM_WIRE_NODE_STATE_ABORTING &&
               (int)RM_CAN_NODE_FAULT == (int)RM_WIRE_NODE_STATE_FAULT,
               "node states are the schema's");
/* the core's enums fit their ChannelStatus fields (nothing is masked off) */
_Static_assert(RM_STATE_FAULT <= RM_WIRE_CHANNEL_STATUS_STATE_MAX, "channel state fits");
_Static_assert(RM_STOP_STOPPED <= RM_WIRE_CHANNEL_STATUS_STOP_REASON_MAX, "stop reason fits");
_Static_assert(RM_LAW_COUNT - 1 <= RM_WIRE_CHANNEL_STATUS_LAW_MAX &&
               RM_WIRE_LAW_MAX <= RM_WIRE_CHANNEL_STATUS_LAW_MAX, "every law fits ChannelStatus.Law");
_Static_assert(RM_WIRE_DRIVE_SEGMENTS_LENGTH <= RM_CAN_MAX_DLEN &&
               RM_WIRE_CHANNEL_STATUS_LENGTH <= RM_CAN_MAX_DLEN &&
               RM_WIRE_HEARTBEAT_LENGTH <= RM_CAN_MAX_DLEN, "frames fit CAN FD");
_Static_assert(RM_WIRE_DRIVE_SEGMENTS_SLOTS <= 255U && RM_WIRE_CHANNEL_STATUS_SLOTS <= 255U, "uint8 counts");

#define SEGS_PER_FRAME ((uint8_t)RM_WIRE_DRIVE_SEGMENTS_SLOTS)
#define STATUS_PER_FRAME ((uint8_t)RM_WIRE_CHANNEL_STATUS_SLOTS)

static uint16_t sat16(uint32_t v) { return v > 0xFFFFU ? (uint16_t)0xFFFFU : (uint16_t)v; }

/* The node's A_max (Q20.11): the scale of every drive voltage on the wire. */
static int32_t node_a_max(const rm_core_t *core) { return core->a_max; }

/* Voltages go on the wire as rm_afrac_from_volt, which saturates to +-A_max: the fields' ranges. */
_Static_assert(RM_WIRE_DRIVE_SEGMENTS_VOLTAGE_MIN == -RM_AFRAC_ONE &&
               RM_WIRE_DRIVE_SEGMENTS_VOLTAGE_MAX == RM_AFRAC_ONE &&
               RM_WIRE_CHANNEL_STATUS_AMPLITUDE_MIN == -RM_AFRAC_ONE &&
               RM_WIRE_CHANNEL_STATUS_AMPLITUDE_MAX == RM_AFRAC_ONE, "A_max fractions fill the fields");

/* Packs a built message into out; a value the wire cannot carry (a bug) is reported instead
 * of being sent truncated. */
static int finish(rm_can_glue_t *g, rm_can_frame_t *out, int len)
{
    if (len <= 0) {
        (void)rm_can_q_error(g, -RM_ERR_OVERFLOW, RM_WIRE_CHANNEL_NONE, out->id);
        return 0;
    }
    out->len = (uint8_t)len;
    return 1;
}

static int build_heartbeat(rm_can_glue_t *g, const rm_core_t *core, rm_can_frame_t *out)
{
    rm_node_summary_t s;
    memset(&s, 0, sizeof s);
    (void)rm_core_summary(core, &s);
    uint8_t state = RM_CAN_NODE_IDLE;
    if (g->shutting_down) {
        state = RM_CAN_NODE_ABORTING;
    } else if (rm_can_duplicate(g)) {
        state = RM_CAN_NODE_FAULT;
    } else if (s.active > 0U) {
        state = RM_CAN_NODE_RUNNING;
    } else if (s.faulted > 0U) {
        state = RM_CAN_NODE_FAULT;
    }
    const rm_wire_heartbeat_t h = {.state = state,
                                   .protocol_version = (uint8_t)RM_WIRE_PROTOCOL_VERSION,
                                   .channels = g->channels,
                                   .uptime_ms = (uint32_t)(g->uptime_us / 1000U),
                                   .holding = s.holding,
                                   .active = s.active,
                                   .faulted = s.faulted,
                                   .frames_dropped = sat16(g->count.dropped),
                                   .a_max = (uint32_t)node_a_max(core)};
    rm_can_frame_init(out, RM_WIRE_HEARTBEAT_BASE, g->node);
    return finish(g, out, rm_wire_heartbeat_pack(out->data, sizeof out->data, &h));
}

/* After the shutdown's ABORT, if the core has nothing more to send but a channel's last
 * segment was not 0 V, send the ramp to 0 V ourselves (defence in depth). */
static uint8_t safety_ramps(rm_can_glue_t *g, const rm_core_t *core)
{
    uint8_t n = 0;
    for (uint16_t c = 0; c < g->channels && n < SEGS_PER_FRAME; c++) {
        if (g->v_last[c] != 0) {
            g->seg[n].channel = c;
            g->seg[n].voltage = 0;
            g->seg[n].measure = 0U;
            g->seg[n].slew = rm_core_slew(core);
            n++;
        }
    }
    return n;
}

/* New faults of the core since the last report: one NodeError (see glue.h). */
static void report_faults(rm_can_glue_t *g, const rm_core_t *core)
{
    const rm_fault_log_t *f = rm_core_faults(core);
    if (f->count == g->faults_seen || g->q_len >= RM_CAN_TXQ_LEN) {
        return;
    }
    const uint32_t n = f->count - g->faults_seen;
    const int stopped = f->stops != g->stops_seen;
    const int code = stopped ? -RM_ERR_MEASUREMENTS_STOPPED : f->last_cause;
    (void)rm_can_q_error(g, code, n == 1U && !stopped ? f->last_channel : RM_WIRE_CHANNEL_NONE, n);
    g->faults_seen = f->count;
    g->stops_seen = f->stops;
}

/* Take what the core has due (at most the room left in the buffer: back-pressure), once fewer
 * than a frame's segments are left: a tick per frame sent, not one per poll. */
static void refill(rm_can_glue_t *g, rm_core_t *core, uint32_t now)
{
    const uint16_t len = g->seg_len;
    if (len >= SEGS_PER_FRAME || len >= RM_CAN_SEG_BUF) {
        return;
    }
    int r = rm_core_tick(core, now, &g->seg[len], (size_t)(RM_CAN_SEG_BUF - len));
    if (r < 0) {
        (void)rm_can_q_error(g, r, RM_WIRE_CHANNEL_NONE, 0U);
        r = 0;
    }
    if (r > (int)(RM_CAN_SEG_BUF - len)) {
        r = (int)(RM_CAN_SEG_BUF - len);
    }

    g->seg_len = (uint16_t)(len + (uint16_t)r);
    g->core_idle = r == 0 ? 1U : 0U;
    if (g->seg_len == 0U && g->shutting_down) {
        g->seg_len = safety_ramps(g, core);
    }
}

/* 1 while a wait started at the first call (h->on set) is shorter than limit_us. */
static int still_waiting(rm_can_hold_t *h, uint32_t now, uint32_t limit_us)
{
    if (!h->on) {
        h->on = 1U;
        h->since = now;
    }
    return (uint32_t)(now - h->since) < limit_us;
}

static uint16_t active_channels(const rm_core_t *core)
{
    rm_node_summary_t s;
    return rm_core_summary(core, &s) == 0 ? s.active : 0U;
}

/* 1: hold back a partial frame of `total` segments (the core had nothing more) for the
 * segments of a later tick, which fill it: at most RM_CAN_DRIVE_HOLD_US from when the glue first
 * held it, only while more channels are active than it holds segments and a channel in the
 * middle of its drive has its next segment due within the wait (else nothing comes in time: a
 * lone channel, slow ramps, the ramps of an abort), never at shutdown. */
static int drive_hold(rm_can_glue_t *g, const rm_core_t *core, uint32_t now, uint16_t total)
{
    if (total == 0U || total >= SEGS_PER_FRAME || g->shutting_down) {
        return 0;
    }
    if (!still_waiting(&g->hold_drive, now, RM_CAN_DRIVE_HOLD_US)) {
        return 0;
    }
    const uint32_t left = RM_CAN_DRIVE_HOLD_US - (uint32_t)(now - g->hold_drive.since);
    return active_channels(core) > total && rm_core_next_due(core, now) < left;
}

/* Picks the segments of the next frame from seg[0 .. seg_len) into pick[] (buffer indices, in
 * slot order); returns how many, 0 = hold everything for now.
 * Every segment shares the slew of seg[0] (a segment with another slew ends the scan). A
 * Measure = 1 segment is "free" when no earlier segment of its channel is still in the buffer
 * (else it stays behind that one, in buffer order, like the other segments); a segment after
 * a measured one of its channel (an abort's ramp) waits for a later frame.
 *  - 15 free measured segments: a frame of them (a full Measurements answer);
 *  - fewer, waiting less than RM_CAN_DRIVE_HOLD_US, and 15 others: a frame of others (the
 *    measured ones wait for more of their kind);
 *  - else the free measured segments first, then the others in order, up to 15, unless that
 *    is a partial frame that may wait (drive_hold). */
static uint8_t pick_frame(rm_can_glue_t *g, const rm_core_t *core, uint32_t now, uint16_t *pick)
{
    uint16_t meas[SEGS_PER_FRAME], oth[SEGS_PER_FRAME];
    uint32_t seen[(RM_MAX_CHANNELS + 31) / 32], mseen[(RM_MAX_CHANNELS + 31) / 32];
    uint16_t nm = 0, no = 0;
    const uint16_t slew = g->seg[0].slew;

    const size_t words = ((size_t)g->channels + 31U) / 32U; /* only the node's channels */
    memset(seen, 0, words * sizeof seen[0]);
    memset(mseen, 0, words * sizeof mseen[0]);
    for (uint16_t k = 0; k < g->seg_len; k++) {
        const rm_segment_t *s = &g->seg[k];
        if (s->slew != slew) {
            break; /* one slew per frame: the rest goes in later frames */
        }
        const uint16_t c = s->channel < g->channels ? s->channel : 0U;
        const uint32_t bit = (uint32_t)1U << (c & 31U);
        const int free_meas = s->measure != 0U && (seen[c >> 5] & bit) == 0U;
        if (s->measure == 0U && (mseen[c >> 5] & bit) != 0U) {
            seen[c >> 5] |= bit;
            continue; /* after a measured segment of its channel (abort ramp): next frame */
        }
        seen[c >> 5] |= bit;
        if (s->measure != 0U) {
            mseen[c >> 5] |= bit;
        }
        if (free_meas) {
            if (nm < SEGS_PER_FRAME) {
                meas[nm++] = k;
            }
        } else if (no < SEGS_PER_FRAME) {
            oth[no++] = k;
        } else if (nm == SEGS_PER_FRAME) {
            break; /* both lists full */
        }
    }
    if (nm == SEGS_PER_FRAME) {
        memcpy(pick, meas, sizeof meas);
        g->hold_meas.on = 0;
        return (uint8_t)nm;
    }
    if (nm > 0U && no == SEGS_PER_FRAME && !g->shutting_down &&
        still_waiting(&g->hold_meas, now, RM_CAN_DRIVE_HOLD_US)) {
        memcpy(pick, oth, sizeof oth);
        return (uint8_t)no;
    }
    if (drive_hold(g, core, now, (uint16_t)(nm + no))) {
        return 0;
    }
    uint8_t n = 0;
    for (uint16_t k = 0; k < nm; k++) {
        pick[n++] = meas[k];
    }
    for (uint16_t k = 0; k < no && n < SEGS_PER_FRAME; k++) {
        pick[n++] = oth[k];
    }
    if (nm > 0U) {
        g->hold_meas.on = 0;
    }
    return n;
}

/* Remove the np segments at the buffer indices pick[] (sorted here), keeping the order of the
 * rest: one move per run of kept segments. */
static void remove_taken(rm_can_glue_t *g, uint16_t *pick, uint8_t np)
{
    for (uint8_t k = 1; k < np; k++) {
        const uint16_t v = pick[k];
        uint8_t j = k;
        for (; j > 0U && pick[j - 1U] > v; j--) {
            pick[j] = pick[j - 1U];
        }
        pick[j] = v;
    }
    uint16_t w = pick[0];
    for (uint8_t k = 0; k < np; k++) {
        const uint16_t from = (uint16_t)(pick[k] + 1U);
        const uint16_t to = k + 1U < np ? pick[k + 1U] : g->seg_len;
        if (to > from) {
            memmove(&g->seg[w], &g->seg[from], (size_t)(to - from) * sizeof g->seg[0]);
            w = (uint16_t)(w + (to - from));
        }
    }
    g->seg_len = w;
}

static int build_drive(rm_can_glue_t *g, rm_core_t *core, uint32_t now, rm_can_frame_t *out)
{
    rm_wire_drive_segments_t d;
    uint16_t pick[SEGS_PER_FRAME];
    uint8_t n = 0;

    refill(g, core, now);
    if (g->seg_len == 0U) {
        return 0;
    }
    const uint8_t np = pick_frame(g, core, now, pick);
    if (np == 0U) {
        return 0;
    }
    g->hold_drive.on = 0;
    memset(&d, 0, sizeof d);
    const int32_t a_max = node_a_max(core);
    d.slew = g->seg[pick[0]].slew;
    for (uint8_t k = 0; k < np; k++) {
        const rm_segment_t *s = &g->seg[pick[k]];
        if (s->channel >= g->channels) {
            (void)rm_can_q_error(g, -RM_ERR_BAD_CHANNEL, s->channel, 0U);
            continue; /* never drive a channel that does not exist */
        }
        if (s->voltage < -a_max || s->voltage > a_max) {
            /* the core clamps every segment (rm_sched_emit): a bug, reported; sent saturated */
            (void)rm_can_q_error(g, -RM_ERR_OVERFLOW, s->channel, (uint32_t)s->voltage);
        }
        const int32_t v = rm_clamp32(s->voltage, -a_max, a_max);
        d.slot[n].channel = s->channel;
        d.slot[n].measure = s->measure != 0U ? 1U : 0U;
        d.slot[n].voltage = rm_afrac_from_volt(v, a_max);
        g->v_last[s->channel] = v;
        /* the answer must carry this frame's Seq (rx.c); a new request replaces an older one */
        const uint32_t bit = (uint32_t)1U << (s->channel & 31U);
        g->meas_seq[s->channel] = g->drive_seq;
        if (s->measure != 0U) {
            g->meas_asked[s->channel >> 5] |= bit;
        } else {
            g->meas_asked[s->channel >> 5] &= ~bit;
        }
        n++;
    }
    remove_taken(g, pick, np);
    if (n == 0U) {
        return 0;
    }
    d.count = n;
    d.seq = g->drive_seq++;
    rm_can_frame_init(out, RM_WIRE_DRIVE_SEGMENTS_BASE, g->node);
    if (!finish(g, out, rm_wire_drive_segments_pack(out->data, sizeof out->data, &d))) {
        return 0;
    }
    g->count.tx_segments += n;
    return 1;
}

static int build_status(rm_can_glue_t *g, rm_core_t *core, rm_can_frame_t *out)
{
    rm_wire_channel_status_t m;
    rm_channel_status_t st[STATUS_PER_FRAME];

    memset(st, 0, sizeof st);
    const int k = rm_core_pop_status(core, st, STATUS_PER_FRAME);
    const uint8_t n = k > 0 ? (uint8_t)k : 0U;
    g->hold_status.on = 0; /* what is left waits afresh */
    if (n == 0U) {
        return 0;
    }
    memset(&m, 0, sizeof m);
    m.count = n;
    const int32_t a_max = node_a_max(core);
    for (uint8_t i = 0; i < n; i++) {
        m.slot[i].channel = st[i].channel;
        m.slot[i].state = st[i].state;
        m.slot[i].stop_reason = st[i].stop_reason;
        m.slot[i].law = st[i].law;
        m.slot[i].iteration = st[i].iteration;
        m.slot[i].amplitude = rm_afrac_from_volt(st[i].amplitude, a_max);
        m.slot[i].error = rm_clamp32(st[i].error, RM_WIRE_CHANNEL_STATUS_ERROR_MIN,
                                     RM_WIRE_CHANNEL_STATUS_ERROR_MAX);
    }
    rm_can_frame_init(out, RM_WIRE_CHANNEL_STATUS_BASE, g->node);
    return finish(g, out, rm_wire_channel_status_pack(out->data, sizeof out->data, &m));
}

/* A ChannelStatus frame is due: a full one (7 waiting), or the oldest waiting status has
 * waited RM_CAN_STATUS_HOLD_US (counted from when the glue first saw it), or no channel is
 * active any more (nothing else will join it), or the node shuts down. */
static int status_waiting(rm_can_glue_t *g, const rm_core_t *core, uint32_t now)
{
    const int n = rm_core_dirty_count(core);
    if (n <= 0) {
        g->hold_status.on = 0;
        return 0;
    }
    if (n >= (int)STATUS_PER_FRAME || g->shutting_down) {
        return 1;
    }
    return !still_waiting(&g->hold_status, now, RM_CAN_STATUS_HOLD_US) || active_channels(core) == 0U;
}

static int next_frame(rm_can_glue_t *g, rm_core_t *core, uint32_t now, rm_can_frame_t *out)
{
    report_faults(g, core);
    if (g->overflow_unreported > 0U && g->q_len < RM_CAN_TXQ_LEN) {
        uint32_t lost = g->overflow_unreported;
        g->overflow_unreported = 0;
        (void)rm_can_q_error(g, -RM_CAN_ERR_TX_OVERFLOW, RM_WIRE_CHANNEL_NONE, lost);
    }
    if (rm_can_q_pop(g, out)) {
        return 1;
    }
    if ((int32_t)(now - g->next_heartbeat) >= 0) {
        g->next_heartbeat += RM_CAN_HEARTBEAT_US;
        if ((int32_t)(now - g->next_heartbeat) >= 0) {
            g->next_heartbeat = now + RM_CAN_HEARTBEAT_US; /* we fell behind: do not burst */
        }
        if (build_heartbeat(g, core, out)) {
            return 1;
        }
    }
    /* a waiting status the next tick would replace goes first (no iteration is lost) */
    if (rm_core_status_urgent(core) && build_status(g, core, out)) {
        g->prefer_status = 0;
        return 1;
    }
    if (g->prefer_status && status_waiting(g, core, now) && build_status(g, core, out)) {
        g->prefer_status = 0;
        return 1;
    }
    if (build_drive(g, core, now, out)) {
        g->prefer_status = 1;
        return 1;
    }
    if (status_waiting(g, core, now) && build_status(g, core, out)) {
        g->prefer_status = 0;
        return 1;
    }
    return rm_can_q_pop(g, out); /* errors queued while building (core tick failure etc.) */
}

int rm_can_poll_tx(rm_can_glue_t *g, rm_core_t *core, uint32_t now_us, rm_can_frame_t *out)
{
    if (g == NULL || core == NULL || out == NULL) {
        return 0;
    }
    rm_can_clock(g, now_us);
    int r = next_frame(g, core, now_us, out);
    if (r == 1) {
        g->count.tx_frames++;
        out->id = rm_can_to_wire(g, out->id);
    }
    return r;
}
