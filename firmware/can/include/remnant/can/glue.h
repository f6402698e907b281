/* remnant CAN glue: frames <-> the controller core (firmware/core), portable.
 *
 * No I/O, no heap, no clock, no floating point, no mutable globals: all state is in the rm_can_glue_t
 * the caller owns; time (microseconds, wrapping uint32) comes in as an argument. A port (Linux
 * SocketCAN, an MCU's CAN FD driver) feeds every received frame to rm_can_handle_frame() and
 * sends what rm_can_poll_tx() gives it, as CAN FD frames with bit-rate switch.
 * The frame layouts, ids, slot counts and enum values come from protocol/schema.toml through the
 * generated integer codec remnant_wire.{h,c} (rm_wire_<msg>_pack/unpack). Inside, voltages are
 * Q20.11 volts; on the wire DriveSegments.Voltage and ChannelStatus.Amplitude are fractions of
 * the node's A_max (rm_afrac_from_volt), and A_max travels in the Heartbeat.
 * The port contract (what a port provides, may call, from which context, how often) is
 * firmware/port/include/remnant/port.h.
 *
 * Receive (frames addressed to this node: id & RM_WIRE_NODE_MASK == node; others are ignored):
 *   NodeCommand   -> rm_core_command() (GET_PARAM: rm_core_get_param(), Detail = the raw
 *                    value) -> one CommandAck
 *   SetTargets    -> rm_core_set_targets() -> one CommandAck (opcode 64)
 *   Measurements  -> rm_core_on_measurement() per slot, only when the slot's Seq is the drive
 *                    frame that carried that channel's measured segment (else STALE_MEASUREMENT,
 *                    counted, never acted on); the core refuses what it did not ask for
 *                    (UNEXPECTED_MEASUREMENT, counted); problems -> NodeError
 * Faults of the core (rm_core_faults) -> one NodeError per poll that finds new ones: Code = the
 *   latest cause (MEASUREMENTS_STOPPED when measurements stopped), Channel = the channel when
 *   one faulted (else CHANNEL_NONE), Detail = how many faulted since the last report.
 * Malformed frames (wrong length, count outside 1..slots, channel out of range, reserved
 * opcode) are answered with a negative CommandAck (if the frame's seq is readable) or a
 * NodeError, and change nothing.
 * Transmit (rm_can_poll_tx, one frame per call, highest priority first):
 *   CommandAck / NodeError (queued by the receive side), Heartbeat when due (every 100 ms),
 *   DriveSegments (from rm_core_tick(): up to 15 segments per frame, one slew per frame),
 *   ChannelStatus (the channels the core reports, rm_core_pop_status(): iteration completed,
 *   stopped, QUERY; up to 7 per frame). Drive and status frames alternate when both are waiting.
 * Drive packing: the glue keeps up to RM_CAN_SEG_BUF segments. When fewer than a frame's 15
 *   are left it ticks the core for as many as fit (never more: back-pressure) and appends them
 *   after the ones left, ordered so that the Measure = 1 segments of the batch are contiguous
 *   and start on a frame boundary where possible (the plant answers each DriveSegments frame's
 *   measured segments with one Measurements frame: contiguous = full answers). A channel has
 *   at most one segment in a batch (apart from an abort ramp before its reset), and segments
 *   left from an earlier batch always go first, so each channel's segments keep their order.
 *   A partial frame (the core has nothing more due) waits for the segments of a later tick
 *   for at most RM_CAN_DRIVE_HOLD_US, and only while other channels are active and one has
 *   its next segment due within that wait (rm_core_next_due); a lone channel, slow ramps,
 *   abort ramps and the shutdown are never held.
 * Status packing: a ChannelStatus frame goes out when 7 statuses are waiting, when the oldest
 *   has waited RM_CAN_STATUS_HOLD_US, when no channel is active any more, or at shutdown; a
 *   channel's slot carries its latest status (coalesced).
 * Back-pressure: the core is ticked only for the room left in the segment buffer, so a port
 *   that cannot send simply stops calling rm_can_poll_tx and no segment is lost.
 * Shutdown: rm_can_shutdown() aborts every channel (ramp to 0 V); rm_can_stopped() says when
 * every channel's last drive segment was 0 V and nothing is left to send. */
#ifndef REMNANT_CAN_GLUE_H
#define REMNANT_CAN_GLUE_H

#include <stddef.h>
#include <stdint.h>

#include "remnant/can/cmac.h"
#include "remnant/can/frame.h"
#include "remnant/core.h"

#ifdef __cplusplus
extern "C" {
#endif

#define RM_CAN_HEARTBEAT_US ((uint32_t)RM_WIRE_HEARTBEAT_MS * 1000U)
#ifndef RM_CAN_TXQ_LEN
#define RM_CAN_TXQ_LEN 32U /* queued CommandAck / NodeError frames */
#endif
#ifndef RM_CAN_SEG_BUF
#define RM_CAN_SEG_BUF 120U /* drive segments taken from the core, not yet sent (8 frames) */
#endif
#ifndef RM_CAN_DRIVE_HOLD_US
#define RM_CAN_DRIVE_HOLD_US 500U /* longest wait of a partial DriveSegments frame for more */
#endif
#ifndef RM_CAN_STATUS_HOLD_US
#define RM_CAN_STATUS_HOLD_US 5000U /* longest wait of a status for a fuller ChannelStatus frame */
#endif
/* Room the ack/error queue needs before the next received frame may be handled
 * (rm_can_rx_ready): one NodeError per Measurements slot, or one CommandAck. */
#define RM_CAN_RX_ROOM ((unsigned)RM_WIRE_MEASUREMENTS_SLOTS)

/* Error codes added by the glue (negated on the wire like the core's RM_ERR_*; tied to the
 * schema's RM_WIRE_ERROR_* in src/queue.c). */
enum {
    RM_CAN_ERR_BAD_LENGTH = 32,
    RM_CAN_ERR_BAD_COUNT = 33,
    RM_CAN_ERR_TX_OVERFLOW = 34,
    RM_CAN_ERR_UNEXPECTED_MEASUREMENT = 35,
    RM_CAN_ERR_SENSOR_LOST = 36,
    RM_CAN_ERR_MEASUREMENT_TIMEOUT = 37,
    RM_CAN_ERR_STALE_MEASUREMENT = 38,
    RM_CAN_ERR_DUPLICATE_NODE = 39,
    RM_CAN_ERR_RX_OVERFLOW = 40,
    RM_CAN_ERR_NOT_AUTHENTICATED = 41,
    RM_CAN_ERR_BAD_MAC = 42,
    RM_CAN_ERR_REPLAYED = 43
};

#define RM_CAN_RX_IDS 6U /* identifiers a node receives (rm_can_rx_ids) */

/* The messages, for the identifier layout (rm_can_set_bases). */
enum {
    RM_CAN_MSG_NODE_COMMAND,
    RM_CAN_MSG_COMMAND_ACK,
    RM_CAN_MSG_SET_TARGETS,
    RM_CAN_MSG_SECURED_COMMAND,
    RM_CAN_MSG_SECURED_TARGETS,
    RM_CAN_MSG_DRIVE_SEGMENTS,
    RM_CAN_MSG_MEASUREMENTS,
    RM_CAN_MSG_CHANNEL_STATUS,
    RM_CAN_MSG_NODE_ERROR,
    RM_CAN_MSG_HEARTBEAT,
    RM_CAN_MSGS
};
#ifndef RM_CAN_DUPLICATE_HOLD_US
#define RM_CAN_DUPLICATE_HOLD_US 3000000U /* refuse to drive this long after a duplicate's heartbeat */
#endif

/* Heartbeat.State (tied to RM_WIRE_NODE_STATE_* in src/tx.c) */
enum { RM_CAN_NODE_IDLE = 0, RM_CAN_NODE_RUNNING = 1, RM_CAN_NODE_ABORTING = 2, RM_CAN_NODE_FAULT = 3 };

typedef struct rm_can_counters {
    uint32_t rx_frames;       /* frames addressed to this node */
    uint32_t rx_ignored;      /* frames for other nodes / other messages */
    uint32_t rx_malformed;    /* rejected: length, count, channel, opcode */
    uint32_t tx_frames;       /* frames handed out by rm_can_poll_tx */
    uint32_t tx_segments;     /* drive segments handed out */
    uint32_t dropped;         /* ack/error frames lost to a full queue + drops the port reported */
    uint32_t rx_unexpected;   /* measurements no channel asked for (never acted on) */
    uint32_t rx_stale;        /* measurements whose Seq is not the drive frame that asked for them */
    uint32_t duplicates;      /* times another sender was seen using this node's number */
    uint32_t rx_unauthenticated; /* refused: no / bad MAC, replayed freshness */
} rm_can_counters_t;

/* A wait for a fuller frame: since when (valid while on). */
typedef struct rm_can_hold {
    uint32_t since;
    uint8_t on;
} rm_can_hold_t;

/* The glue's state: the caller owns it (static storage: ~3.8 kB + 5 bytes per channel);
 * read it only through the functions below, its layout may change. */
typedef struct rm_can_glue {
    uint8_t node;
    uint16_t channels;
    /* time */
    uint32_t last_now;
    uint64_t uptime_us;
    uint32_t next_heartbeat;
    /* ack / error queue (ring) */
    rm_can_frame_t q[RM_CAN_TXQ_LEN];
    uint8_t q_head, q_len;
    uint32_t overflow_unreported; /* drops not yet reported by a TX_OVERFLOW NodeError */
    /* segments taken from the core, not yet sent: seg[0 .. seg_len), in the order taken */
    rm_segment_t seg[RM_CAN_SEG_BUF];
    uint16_t seg_len;
    rm_can_hold_t hold_drive;     /* a partial DriveSegments frame held back */
    rm_can_hold_t hold_meas;      /* measured segments left for a later frame */
    rm_can_hold_t hold_status;    /* a partial ChannelStatus frame held back */
    uint8_t drive_seq;
    uint8_t core_idle;            /* last rm_core_tick() returned no segment */
    uint8_t prefer_status;        /* fairness between drive and status frames */
    uint8_t shutting_down;
    int32_t v_last[RM_MAX_CHANNELS]; /* last voltage sent to each channel, Q20.11 */
    uint8_t meas_seq[RM_MAX_CHANNELS];  /* Seq of the drive frame that carried the channel's
                                         * measured segment (valid while its meas_asked bit is set) */
    uint32_t meas_asked[(RM_MAX_CHANNELS + 31) / 32]; /* a measurement is awaited, per channel */
    uint32_t faults_seen;         /* rm_core_faults().count already reported */
    uint32_t dup_seen;            /* last heartbeat with our identifier from another sender */
    uint8_t dup_on;               /* dup_seen is valid */
    uint8_t auth_on;              /* a key is set: moving commands must be authenticated */
    uint16_t bases[RM_CAN_MSGS];  /* identifier base of each message on this bus (ids.c) */
    uint32_t freshness;           /* the last accepted Freshness of a secured frame */
    rm_cmac_key_t key;
    uint32_t stops_seen;          /* rm_core_faults().stops already reported */
    rm_can_counters_t count;
} rm_can_glue_t;

/* Set up for node 0..15 with `channels` channels (1..RM_MAX_CHANNELS, as the core was
 * initialized with). The first heartbeat is due at once. */
int rm_can_glue_init(rm_can_glue_t *g, uint8_t node, uint16_t channels, uint32_t now_us);

/* The identifiers this node receives (for hardware / kernel filters): writes up to cap ids
 * (NodeCommand, SetTargets, Measurements, Heartbeat of this node: its own heartbeat from
 * another sender means a duplicate node number, SecuredCommand, SecuredTargets) and returns
 * how many (RM_CAN_RX_IDS). */
size_t rm_can_rx_ids(const rm_can_glue_t *g, uint32_t *ids, size_t cap);

/* One received frame (any id: frames not addressed to this node are ignored, returning 0).
 * Returns 0 when handled, or the negated error that was reported for it. */
int rm_can_handle_frame(rm_can_glue_t *g, rm_core_t *core, uint32_t now_us, uint32_t id,
                        const uint8_t *data, uint8_t len);

/* The next frame to send: 1 and *out filled, or 0 when there is nothing to send now. */
int rm_can_poll_tx(rm_can_glue_t *g, rm_core_t *core, uint32_t now_us, rm_can_frame_t *out);

/* 1 when the next received frame can be handled without losing an answer: the ack/error
 * queue has room for the most one frame can produce (RM_CAN_RX_ROOM). A port that can leave
 * frames in its receive buffer (SocketCAN: stop reading) waits until rm_can_poll_tx has made
 * room; frames handled anyway are answered as far as the queue allows, the rest counted and
 * reported (TX_OVERFLOW NodeError, Heartbeat.FramesDropped). */
int rm_can_rx_ready(const rm_can_glue_t *g);

/* The identifier layout: bases[RM_CAN_MSG_*] (ID = base + node; each a multiple of 16, at most
 * 0x7F0, all different, else -RM_ERR_INVALID_ARGUMENT and nothing changes). Default: the
 * schema's (protocol v2, what the host tools speak). rm_can_bases_canopen() is a layout clear of
 * CANopen's predefined identifiers (NodeError 0x010, commands 0x020-0x06F, drive 0x680,
 * measurements 0x690, status 0x6A0, heartbeat 0x780), NodeError above all routine traffic;
 * a host on it needs the same bases (the DBC lists the schema's). Call before rm_can_rx_ids. */
int rm_can_set_bases(rm_can_glue_t *g, const uint16_t *bases);
const uint16_t *rm_can_bases_schema(void);
const uint16_t *rm_can_bases_canopen(void);

/* The node's command key (16 bytes, AES-128), or NULL: authentication off (the default). With a
 * key, NodeCommand / SetTargets that move the mirror (everything but QUERY, GET_PARAM, STOP,
 * ABORT) are refused with NOT_AUTHENTICATED and must come as SecuredCommand / SecuredTargets:
 * Mac = the first 4 bytes of AES-CMAC(key, id as 2 bytes little endian + the frame packed with
 * Mac = 0), Freshness above the last accepted one (else REPLAYED; a bad MAC: BAD_MAC). The
 * freshness starts at 0 with the key (a port that persists it across restarts stops replays of
 * frames recorded before). Without a key secured frames are refused (BAD_MAC). */
void rm_can_set_key(rm_can_glue_t *g, const uint8_t *key);

/* The last accepted Freshness (for a port to persist), and its restore after a restart (never
 * moves it backwards): frames recorded before the restart stay replays. */
uint32_t rm_can_freshness(const rm_can_glue_t *g);
void rm_can_restore_freshness(rm_can_glue_t *g, uint32_t freshness);

/* 1 while another node with this node's number was heard within RM_CAN_DUPLICATE_HOLD_US: every
 * channel was aborted on the first of its heartbeats (DUPLICATE_NODE NodeError, Detail = the
 * identifier), commands that move the mirror and SetTargets are refused with DUPLICATE_NODE,
 * the heartbeat reports FAULT. */
int rm_can_duplicate(const rm_can_glue_t *g);

/* The glue's counters (a copy), e.g. for a port's diagnostics. */
void rm_can_get_counters(const rm_can_glue_t *g, rm_can_counters_t *out);

/* The port could not send n frames it had taken (counted into Heartbeat.FramesDropped). */
void rm_can_note_dropped(rm_can_glue_t *g, uint32_t n);

/* The port's receiver lost n frames (kernel / controller queue full): counted into
 * Heartbeat.FramesDropped and reported by an RX_OVERFLOW NodeError (Detail = n). */
void rm_can_note_rx_dropped(rm_can_glue_t *g, uint32_t n);

/* Begin the shutdown: ABORT every channel (ramp to 0 V); the heartbeat reports ABORTING. */
int rm_can_shutdown(rm_can_glue_t *g, rm_core_t *core, uint32_t now_us);

/* 1 once, after rm_can_shutdown, every channel's last drive segment was 0 V and nothing is
 * queued (call rm_can_poll_tx until it returns 0 first). */
int rm_can_stopped(const rm_can_glue_t *g);

#ifdef __cplusplus
}
#endif
#endif
