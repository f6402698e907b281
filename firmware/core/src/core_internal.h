/* remnant core: what the core's source files share (not part of the API; see core.h).
 *
 * core.c      node setup: config defaults, init, per-channel model
 * command.c   NodeCommand dispatch (channel range, START .. CLEAR_FAULT)
 * param.c     the parameter table: SET_PARAM / GET_PARAM, config validation
 * channel.c   the per-channel state machine: begin, targets, measurements, updates, faults
 * scheduler.c rm_core_tick: urgent ramps, due segments, amplifier grants; next due time
 * status.c    status marks (dirty bitmap), pop, channel status, summary
 * index.c     running indexes: the bitmaps and counts that spare every scan of all channels
 * mirror.c    the MIRROR drive: one group's synchronised phases and the coupling inversion */
#ifndef REMNANT_CORE_INTERNAL_H
#define REMNANT_CORE_INTERNAL_H

#include "remnant/core.h"

/* rm_channel_t.flags */
#define RM_FL_AMP 0x01U      /* holds an amplifier */
#define RM_FL_STOP_REQ 0x02U /* STOP: hold after the pulse in progress */
#define RM_FL_RAMP0 0x04U    /* a ramp to 0 V must be emitted now (abort / fault) */
#define RM_FL_RESTART 0x08U  /* target changed while active: restart the law at UPDATE */
#define RM_FL_VERIFY 0x10U   /* a measure-only reading was asked (rm_core_verify), not answered yet */
#define RM_FL_RESTORED 0x20U /* engaged before a restart (rm_core_restore): its verify decides */
#define RM_FL_MIRROR 0x40U   /* in the MIRROR group: mirror.c emits its segments and runs its law */

#define RM_SEG_DONE 4U /* all four segments of an iteration emitted (reset, 0, A, 0) */

/* Unsigned time difference: wraps after 2^31 us. */
static inline int rm_time_reached(uint32_t now, uint32_t t) { return (int32_t)(now - t) >= 0; }

static inline int rm_is_stop_state(uint8_t st)
{
    return st == RM_STATE_IDLE || st == RM_STATE_HOLD || st == RM_STATE_FAULT;
}

static inline int rm_is_active(uint8_t st)
{
    return st == RM_STATE_RESET || st == RM_STATE_PULSE || st == RM_STATE_AWAIT_MEASUREMENT || st == RM_STATE_UPDATE;
}

/* A target the wire can carry (RM_SENSOR_LOST excluded). */
static inline int rm_target_ok(int32_t t) { return t > RM_Y_WIRE_MIN && t <= RM_Y_WIRE_MAX; }

/* index.c: the running indexes. A bitmap index is a set of channels one phase of the tick
 * visits; the counts let a call answer (or skip its work) without looking at any channel. */
enum {
    RM_IX_UPDATE = 0,  /* state UPDATE: the law runs in the next tick */
    RM_IX_AMP = 1,     /* holds an amplifier */
    RM_IX_AWAIT = 2,   /* AWAIT_MEASUREMENT without an amplifier: may time out */
    RM_IX_WAIT = 3,    /* RESET at segment 0 without an amplifier: waits for one */
    RM_IX_RAMP0 = 4,   /* a ramp to 0 V is due */
    RM_IX_BITMAPS = 5,
    RM_IX_DIRTY = 5,   /* marked for rm_core_pop_status (bitmap: core->dirty) */
    RM_IX_URGENT = 6   /* dirty and in UPDATE (rm_core_status_urgent) */
};
#define RM_IX_WORDS(nch) (((uint16_t)(nch) + 31U) / 32U)

/* Index of the lowest set bit of x != 0 (count trailing zeros). */
static inline unsigned rm_ctz32(uint32_t x)
{
#if defined(__GNUC__) || defined(__clang__)
    return (unsigned)__builtin_ctz(x);
#else
    unsigned n = 0;
    if ((x & 0xFFFFU) == 0U) { n += 16U; x >>= 16; }
    if ((x & 0xFFU) == 0U) { n += 8U; x >>= 8; }
    if ((x & 0xFU) == 0U) { n += 4U; x >>= 4; }
    if ((x & 0x3U) == 0U) { n += 2U; x >>= 2; }
    return n + ((x & 1U) == 0U ? 1U : 0U);
#endif
}

/* The bitmap of index k (RM_IX_DIRTY: the status marks). */
static inline const uint32_t *rm_ix_bits(const rm_core_t *c, unsigned k)
{
    return k == RM_IX_DIRTY ? c->dirty : c->ix_bm[k];
}

/* Word w of the union of the indexes in `sets` (a bit per index). */
static inline uint32_t rm_ix_word(const rm_core_t *c, unsigned sets, uint16_t w)
{
    uint32_t x = 0;
    for (unsigned k = sets; k != 0U; k &= k - 1U) {
        x |= rm_ix_bits(c, rm_ctz32(k))[w];
    }
    return x;
}

/* The first channel in [from, end) in any of the indexes in `sets` (a bit per index), or end:
 * the rest of from's word, then the next non-zero word from the summaries (two bit scans, however
 * many channels). Inline: the tick's inner loop. */
static inline uint16_t rm_ix_next(const rm_core_t *c, unsigned sets, uint16_t from, uint16_t end)
{
    if (from >= end) {
        return end;
    }
    uint16_t w = (uint16_t)(from >> 5);
    uint32_t x = rm_ix_word(c, sets, w) & ~(((uint32_t)1U << (from & 31U)) - 1U);
    if (x == 0U) {
        uint32_t sum = 0;
        for (unsigned k = sets; k != 0U; k &= k - 1U) {
            sum |= c->ix_sum[rm_ctz32(k)];
        }
        sum &= ~(((uint32_t)2U << w) - 1U); /* the words after w (none after 31) */
        if (sum == 0U) {
            return end;
        }
        w = (uint16_t)rm_ctz32(sum);
        x = rm_ix_word(c, sets, w);
    }
    const uint16_t i = (uint16_t)(w * 32U + rm_ctz32(x));
    return i < end ? i : end;
}
#define RM_IX_SET(k) (1U << (k))

/* Bring channel i's entries in the indexes up to date with its state, flags, segment and mark:
 * called after every change of those (idempotent). */
void rm_ix_sync(rm_core_t *c, uint16_t i);
/* Reset the indexes: every channel IDLE, unmarked (rm_core_init). */
void rm_ix_init(rm_core_t *c);

/* status.c: mark channel i for the next rm_core_pop_status (a stop, QUERY: always reported). */
void rm_status_mark(rm_core_t *c, uint16_t i);
/* status.c: channel i completed an iteration: marked only under cfg.status_each_iteration. */
void rm_status_mark_iteration(rm_core_t *c, uint16_t i);

/* channel.c */
/* Set state and stop reason; entering a stop state (or a new stop reason there) marks it. */
void rm_ch_set_state(rm_core_t *c, uint16_t i, uint8_t state, uint8_t stop);
/* (Re)start the law with the channel's target: RESET, waiting for an amplifier. */
int rm_ch_begin(rm_core_t *c, uint16_t i);
/* Apply a validated target (rm_core_set_targets semantics). */
void rm_ch_apply_target(rm_core_t *c, uint16_t i, int32_t target);
/* FAULT with `cause` (a negated error code, kept in fault_cause and the fault log), with a ramp
 * to 0 V if the channel is not at 0 V. */
void rm_ch_fault(rm_core_t *c, uint16_t i, int cause);
/* Channel i's measurement did not come within timeout_us: it faults alone if other
 * measurements arrived meanwhile, else every active channel faults (measurements stopped). */
void rm_ch_timeout(rm_core_t *c, uint16_t i, uint32_t now);
/* 1 while no new pulse may start: measurements are due and none was accepted for stall_us. */
int rm_ch_stalled(const rm_core_t *c, uint32_t now);
/* The UPDATE state: run the law on the measurement (or stop / restart as requested). */
void rm_ch_run_update(rm_core_t *c, uint16_t i);
/* Emit the next segment of the iteration (reset, 0, A, 0 + measure) to *out at now. */
void rm_ch_next_segment(rm_core_t *c, uint16_t i, uint32_t now, rm_segment_t *out);

/* scheduler.c: emit one segment of channel i to v (clamped to +-A_max) at now. */
void rm_sched_emit(rm_core_t *c, uint16_t i, uint32_t now, int32_t v, uint8_t measure, rm_segment_t *out);
/* The same, the channel's model applying v_model (the channel's effective input, clamped to
 * +-A_max) instead of its own drive v (MIRROR: the coupled pulse). */
void rm_sched_emit_as(rm_core_t *c, uint16_t i, uint32_t now, int32_t v, int32_t v_model, uint8_t measure,
                      rm_segment_t *out);

/* mirror.c */
/* START in MIRROR mode of the channels [first, end) (none in FAULT: checked by the caller):
 * refused when a group runs or a channel is active (-RM_ERR_STATE), n_amp < channels
 * (-RM_ERR_HARD_LIMIT), the layout is not the node's channels (-RM_ERR_BAD_PARAM); nothing
 * changes then. *affected = the channels started. */
int rm_mirror_start(rm_core_t *c, uint16_t first, uint16_t end, uint16_t *affected);
/* The group's step in rm_core_tick: barriers, phase segments (up to cap - *n into out), the
 * laws after the measurements, the inversion. */
void rm_mirror_tick(rm_core_t *c, uint32_t now, rm_segment_t *out, size_t cap, size_t *n);
/* Microseconds until the group has something to do (0: now), UINT32_MAX if nothing runs. */
uint32_t rm_mirror_next_due(const rm_core_t *c, uint32_t now);

/* command.c: the command's channel range [*first, *end) (count 0 = all), or -RM_ERR_BAD_CHANNEL. */
int rm_cmd_range(const rm_core_t *c, const rm_command_t *cmd, uint16_t *first, uint16_t *end);

/* param.c */
/* SET_PARAM: validates every addressed channel first (node parameters ignore the range), then
 * applies; on error nothing changes. */
int rm_param_set(rm_core_t *c, const rm_command_t *cmd);
/* Check a configuration's node parameters against the table's ranges (cross-checks too). */
int rm_param_check_config(const rm_core_config_t *cfg);

#endif
