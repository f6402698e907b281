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

static int build_drive(rm_can_glue_t *g, rm_core_t *core, uint32_t now, rm_can_frame_t *out)
{
    struct remnant_can_drive_segments_t d;
    uint16_t ch[RM_CAN_SEGS_PER_FRAME];
    uint8_t me[RM_CAN_SEGS_PER_FRAME];
    int32_t v[RM_CAN_SEGS_PER_FRAME];
    uint8_t n = 0;

    if (g->seg_pos >= g->seg_len) {
        int r = rm_core_tick(core, now, g->seg, RM_CAN_SEGS_PER_FRAME);
        if (r < 0) {
            (void)rm_can_q_error(g, r, RM_CAN_NO_CHANNEL, 0U);
            r = 0;
        }
        g->seg_pos = 0;
        g->seg_len = (uint8_t)(r > (int)RM_CAN_SEGS_PER_FRAME ? (int)RM_CAN_SEGS_PER_FRAME : r);
        g->core_idle = g->seg_len == 0U ? 1U : 0U;
        if (g->seg_len == 0U && g->shutting_down) {
            g->seg_len = safety_ramps(g, core);
        }
        if (g->seg_len == 0U) {
            return 0;
        }
    }
    memset(ch, 0, sizeof ch);
    memset(me, 0, sizeof me);
    memset(v, 0, sizeof v);
    const uint16_t slew = g->seg[g->seg_pos].slew;
    while (g->seg_pos < g->seg_len && n < RM_CAN_SEGS_PER_FRAME) {
        const rm_segment_t *s = &g->seg[g->seg_pos];
        if (s->slew != slew) {
            break; /* one slew per frame: the rest goes in the next frame */
        }
        g->seg_pos++;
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

static int status_waiting(const rm_can_glue_t *g, const rm_core_t *core)
{
    (void)g;
    return rm_core_dirty_count(core) > 0;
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
    if (g->prefer_status && status_waiting(g, core) && build_status(g, core, out)) {
        g->prefer_status = 0;
        return 1;
    }
    if (build_drive(g, core, now, out)) {
        g->prefer_status = 1;
        return 1;
    }
    if (status_waiting(g, core) && build_status(g, core, out)) {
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
