/* remnant template port: a blank port to copy for a new target (see README.md and
 * firmware/port/include/remnant/port.h for the contract). Every rm_port_* function is a stub
 * that says what to fill in; main() is the complete main-loop skeleton and needs no change
 * beyond the node configuration below. It builds in CI and runs to completion on the host with
 * the stubs (a fake clock, no bus, a stop request after a few simulated seconds). */
#include <stddef.h>
#include <stdint.h>

#include "remnant/port.h"

/* ---- node configuration: FILL IN (or read from option bytes / DIP switches) */
#define PORT_NODE 0U       /* 0..RM_CAN_MAX_NODE: the low bits of every identifier */
#define PORT_CHANNELS 16U  /* 1..RM_MAX_CHANNELS */
#define PORT_AMPLIFIERS 4U /* amplifiers shared by the channels */
#define PORT_DEFAULT_A_MAX_V 400 /* built-in table when rm_port_table_blob() has none */
#define PORT_STOP_GRACE_US 5000000U /* give up the ramp-down after 5 s */

/* Core, glue and table live in static storage (no heap); the core is the large one. */
static rm_core_t g_core;
static rm_can_glue_t g_glue;
static _Alignas(4) uint8_t g_builtin_table[RM_TABLE_BLOB_BYTES];

/* ---------------------------------------------------------------- stubs: FILL IN */
static uint32_t g_fake_us; /* stub clock: delete with the stubs */

uint32_t rm_port_now_us(void)
{
    /* FILL IN: a free-running 32-bit microsecond timer (e.g. a 1 MHz TIM counter, or a
     * 64-bit cycle counter divided down). Must be monotonic; wrapping at 2^32 is fine.
     * Stub: advances 100 us per call. */
    g_fake_us += 100U;
    return g_fake_us;
}

int rm_port_can_open(const uint32_t *ids, size_t n)
{
    /* FILL IN: CAN FD mode with bit-rate switch, RM_WIRE_NOMINAL_BITRATE arbitration and
     * RM_WIRE_DATA_BITRATE data phase (with the transceiver's delay compensation), standard
     * 11-bit acceptance filters for exactly ids[0 .. n), receive interrupt on. */
    (void)ids;
    (void)n;
    return 0;
}

int rm_port_can_send(const rm_can_frame_t *frame)
{
    /* FILL IN: put frame->id (11 bit), frame->len, frame->data into a free TX mailbox / FIFO
     * element as an FD frame with BRS (frame->fd is always 1). Return RM_PORT_BUSY when every
     * element is full (the main loop keeps the frame and retries), a negative value when the
     * frame cannot be sent at all (bus off). Stub: the frame is discarded. */
    (void)frame;
    return RM_PORT_SENT;
}

int rm_port_can_receive(rm_can_frame_t *frame)
{
    /* FILL IN: pop one frame from the queue the CAN receive interrupt fills (the interrupt only
     * copies id, len and data; it never calls the glue). Return 1 with *frame filled, 0 when
     * the queue is empty. Stub: no bus, nothing received. */
    (void)frame;
    return 0;
}

uint32_t rm_port_rx_lost(void)
{
    /* FILL IN: frames the receive interrupt had to drop (queue full, controller overrun)
     * since the last call, then reset that count. */
    return 0;
}

const uint8_t *rm_port_table_blob(size_t *len)
{
    /* FILL IN: the Everett table blob written by `remnant table build -o table.bin`, stored in
     * flash (4-byte aligned, RM_TABLE_BLOB_BYTES long): set *len and return its address.
     * NULL = use the built-in uniform table. */
    *len = 0;
    return NULL;
}

int rm_port_state_write(const uint8_t *data, size_t len)
{
    /* FILL IN (optional, port.h "Persistent state"): two flash slots, sequence number + CRC.
     * The template keeps nothing. */
    (void)data;
    (void)len;
    return 0;
}

long rm_port_state_read(uint8_t *buf, size_t cap)
{
    (void)buf;
    (void)cap;
    return 0; /* no stored state: every channel starts IDLE */
}

int rm_port_amp_ramp(uint16_t channel, int32_t volt_q11, uint16_t slew_v_per_ms)
{
    /* FILL IN only if this node drives its amplifiers itself (otherwise DriveSegments go over
     * the bus to them): start a ramp of the channel's DAC to volt_q11 / 2048 V at
     * slew_v_per_ms. Clamp to +-A_max in hardware as a second line of defence. */
    (void)channel;
    (void)volt_q11;
    (void)slew_v_per_ms;
    return 0;
}

int rm_port_stop_requested(void)
{
    /* FILL IN: 1 once a shutdown was requested (supervisor, power-fail warning, a switch).
     * Stub: after 3 simulated seconds, so the template runs to completion. */
    return g_fake_us > 3000000U;
}

void rm_port_sleep_us(uint32_t us)
{
    /* FILL IN: sleep (WFI with a timer compare at now + us) until then or an interrupt (a
     * received frame, a free TX element). Returning at once is always correct. */
    (void)us;
}

/* ---------------------------------------------------------------- main loop (keep) */
static int load_table(rm_table_t *table)
{
    size_t len = 0;
    const uint8_t *blob = rm_port_table_blob(&len);
    if (blob != NULL) {
        return rm_table_from_blob(blob, len, table);
    }
    return rm_table_build_uniform(g_builtin_table, sizeof g_builtin_table,
                                  PORT_DEFAULT_A_MAX_V * RM_VOLT_ONE, table);
}

static int start(rm_table_t *table)
{
    rm_core_config_t cfg;
    uint32_t ids[RM_CAN_RX_IDS];
    int r = load_table(table);
    if (r != 0) {
        return r;
    }
    rm_core_config_default(&cfg);
    cfg.table = table;
    cfg.channels = PORT_CHANNELS;
    cfg.n_amp = PORT_AMPLIFIERS;
    if ((r = rm_core_init(&g_core, &cfg)) != 0 ||
        (r = rm_can_glue_init(&g_glue, PORT_NODE, PORT_CHANNELS, rm_port_now_us())) != 0) {
        return r;
    }
    return rm_port_can_open(ids, rm_can_rx_ids(&g_glue, ids, sizeof ids / sizeof ids[0]));
}

int main(void)
{
    static rm_table_t table; /* the core keeps a pointer to it */
    static rm_port_service_t loop = {.core = &g_core, .glue = &g_glue, .stop_grace_us = PORT_STOP_GRACE_US};

    if (start(&table) != 0) {
        return 1; /* FILL IN: signal the fault (LED, error register) and keep the HV off */
    }
    for (;;) {
        const uint32_t now = rm_port_now_us();
        const int r = rm_port_service(&loop, now);
        if (r == RM_PORT_STOPPED) {
            return 0; /* FILL IN: switch the amplifiers off; every channel is at 0 V */
        }
        if (r == RM_PORT_STOP_LATE) {
            return 1; /* FILL IN: the ramp-down did not finish: cut the HV supply */
        }
        rm_port_sleep_us(rm_port_service_idle_us(&loop, now));
    }
}
