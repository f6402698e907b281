/* remnant port contract: what a port (Linux SocketCAN, an MCU with a CAN FD controller) must
 * provide around the portable core (firmware/core) and CAN glue (firmware/can), what it may
 * call, from which context, and how time is handed in.
 *
 * Model (CANopenNode's CO_driver_target.h: the target supplies the driver; lely-core: the
 * library never reads a clock, time is an argument): core and glue are passive C11 objects
 * (rm_core_t, rm_can_glue_t, static storage owned by the port); they do no I/O, allocate
 * nothing, read no clock and keep no globals. The port moves frames and time.
 *
 * ---- Context rules
 *  * Every rm_core_* and rm_can_* call is made from ONE context, the main loop (or one RTOS
 *    task). Nothing in the core or glue is reentrant or interrupt safe.
 *  * An interrupt handler (CAN receive, CAN transmit-complete, timer) may only: copy the
 *    received frame (id, len, data) into a port-owned queue for the main loop, note that the
 *    transmitter has room, or set a "tick" flag. The main loop drains that queue into
 *    rm_can_handle_frame(). A port whose receive queue overflows counts the lost frames and
 *    reports them with rm_can_note_dropped() (Heartbeat.FramesDropped).
 *
 * ---- Time
 *  * now_us: a monotonic microsecond counter, uint32_t, wrapping every 71.6 minutes; every
 *    rm_core_* / rm_can_* call that takes `now_us` gets the current value (the glue and core
 *    compare times by unsigned difference, so the wrap is harmless; time never runs backwards).
 *  * Call rm_can_poll_tx() until it returns 0 (or the transmitter is full) after every received
 *    frame and at least every RM_PORT_MAX_POLL_US; rm_can_poll_tx ticks the core
 *    (rm_core_tick) for as many segments as the glue has room for, so there is no separate tick.
 *  * Sleeping: after a pass with nothing to send, the port may sleep until the earliest of
 *    (a) a received frame, (b) now + rm_core_next_due(core, now) (the next drive segment of a
 *    channel in the middle of its drive; UINT32_MAX = none), (c) the next heartbeat, at most
 *    RM_CAN_HEARTBEAT_US (RM_WIRE_HEARTBEAT_MS) after the last one, (d) RM_PORT_MAX_POLL_US
 *    (partial frames are held at most RM_CAN_DRIVE_HOLD_US / RM_CAN_STATUS_HOLD_US and the
 *    measurement timeout is counted in these calls). Polling more often is always allowed.
 *
 * ---- Sending
 *  * Every frame rm_can_poll_tx() hands out is CAN FD with bit-rate switch (frame.fd = 1),
 *    11-bit identifier, len bytes (a valid FD length). Nominal / data bit rate:
 *    RM_WIRE_NOMINAL_BITRATE / RM_WIRE_DATA_BITRATE.
 *  * A frame taken from rm_can_poll_tx() must be sent, in order: when the controller is full,
 *    keep the frame and stop polling until it has room (back-pressure: the glue then stops
 *    taking segments from the core, nothing is lost). A frame that cannot be sent at all
 *    (bus off) is counted with rm_can_note_dropped().
 *
 * ---- Receiving
 *  * Filters: accept exactly the identifiers rm_can_rx_ids() returns (NodeCommand, SetTargets,
 *    Measurements of this node); other frames are ignored by the glue anyway.
 *  * Before handling a frame, rm_can_rx_ready() says whether the glue's answer queue has room
 *    for everything that frame can produce; when it says 0, leave frames in the port's queue
 *    (or the controller's FIFO) and send first.
 *
 * ---- The main loop
 *  rm_port_service() (firmware/port/service.c, below) is one pass of it, written once on the
 *  rm_port_* functions: a bare-metal or RTOS port calls it, then rm_port_sleep_us(
 *  rm_port_service_idle_us()), and acts on what it returns. A port with an event loop of its
 *  own (firmware/port/linux: epoll) follows the rules above in its own form.
 *
 * ---- Start and stop
 *  rm_core_init (with the table), rm_can_glue_init (node 0..RM_CAN_MAX_NODE), rm_can_rx_ids ->
 *  filters, then the main loop. To stop (a shutdown request, loss of power warning):
 *  rm_can_shutdown() once, keep the loop running until rm_can_stopped() (every channel's last
 *  drive segment was 0 V, nothing left to send), then switch the amplifiers off.
 *
 * ---- High voltage
 *  The node's drive leaves as DriveSegments frames (amplifiers and plant on the bus). A port
 *  that drives amplifiers itself decodes its own DriveSegments frames (rm_wire_drive_segments_
 *  unpack; volts = rm_volt_from_afrac(voltage, A_max)) and applies them with rm_port_amp_ramp()
 *  in order per channel; a segment with measure = 1 is answered, once applied, with the
 *  channel's remnant through rm_can_handle_frame() as a Measurements frame. Never output a
 *  voltage beyond +-A_max (the glue never asks for one).
 *
 * ---- Persistent state
 *  The Everett table (a blob of RM_TABLE_BLOB_BYTES, 4-byte aligned, validated by
 *  rm_table_from_blob): flash, a file, or the built-in uniform default (rm_table_build_uniform).
 *  The configuration (targets, laws, writable parameters, the engaged channels: rm_core_engaged,
 *  the command counter: rm_can_freshness) may be kept too, so a restart does not lose the shape:
 *  the Linux port writes it to `--state FILE` (firmware/port/linux/state.c, text); an MCU port
 *  provides the flash hook rm_port_state_write / rm_port_state_read below (optional: a port
 *  without it starts every channel IDLE). After a restart the port applies it through
 *  rm_core_command (SET_PARAM, SELECT_LAW), rm_core_set_targets, rm_can_restore_freshness, then
 *  rm_core_restore for every engaged channel: a measurement only, no pulse; only channels
 *  outside tol re-engage. Write when it changed, never from an interrupt, atomically (two flash
 *  slots with a sequence number and a CRC: the newest valid one is read). The key itself is
 *  provisioned with the node's configuration, never sent over the bus. */
#ifndef REMNANT_PORT_H
#define REMNANT_PORT_H

#include <stddef.h>
#include <stdint.h>

#include "remnant/can/glue.h"
#include "remnant/core.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Longest gap between two rm_can_poll_tx passes (partial-frame holds, timeouts). */
#define RM_PORT_MAX_POLL_US 1000U

/* rm_port_can_send results */
#define RM_PORT_SENT 0
#define RM_PORT_BUSY 1 /* transmitter full: keep the frame, try again later */

/* ---- What a port provides (the template port, firmware/port/template, stubs every one) */

/* The monotonic microsecond clock (wraps at 2^32). */
uint32_t rm_port_now_us(void);

/* Bring the CAN FD controller up (RM_WIRE_NOMINAL_BITRATE / RM_WIRE_DATA_BITRATE, BRS) with
 * acceptance filters for exactly ids[0 .. n). 0, or a negative port error. */
int rm_port_can_open(const uint32_t *ids, size_t n);

/* Hand one frame to the controller as CAN FD with bit-rate switch: RM_PORT_SENT, RM_PORT_BUSY,
 * or a negative error (the frame is lost: counted with rm_can_note_dropped). */
int rm_port_can_send(const rm_can_frame_t *frame);

/* The next frame the receive interrupt queued: 1 with *frame filled, 0 if none. */
int rm_port_can_receive(rm_can_frame_t *frame);

/* Frames the receive queue lost since the last call (reported with rm_can_note_dropped). */
uint32_t rm_port_rx_lost(void);

/* The table blob in persistent storage (4-byte aligned), or NULL (use the built-in default). */
const uint8_t *rm_port_table_blob(size_t *len);

/* Local amplifiers only (RM_PORT_HAS_AMPLIFIERS): ramp `channel` to volt_q11 (Q20.11, within
 * +-A_max) at slew V/ms. 0, or a negative error. */
int rm_port_amp_ramp(uint16_t channel, int32_t volt_q11, uint16_t slew_v_per_ms);

/* Optional flash hook (RM_PORT_HAS_STATE): store len bytes of state atomically (0, or a negative
 * error; the previous copy stays valid until the new one is complete), and read the newest
 * valid copy into buf (its length, 0 if none, or a negative error). */
int rm_port_state_write(const uint8_t *data, size_t len);
long rm_port_state_read(uint8_t *buf, size_t cap);

/* 1 once a shutdown was requested (signal, switch, supervisor). */
int rm_port_stop_requested(void);

/* Wait for an event (a received frame, the transmitter's room) or until now + us. */
void rm_port_sleep_us(uint32_t us);

/* ---- What a port may call (firmware/port/service.c: compile it with the port) */

/* rm_port_service results */
#define RM_PORT_RUNNING 0
#define RM_PORT_STOPPED 1   /* shut down: every channel at 0 V, nothing left to send */
#define RM_PORT_STOP_LATE 2 /* the ramp-down took longer than stop_grace_us */

/* The main loop's state; the port fills in the first five fields, the rest starts at 0
 * (static storage or a designated initialiser). */
typedef struct rm_port_service {
    rm_core_t *core;
    rm_can_glue_t *glue;
    uint32_t stop_grace_us; /* after rm_can_shutdown: RM_PORT_STOP_LATE once this has passed */
    /* Optional (NULL: none). Frames made on the node itself (local sensors' Measurements, with
     * the node's identifier), handled like received ones: 1 with *frame filled, 0 if none. */
    int (*local_rx)(uint32_t now_us, rm_can_frame_t *frame);
    /* Optional (NULL: none). Sees every frame as it is taken from the glue, once, before it
     * is sent (local amplifiers apply their DriveSegments here). */
    void (*on_take)(const rm_can_frame_t *frame, uint32_t now_us);
    rm_can_frame_t tx; /* taken from the glue, not yet sent (have_tx) */
    int have_tx;
    int stopping;
    uint32_t stop_at;
} rm_port_service_t;

/* One pass of the main loop at now_us (rm_port_now_us()): a stop request
 * (rm_port_stop_requested) -> rm_can_shutdown once; rm_port_rx_lost -> rm_can_note_dropped;
 * local_rx, then rm_port_can_receive, into rm_can_handle_frame while rm_can_rx_ready; then
 * rm_can_poll_tx -> on_take -> rm_port_can_send until the glue has nothing more or
 * RM_PORT_BUSY (the frame is kept for the next pass; a negative result is counted with
 * rm_can_note_dropped). RM_PORT_RUNNING; RM_PORT_STOPPED after the shutdown once
 * rm_can_stopped and the last frame is sent (switch the amplifiers off); RM_PORT_STOP_LATE
 * while it has not stopped stop_grace_us after the request (cut the HV supply). */
int rm_port_service(rm_port_service_t *s, uint32_t now_us);

/* How long the port may sleep after a pass: until the next drive segment is due
 * (rm_core_next_due), at most RM_PORT_MAX_POLL_US. */
uint32_t rm_port_service_idle_us(const rm_port_service_t *s, uint32_t now_us);

#ifdef __cplusplus
}
#endif
#endif
