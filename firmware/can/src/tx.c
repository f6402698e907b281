/* remnant CAN glue: frames to send (acks, heartbeat, drive segments, channel status). */
#include <string.h>

#include "glue_internal.h"

static void frame_init(rm_can_frame_t *f, uint32_t base, uint8_t node)
{
    memset(f, 0, sizeof *f);
    f->id = rm_can_id(base, node);
    f->fd = 1U;
}

static int32_t clamp_volt(int32_t v) { return rm_clamp32(v, RM_VOLT_WIRE_MIN, RM_VOLT_WIRE_MAX); }
static int32_t clamp_y(int32_t y) { return rm_clamp32(y, RM_Y_WIRE_MIN, RM_Y_WIRE_MAX); }
static uint16_t sat16(uint32_t v) { return v > 0xFFFFU ? (uint16_t)0xFFFFU : (uint16_t)v; }

static void build_heartbeat(rm_can_glue_t *g, const rm_core_t *core, rm_can_frame_t *out)
{
    struct remnant_can_heartbeat_t h;
    rm_node_summary_t s;
    memset(&s, 0, sizeof s);
    (void)rm_core_summary(core, &s);
    (void)remnant_can_heartbeat_init(&h);
    if (g->shutting_down) {
        h.state = RM_CAN_NODE_ABORTING;
    } else if (s.active > 0U) {
        h.state = RM_CAN_NODE_RUNNING;
    } else if (s.faulted > 0U) {
        h.state = RM_CAN_NODE_FAULT;
    } else {
        h.state = RM_CAN_NODE_IDLE;
    }
    h.protocol_version = (uint8_t)RM_CAN_PROTOCOL_VERSION;
    h.channels = g->channels;
    h.uptime_ms = (uint32_t)(g->uptime_us / 1000U);
    h.holding = s.holding;
    h.active = s.active;
    h.faulted = s.faulted;
    h.frames_dropped = sat16(g->count.dropped);
    frame_init(out, REMNANT_CAN_HEARTBEAT_FRAME_ID, g->node);
    out->len = (uint8_t)remnant_can_heartbeat_pack(out->data, &h, sizeof out->data);
}

/* After the shutdown's ABORT, if the core has nothing more to send but a channel's last
 * segment was not 0 V, send the ramp to 0 V ourselves (defence in depth). */
static uint8_t safety_ramps(rm_can_glue_t *g, const rm_core_t *core)
{
    uint8_t n = 0;
    for (uint16_t c = 0; c < g->channels && n < RM_CAN_SEGS_PER_FRAME; c++) {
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

/* Take what the core has due (at most the room left in the buffer: back-pressure). */
static void refill(rm_can_glue_t *g, rm_core_t *core, uint32_t now)
{
    const uint16_t len = g->seg_len;
    if (len >= RM_CAN_SEG_BUF) {
        return;
    }
    int r = rm_core_tick(core, now, &g->seg[len], (size_t)(RM_CAN_SEG_BUF - len));
    if (r < 0) {
        (void)rm_can_q_error(g, r, RM_CAN_NO_CHANNEL, 0U);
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
    if (total == 0U || total >= RM_CAN_SEGS_PER_FRAME || g->shutting_down) {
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
    uint16_t meas[RM_CAN_SEGS_PER_FRAME], oth[RM_CAN_SEGS_PER_FRAME];
    uint32_t seen[(RM_MAX_CHANNELS + 31) / 32], mseen[(RM_MAX_CHANNELS + 31) / 32];
    uint16_t nm = 0, no = 0;
    const uint16_t slew = g->seg[0].slew;

    memset(seen, 0, sizeof seen);
    memset(mseen, 0, sizeof mseen);
    for (uint16_t k = 0; k < g->seg_len; k++) {
        const rm_segment_t *s = &g->seg[k];
        if (s->slew != slew) {
            break; /* one slew per frame: the rest goes in later frames */
        }
        const uint16_t c = s->channel < RM_MAX_CHANNELS ? s->channel : 0U;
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
            if (nm < RM_CAN_SEGS_PER_FRAME) {
                meas[nm++] = k;
            }
        } else if (no < RM_CAN_SEGS_PER_FRAME) {
            oth[no++] = k;
        } else if (nm == RM_CAN_SEGS_PER_FRAME) {
            break; /* both lists full */
        }
    }
    if (nm == RM_CAN_SEGS_PER_FRAME) {
        memcpy(pick, meas, sizeof meas);
        g->hold_meas.on = 0;
        return (uint8_t)nm;
    }
    if (nm > 0U && no == RM_CAN_SEGS_PER_FRAME && !g->shutting_down &&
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
    for (uint16_t k = 0; k < no && n < RM_CAN_SEGS_PER_FRAME; k++) {
        pick[n++] = oth[k];
    }
    if (nm > 0U) {
        g->hold_meas.on = 0;
    }
    return n;
}

static int build_drive(rm_can_glue_t *g, rm_core_t *core, uint32_t now, rm_can_frame_t *out)
{
    struct remnant_can_drive_segments_t d;
    uint16_t ch[RM_CAN_SEGS_PER_FRAME];
    uint8_t me[RM_CAN_SEGS_PER_FRAME];
    int32_t v[RM_CAN_SEGS_PER_FRAME];
    uint16_t pick[RM_CAN_SEGS_PER_FRAME];
    uint8_t taken[RM_CAN_SEG_BUF];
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
    memset(ch, 0, sizeof ch);
    memset(me, 0, sizeof me);
    memset(v, 0, sizeof v);
    memset(taken, 0, sizeof taken);
    const uint16_t slew = g->seg[pick[0]].slew;
    for (uint8_t k = 0; k < np; k++) {
        const rm_segment_t *s = &g->seg[pick[k]];
        taken[pick[k]] = 1U;
        if (s->channel >= g->channels) {
            (void)rm_can_q_error(g, -RM_ERR_BAD_CHANNEL, s->channel, 0U);
            continue; /* never drive a channel that does not exist */
        }
        ch[n] = s->channel;
        me[n] = s->measure != 0U ? 1U : 0U;
        v[n] = clamp_volt(s->voltage);
        g->v_last[s->channel] = v[n];
        n++;
    }
    /* remove the taken segments, keeping the order of the rest */
    uint16_t w = 0;
    for (uint16_t k = 0; k < g->seg_len; k++) {
        if (!taken[k]) {
            if (w != k) {
                g->seg[w] = g->seg[k];
            }
            w++;
        }
    }
    g->seg_len = w;
    if (n == 0U) {
        return 0;
    }
    (void)remnant_can_drive_segments_init(&d);
    d.count = n;
    d.seq = g->drive_seq++;
    d.slew = slew;
#define RM_SEG(k) d.seg##k##_channel = ch[k]; d.seg##k##_measure = me[k]; d.seg##k##_voltage = v[k]
    RM_SEG(0); RM_SEG(1); RM_SEG(2); RM_SEG(3); RM_SEG(4);
    RM_SEG(5); RM_SEG(6); RM_SEG(7); RM_SEG(8); RM_SEG(9);
    RM_SEG(10); RM_SEG(11); RM_SEG(12); RM_SEG(13); RM_SEG(14);
#undef RM_SEG
    frame_init(out, REMNANT_CAN_DRIVE_SEGMENTS_FRAME_ID, g->node);
    out->len = (uint8_t)remnant_can_drive_segments_pack(out->data, &d, sizeof out->data);
    g->count.tx_segments += n;
    return 1;
}

static int build_status(rm_can_glue_t *g, rm_core_t *core, rm_can_frame_t *out)
{
    struct remnant_can_channel_status_t m;
    rm_channel_status_t st[RM_CAN_STATUS_PER_FRAME];
    size_t n = 0;

    memset(st, 0, sizeof st);
    {
        int k = rm_core_pop_status(core, st, RM_CAN_STATUS_PER_FRAME);
        n = k > 0 ? (size_t)k : 0U;
    }
    g->hold_status.on = 0; /* what is left waits afresh */
    if (n == 0U) {
        return 0;
    }
    (void)remnant_can_channel_status_init(&m);
    m.count = (uint8_t)n;
#define RM_ST(k)                                                  \
    m.ch##k##_channel = st[k].channel;                            \
    m.ch##k##_state = (uint8_t)(st[k].state & 0x7U);              \
    m.ch##k##_stop_reason = (uint8_t)(st[k].stop_reason & 0x7U);  \
    m.ch##k##_law = (uint8_t)(st[k].law & 0x3U);                  \
    m.ch##k##_iteration = st[k].iteration;                        \
    m.ch##k##_amplitude = clamp_volt(st[k].amplitude);            \
    m.ch##k##_error = clamp_y(st[k].error)
    RM_ST(0); RM_ST(1); RM_ST(2); RM_ST(3); RM_ST(4); RM_ST(5); RM_ST(6);
#undef RM_ST
    frame_init(out, REMNANT_CAN_CHANNEL_STATUS_FRAME_ID, g->node);
    out->len = (uint8_t)remnant_can_channel_status_pack(out->data, &m, sizeof out->data);
    return 1;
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
    if (n >= (int)RM_CAN_STATUS_PER_FRAME || g->shutting_down) {
        return 1;
    }
    return !still_waiting(&g->hold_status, now, RM_CAN_STATUS_HOLD_US) || active_channels(core) == 0U;
}

static int next_frame(rm_can_glue_t *g, rm_core_t *core, uint32_t now, rm_can_frame_t *out)
{
    if (g->overflow_unreported > 0U && g->q_len < RM_CAN_TXQ_LEN) {
        uint32_t lost = g->overflow_unreported;
        g->overflow_unreported = 0;
        (void)rm_can_q_error(g, -RM_CAN_ERR_TX_OVERFLOW, RM_CAN_NO_CHANNEL, lost);
    }
    if (rm_can_q_pop(g, out)) {
        return 1;
    }
    if ((int32_t)(now - g->next_heartbeat) >= 0) {
        build_heartbeat(g, core, out);
        g->next_heartbeat += RM_CAN_HEARTBEAT_US;
        if ((int32_t)(now - g->next_heartbeat) >= 0) {
            g->next_heartbeat = now + RM_CAN_HEARTBEAT_US; /* we fell behind: do not burst */
        }
        return 1;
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
    }
    return r;
}
