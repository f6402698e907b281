/* remnant core: the node controller for up to RM_MAX_CHANNELS channels.
 *
 * Passive library (libcanard style): no heap, no floating point, no I/O, no clock, no mutable globals.
 * All state lives in the rm_core_t the caller owns (static, ~RM_MAX_CHANNELS * sizeof(rm_channel_t)).
 * Not thread safe: call every function from one context.
 *
 * Port interface (pull):
 *   - commands in:      rm_core_command(), rm_core_set_targets()
 *   - measurements in:  rm_core_on_measurement(core, now_us, channel, y)
 *   - time + drive out: n = rm_core_tick(core, now_us, segs, cap) -> send segs[0..n) as
 *                       DriveSegments frames (all with slew = rm_core_slew(core)); call it
 *                       periodically (e.g. every 100..1000 us) and right after a measurement;
 *   - status out:       rm_core_pop_status() returns the channels with a status to report
 *                       (ChannelStatus frames), coalesced: one entry per channel with its latest
 *                       status; rm_core_summary() for the heartbeat.
 * Status policy (what marks a channel for rm_core_pop_status): a completed iteration (the
 * update after a measurement, also a measurement in HOLD), a stop (entering IDLE / HOLD /
 * FAULT, with the stop reason: CONVERGED, ITERATION_CAP, UNREACHABLE, FAULT, STOPPED), and
 * QUERY. The intermediate states RESET / PULSE / AWAIT_MEASUREMENT / UPDATE, a new target and
 * a law selection are not reported by themselves (they show in the next status / on QUERY).
 * rm_core_status_urgent() says when a marked channel is about to complete another iteration
 * (its unsent status would be replaced).
 *
 * Per-channel state machine (RM_STATE_*, the wire enum):
 *   IDLE --START--> RESET (waits for a free amplifier, then segments to reset_sign*A_max and
 *   back to 0) -> PULSE (segments to A_k and back to 0 V; the last carries measure = 1) ->
 *   AWAIT_MEASUREMENT (until a measurement, or FAULT after timeout_us) -> UPDATE (the law runs
 *   in the next tick) -> RESET (next pulse) | HOLD (stop_reason CONVERGED / ITERATION_CAP /
 *   UNREACHABLE / STOPPED) | FAULT.
 *   HOLD: after CONVERGED a requested measurement (rm_core_verify) with |y - y_d| >
 *   max(reengage, tol) re-engages (RESET); a new target is stored and waits for START when
 *   hold_needs_start = 1 (the default: a target write is high-voltage motion), else it
 *   re-engages any HOLD except STOPPED; START re-engages every HOLD.
 *   Measurements are acted on only when the node asked for one (AWAIT_MEASUREMENT, or a
 *   pending verify); any other is refused (-RM_ERR_STATE; the glue counts and reports it).
 *   STOP: the pulse in progress is finished (and measured), then HOLD / STOPPED; channels not
 *   yet driven go to HOLD at once. ABORT: every channel in range leaves the drive at once with
 *   a ramp to 0 V (emitted first by the next tick, by the amplifier it already holds) -> IDLE /
 *   STOPPED. A requested measurement equal to RM_SENSOR_LOST faults the channel (ramp to 0 V if
 *   needed). CLEAR_FAULT: FAULT -> IDLE. START refuses a range with a FAULT channel in it.
 * Faults carry a cause (rm_channel_t.fault_cause, GET_PARAM fault_cause): the negated error
 *   code, e.g. -RM_ERR_MEASUREMENT_TIMEOUT, -RM_ERR_SENSOR_LOST, -RM_ERR_LAW_FAULT, a law
 *   error (-RM_ERR_TINY_DENOMINATOR ...), -RM_ERR_MEASUREMENTS_STOPPED; rm_core_faults counts them.
 * Measurement loss: while measurements are due and none was accepted for stall_us, no
 *   amplifier is granted (no new pulse starts; pulses in progress finish); after timeout_us
 *   without any, every active channel faults with -RM_ERR_MEASUREMENTS_STOPPED (the channel
 *   that timed out with -RM_ERR_MEASUREMENT_TIMEOUT), ramping to 0 V. A single channel whose
 *   measurement is lost while others arrive faults alone (MEASUREMENT_TIMEOUT).
 * Drive timing: a segment from v to v' takes ceil(|v' - v| / slew) + settle_us; the next
 * segment of that channel is emitted by the first tick after that. At most n_amp channels hold
 * an amplifier at once (from the reset segment to the measured return to 0 V); free amplifiers
 * go to waiting channels round robin, so no channel starves; segments are handed out round
 * robin too when `cap` is smaller than what is due.
 * Safety: no segment ever leaves +-A_max, and A_max <= RM_A_MAX_LIMIT. */
#ifndef REMNANT_CORE_H
#define REMNANT_CORE_H

#include <stddef.h>
#include <stdint.h>
#include "remnant/error.h"
#include "remnant/fixed.h"
#include "remnant/law.h"
#include "remnant/limits.h"
#include "remnant/model.h"
#include "remnant/table.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Firmware release (the package's version); the wire's version is RM_WIRE_PROTOCOL_VERSION. */
#define RM_FIRMWARE_VERSION "0.1.0"

#ifndef RM_MAX_CHANNELS
#define RM_MAX_CHANNELS 256
#endif
#if RM_MAX_CHANNELS < 1 || RM_MAX_CHANNELS > 1024
#error "RM_MAX_CHANNELS must be in 1..1024"
#endif

/* Channel states (wire enum). */
typedef enum {
    RM_STATE_IDLE = 0,
    RM_STATE_RESET = 1,
    RM_STATE_PULSE = 2,
    RM_STATE_AWAIT_MEASUREMENT = 3,
    RM_STATE_UPDATE = 4,
    RM_STATE_HOLD = 5,
    RM_STATE_FAULT = 6
} rm_state_t;

/* NodeCommand opcodes (wire enum). */
typedef enum {
    RM_OP_START = 1,
    RM_OP_STOP = 2,
    RM_OP_ABORT = 3,
    RM_OP_QUERY = 4,
    RM_OP_SELECT_LAW = 5,
    RM_OP_SET_PARAM = 6,
    RM_OP_SET_TARGET_ALL = 7,
    RM_OP_CLEAR_FAULT = 8,
    RM_OP_GET_PARAM = 9, /* answered with a value: the port calls rm_core_get_param (rm_core_command
                          * rejects it with -RM_ERR_BAD_OPCODE) */
    RM_OP_VERIFY = 10    /* rm_core_verify on the command's range */
} rm_opcode_t;

/* SET_PARAM / GET_PARAM parameter ids; ranges, defaults and scopes are the schema's
 * (protocol/schema.toml, the parameter table in param.c). Per channel (SET: the command's channel
 * range; GET: one channel): */
#define RM_PARAM_TOL 1U         /* value Q11.20 */
#define RM_PARAM_REENGAGE 2U    /* value Q11.20 */
#define RM_PARAM_NOISE_FLOOR 3U /* value Q11.20 */
#define RM_PARAM_LAMBDA 4U      /* value Q16.16 V per unit */
#define RM_PARAM_A0 5U          /* value Q20.11 */
#define RM_PARAM_A1 6U          /* value Q20.11 */
#define RM_PARAM_MAX_ITER 7U    /* value 1..255 */
#define RM_PARAM_FALLBACK 8U    /* value RM_FALLBACK_* */
#define RM_PARAM_GAIN 9U        /* channel model gain, Q16.16, > 0 */
#define RM_PARAM_OFFSET 10U     /* channel model offset, Q11.20 */
/* read-only, per channel (GET_PARAM): */
#define RM_PARAM_V_NOW 20U       /* voltage applied now, Q20.11 */
#define RM_PARAM_TARGET 21U      /* target y_d, Q11.20 */
#define RM_PARAM_FAULT_CAUSE 22U /* the negated error code that faulted the channel, 0 if none */
#define RM_PARAM_REMNANT 23U     /* the last measured remnant, Q11.20 */
/* Node wide (the channel range is ignored): */
#define RM_PARAM_SLEW 32U       /* V/ms, 1..65535 */
#define RM_PARAM_TIMEOUT_US 33U /* > 0 (default 1000000) */
#define RM_PARAM_N_AMP 34U      /* 1..channels */
#define RM_PARAM_SETTLE_US 35U  /* >= 0 */
#define RM_PARAM_A_MAX 36U      /* Q20.11, the node's A_max (its table's): read-only */
#define RM_PARAM_STATUS_EACH_ITERATION 60U /* 0 / 1: ChannelStatus per iteration (rm_core_config_t) */
#define RM_PARAM_HOLD_NEEDS_START 40U /* 0/1: a target written to a HOLD channel waits for START */
#define RM_PARAM_STALL_US 41U   /* no new pulse while measurements are this late (us) */
#define RM_PARAM_DRIVE_MODE 64U /* RM_DRIVE_* (rm_core_config_t.drive_mode) */
#define RM_PARAM_LAYOUT_ROWS 65U /* the node's row-major layout: rows (0 = not set) */
#define RM_PARAM_LAYOUT_COLS 66U /* columns */
#define RM_PARAM_COUPLING 67U   /* estimated neighbour coupling c, Q16.16, 0 <= 4c < 1 */
#define RM_PARAM_MIRROR_ITERATIONS 68U /* read-only: mirror iterations of the current / last MIRROR run */
#define RM_PARAM_MIRROR_CLAMPED 69U    /* read-only: inverted amplitudes clamped in that run */

/* Drive modes (wire enum DriveMode, parameter drive_mode).
 * MIRROR (src/mirror.c, docs/coupling.md): START puts every started channel in one group (it
 * needs n_amp >= channels, layout_rows * layout_cols = channels and no channel active:
 * -RM_ERR_HARD_LIMIT, -RM_ERR_BAD_PARAM, -RM_ERR_STATE; nothing starts then). Each mirror
 * iteration: every channel's law gives its effective amplitude A_eff (channels already stopped
 * by their law keep theirs: the reset wipes them too, so they are pulsed again until the whole
 * group has stopped), the drive is A = (I + c L)^-1 A_eff (L: the sum over the 4 layout
 * neighbours; projected Gauss-Seidel sweeps, A clamped to [0, A_max], counted in
 * mirror_clamped), then phases with barriers (a phase starts when every channel finished
 * the last): all to -A_max, all to 0 V, all pulses, all to 0 V with measure = 1. Within a phase
 * every channel moves the same way, so each channel's input peaks at (I + c L) A = A_eff
 * whatever the timing; its model applies that effective input; then, after a last barrier, the
 * readings (a 0 V segment with measure = 1: a reading at the end of a channel's own return would
 * see its neighbours still coming down). A target below the post-reset
 * remnant (it would need the mirrored reset) stops at START with UNREACHABLE. When every channel
 * of the group has a stop reason they all go to HOLD with it. Set settle_us to the bus's skew
 * (the barrier is the node's end of a segment; the plant starts a ramp when its frame arrives). */
typedef enum {
    RM_DRIVE_INDEPENDENT = 0,
    RM_DRIVE_MIRROR = 1
} rm_drive_mode_t;

/* A NodeCommand, as decoded by the port. channel_count == 0 means all channels (channel_first
 * must still be a valid channel, normally 0); otherwise channel_first .. +channel_count-1 must
 * all exist (-RM_ERR_BAD_CHANNEL). Node-wide SET_PARAM ids ignore the range. */
typedef struct rm_command {
    uint8_t opcode;         /* rm_opcode_t */
    uint8_t seq;            /* echoed by the port in CommandAck; unused by the core */
    uint16_t channel_first;
    uint16_t channel_count; /* 0 = all */
    uint8_t law;            /* SELECT_LAW */
    uint8_t param_id;       /* SET_PARAM, GET_PARAM */
    int32_t value;          /* SET_PARAM value, SET_TARGET_ALL target (Q11.20) */
} rm_command_t;

/* One drive segment: ramp `channel` to `voltage` at `slew`; measure = 1 asks the sensor for the
 * remnant once the segment has been applied. */
typedef struct rm_segment {
    int32_t voltage;  /* Q20.11, |voltage| <= A_max */
    uint16_t channel;
    uint16_t slew;    /* V/ms */
    uint8_t measure;
} rm_segment_t;

/* One entry of SetTargets. */
typedef struct rm_target {
    uint16_t channel;
    int32_t target; /* Q11.20, within the 22-bit wire range, != RM_SENSOR_LOST */
} rm_target_t;

typedef struct rm_channel_status {
    uint16_t channel;
    uint8_t state;       /* rm_state_t */
    uint8_t stop_reason; /* rm_stop_reason_t */
    uint8_t law;         /* rm_law_id_t */
    uint8_t iteration;   /* iterations of the current / last sequence, <= max_iter (a parking
                          * pulse, law.h, is not counted) */
    int32_t amplitude;   /* A_k, Q20.11 */
    int32_t error;       /* last e_k, Q11.20 */
    int32_t target;      /* y_d, Q11.20 */
} rm_channel_status_t;

typedef struct rm_node_summary {
    uint16_t channels;
    uint16_t idle, active, holding, faulted; /* active = RESET .. UPDATE */
    uint16_t amps_in_use;
} rm_node_summary_t;

/* Node configuration for rm_core_init. */
typedef struct rm_core_config {
    const rm_table_t *table; /* default table for every channel (A_max of the node = table->a_max) */
    uint16_t channels;       /* 1..RM_MAX_CHANNELS */
    uint16_t n_amp;          /* amplifiers, 1..channels */
    uint16_t slew;           /* V/ms, >= 1 */
    uint32_t timeout_us;     /* AWAIT_MEASUREMENT timeout, > 0 (default 1 s) */
    uint32_t settle_us;      /* extra time after each segment */
    uint8_t status_each_iteration; /* 1: status per completed iteration too; 0: stops + QUERY */
    uint32_t stall_us;       /* no new pulse while measurements are due and none came for this long */
    uint8_t hold_needs_start; /* 1: a target written to a HOLD channel waits for START */
    uint8_t drive_mode;      /* RM_DRIVE_* (default INDEPENDENT) */
    uint16_t layout_rows, layout_cols; /* the node's channels as a row-major grid (0 = not set) */
    int32_t coupling;        /* estimated neighbour coupling c, Q16.16, 0 <= 4c < 1 */
} rm_core_config_t;

/* Per-channel state (internal layout; read it through rm_core_channel_status). */
typedef struct rm_channel {
    rm_model_t model;
    rm_law_state_t ls;
    rm_law_params_t lp;
    int32_t target;     /* y_d, Q11.20 (the law copies it at each begin) */
    int32_t v_now;      /* last commanded voltage, Q20.11 */
    int32_t y_meas;     /* last measurement */
    uint32_t t_due;     /* time the current segment is done (drive) / awaiting began */
    uint8_t state;      /* rm_state_t */
    uint8_t stop_reason;
    uint8_t law;        /* selected law (used from the next START) */
    uint8_t seg;        /* next segment index of the iteration (0..4) */
    uint8_t flags;      /* internal */
    uint8_t ix;         /* internal: the indexes the channel is counted in (src/index.c) */
    uint8_t ix_state;   /* internal: the state it is counted under */
    int32_t gain;       /* channel calibration gain, Q16.16 (the model holds it times the table's) */
    int32_t offset;     /* channel calibration offset, Q11.20 (plus the table's) */
    int16_t fault_cause; /* negated error code that faulted the channel (wire enum Error), 0 if none */
    uint16_t mirror_a;   /* internal (MIRROR): the drive amplitude, a fraction of A_max x 65535 (in
                          * the struct's padding: no RAM per channel) */
} rm_channel_t;

/* The MIRROR drive's group (src/mirror.c): its channels carry an internal flag. */
typedef struct rm_mirror {
    uint8_t active;      /* a group is running */
    uint8_t phase;       /* 1..5: reset, back to 0, pulse, back to 0, readings */
    uint8_t emitted;     /* every segment of the phase has been handed out */
    uint16_t cursor;     /* next channel to emit (or to wait for, phase 4) */
    uint16_t rows, cols; /* the layout of the run (taken at START) */
    uint32_t t_end;      /* the phase's last segment is done then */
    uint32_t iterations; /* mirror iterations of the current / last run */
    uint32_t clamped;    /* inverted amplitudes clamped to [0, A_max] in that run */
} rm_mirror_t;

/* The faults since init (rm_core_faults): the port reports the new ones (NodeError). */
typedef struct rm_fault_log {
    uint32_t count;       /* channel faults so far (wraps) */
    int16_t last_cause;   /* negated error code of the latest */
    uint16_t last_channel;
    uint32_t stops;       /* node-wide MEASUREMENTS_STOPPED events so far */
} rm_fault_log_t;

typedef struct rm_core {
    rm_core_config_t cfg;
    int32_t a_max;
    uint16_t amps_in_use;
    uint16_t rr_amp;    /* round-robin cursor for amplifier grants */
    uint16_t rr_seg;    /* round-robin cursor for segment hand-out */
    uint16_t rr_status; /* round-robin cursor for status pops */
    uint32_t dirty[(RM_MAX_CHANNELS + 31) / 32];
    /* running indexes (src/index.c), so that nothing scans every channel: one bitmap per set of
     * channels the tick visits, and counts */
    uint32_t ix_bm[5][(RM_MAX_CHANNELS + 31) / 32];
    uint32_t ix_sum[6];        /* per index (5: dirty) a bit per non-zero bitmap word (<= 32 words) */
    uint16_t ix_count[7];      /* channels in each index (internal order) */
    uint16_t state_count[7];   /* channels in each rm_state_t */
    uint32_t ix_timeout_at;    /* no AWAIT_MEASUREMENT channel times out before this */
    uint32_t ix_timeout_us;    /* the timeout ix_timeout_at was computed with */
    uint32_t ix_amp_due;       /* no amplifier holder's segment is done before this */
    uint16_t n_amp_hw;         /* amplifiers the node has (cfg.n_amp at init): SET_PARAM n_amp <= it */
    uint16_t cmd_affected;     /* channels the last accepted command acted on (rm_core_command_affected) */
    uint32_t meas_clock;       /* last accepted measurement, or when the first one became due */
    rm_fault_log_t faults;
    rm_mirror_t mirror;
    rm_channel_t ch[RM_MAX_CHANNELS];
} rm_core_t;

/* Fill cfg with defaults (table NULL: set it): channels RM_MAX_CHANNELS, the rest the schema's
 * parameter defaults: n_amp 8, slew 100 V/ms, timeout 1000000 us (1 s: a loaded host answers
 * late; SET_PARAM TIMEOUT_US changes it), settle 0, stall 200000 us, hold_needs_start 1. */
void rm_core_config_default(rm_core_config_t *cfg);

/* Initialize the node: every channel IDLE at 0 V, law SAFE_SECANT with default parameters,
 * target 0, model in negative saturation. Validates cfg: the node parameters within the schema's
 * ranges, n_amp <= channels, table A_max in [1 V, RM_A_MAX_LIMIT], the hard limits (limits.h:
 * slew, n_amp). cfg.n_amp is the node's amplifier count: SET_PARAM n_amp never exceeds it. */
int rm_core_init(rm_core_t *core, const rm_core_config_t *cfg);

/* Give one channel its own table (same A_max as the node's) and/or calibration (gain Q16.16 > 0,
 * offset Q11.20). Only while the channel is IDLE, HOLD or FAULT (-RM_ERR_STATE). */
int rm_core_set_channel_model(rm_core_t *core, uint16_t channel, const rm_table_t *table,
                              int32_t gain, int32_t offset);

/* Execute a NodeCommand. Returns 0 or a negated error; on error NOTHING changes. SET_PARAM:
 * -RM_ERR_BAD_PARAM for an unknown or read-only id or a value outside the schema's range or the
 * node's (a0, a1 <= A_max, n_amp <= channels); -RM_ERR_HARD_LIMIT for a value beyond a hard
 * limit (limits.h: slew <= RM_SLEW_LIMIT, n_amp <= the amplifiers the node was initialized
 * with); every addressed channel is validated before any is changed. START:
 * -RM_ERR_CHANNELS_FAULTED when a channel of the range is in FAULT (none is started).
 * GET_PARAM: -RM_ERR_BAD_OPCODE (use rm_core_get_param). VERIFY: rm_core_verify. */
int rm_core_command(rm_core_t *core, const rm_command_t *cmd);

/* What the last accepted rm_core_command acted on (a rejected one changes nothing): on success the channels it started (START), verifies
 * (VERIFY), or the size of its range (the others; 0 for node parameters); after
 * -RM_ERR_CHANNELS_FAULTED the number of FAULT channels in the range. */
uint16_t rm_core_command_affected(const rm_core_t *core);

/* Verify channels first .. first+count-1 (count 0 = all) with a measurement only: each channel
 * at rest (IDLE, HOLD or FAULT) and at 0 V gets one drive segment to 0 V with measure = 1 (no
 * motion); its answer is handed to the HOLD logic (a HOLD channel outside its re-engage band
 * re-engages), updates the channel's remnant and error otherwise. Other channels are skipped.
 * Returns the number of channels verified, or -RM_ERR_BAD_CHANNEL / -RM_ERR_INVALID_ARGUMENT. */
int rm_core_verify(rm_core_t *core, uint16_t first, uint16_t count);

/* After a restart (the port restored target, law and parameters): `channel`, engaged before
 * (HOLD or iterating), is verified with a measurement only (rm_core_verify, no pulse); its
 * reading holds it (HOLD / CONVERGED) when |y - target| <= tol, else starts it (as START).
 * Only for an IDLE channel at 0 V (-RM_ERR_STATE), -RM_ERR_BAD_CHANNEL. */
int rm_core_restore(rm_core_t *core, uint16_t channel);

/* 1 if the channel is engaged: iterating, holding, or restored and awaiting its verify (what a
 * port persists so that a restart re-engages it), else 0 (also for a bad channel). */
int rm_core_engaged(const rm_core_t *core, uint16_t channel);

/* The fault log (counts and the latest cause). */
const rm_fault_log_t *rm_core_faults(const rm_core_t *core);

/* GET_PARAM: the raw value (the parameter's wire format) of param_id into *value: of `channel`
 * for a channel parameter, of the node for a node parameter (channel ignored). 0,
 * -RM_ERR_BAD_PARAM (unknown id), -RM_ERR_BAD_CHANNEL, -RM_ERR_INVALID_ARGUMENT (NULL).
 * *value is written only on success. */
int rm_core_get_param(const rm_core_t *core, uint8_t param_id, uint16_t channel, int32_t *value);

/* Set targets for a list of channels (SetTargets). All entries are validated first; on error
 * nothing changes. Effect per channel (only when the target changes): stored; HOLD (unless
 * STOPPED) re-engages; a channel still waiting for its first amplifier restarts at once; an
 * active channel restarts its law with the new target at its next UPDATE (the pulse in flight
 * is finished); IDLE / FAULT / HOLD-STOPPED just store it (START uses it). */
int rm_core_set_targets(rm_core_t *core, const rm_target_t *targets, size_t count);

/* A measurement of `channel` (Q11.20), acted on only when the node asked for one: in
 * AWAIT_MEASUREMENT stored, state UPDATE; for a pending verify handed to the HOLD logic.
 * RM_SENSOR_LOST (when asked): FAULT with cause -RM_ERR_SENSOR_LOST. Otherwise nothing changes
 * and it returns -RM_ERR_STATE (unsolicited). */
int rm_core_on_measurement(rm_core_t *core, uint32_t now_us, uint16_t channel, int32_t y);

/* Advance to now_us: timeouts, law updates, amplifier grants; writes up to cap segments to out
 * and returns how many (>= 0), or a negated error. Segments not handed out (cap reached) are
 * handed out by a later tick. */
int rm_core_tick(rm_core_t *core, uint32_t now_us, rm_segment_t *out, size_t cap);

/* Status of one channel. */
int rm_core_channel_status(const rm_core_t *core, uint16_t channel, rm_channel_status_t *out);

/* Statuses of up to cap channels marked since they were last popped (see the status policy
 * above; round robin); clears their marks. Each carries the channel's status now (latest).
 * Returns the number written. */
int rm_core_pop_status(rm_core_t *core, rm_channel_status_t *out, size_t cap);

/* Number of channels currently dirty. */
int rm_core_dirty_count(const rm_core_t *core);

/* 1 if a dirty channel has its next measurement (state UPDATE): the next rm_core_tick() will
 * complete another iteration and its unsent status would be replaced (coalesced). A port that
 * holds statuses back for fuller frames pops these before ticking. */
int rm_core_status_urgent(const rm_core_t *core);

/* Microseconds from now_us until the next segment of a channel in the middle of its drive is
 * due (0: due now), UINT32_MAX if no channel is (a port may hold a partial frame that long). */
uint32_t rm_core_next_due(const rm_core_t *core, uint32_t now_us);

/* Node summary for the heartbeat. */
int rm_core_summary(const rm_core_t *core, rm_node_summary_t *out);

/* Node slew (V/ms) shared by every segment (DriveSegments frame field). */
uint16_t rm_core_slew(const rm_core_t *core);

/* The channel's model (e.g. for its predicted output), or NULL for a bad channel. */
const rm_model_t *rm_core_channel_model(const rm_core_t *core, uint16_t channel);

#ifdef __cplusplus
}
#endif
#endif
