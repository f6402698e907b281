/* STM32H7 FDCAN port: the port contract (remnant/port.h) on FDCAN1, TIM2 and the board hooks
 * of port_hw.h (the only file that touches hardware).
 * FDCAN1 message RAM (words from FDCAN1's region start; FDCAN2, if used, starts after
 * PORT_RAM_WORDS): standard filters (one dual-id element per rm_can_rx_ids() id), receive
 * FIFO 0 (32 elements of 64 bytes), transmit FIFO (16 elements of 64 bytes). Every frame is
 * sent as FD with bit-rate switch. The receive interrupt only copies frames into a ring. */
#include <string.h>

#include "port_hw.h"
#include "port_stm32h7.h"

#define PORT_FILTERS 8U
#define PORT_RXF0_ELEMS 32U
#define PORT_TXF_ELEMS 16U
#define PORT_ELEM_WORDS 18U /* 2 header words + 64 data bytes */
#define PORT_RAM_FILTERS 0U
#define PORT_RAM_RXF0 (PORT_RAM_FILTERS + PORT_FILTERS)
#define PORT_RAM_TXF (PORT_RAM_RXF0 + PORT_RXF0_ELEMS * PORT_ELEM_WORDS)
#define PORT_RAM_WORDS (PORT_RAM_TXF + PORT_TXF_ELEMS * PORT_ELEM_WORDS)
_Static_assert(PORT_RAM_WORDS <= PORT_HW_FDCAN_RAM_WORDS, "FDCAN message RAM layout too large");

/* Bit timing from the kernel clock, prescaler 1: nominal sample point 80 %, data 75 %,
 * transmitter delay compensation at the data sample point. */
#define PORT_NOM_TQ (PORT_HW_FDCAN_KERNEL_HZ / RM_WIRE_NOMINAL_BITRATE)
#define PORT_NOM_SEG2 (PORT_NOM_TQ / 5U)
#define PORT_NOM_SEG1 (PORT_NOM_TQ - 1U - PORT_NOM_SEG2)
#define PORT_DAT_TQ (PORT_HW_FDCAN_KERNEL_HZ / RM_WIRE_DATA_BITRATE)
#define PORT_DAT_SEG2 (PORT_DAT_TQ / 4U)
#define PORT_DAT_SEG1 (PORT_DAT_TQ - 1U - PORT_DAT_SEG2)
_Static_assert(PORT_HW_FDCAN_KERNEL_HZ % RM_WIRE_NOMINAL_BITRATE == 0U &&
                   PORT_HW_FDCAN_KERNEL_HZ % RM_WIRE_DATA_BITRATE == 0U,
               "FDCAN kernel clock must be a multiple of both bit rates");
_Static_assert(PORT_NOM_SEG1 >= 2U && PORT_NOM_SEG1 <= 256U && PORT_NOM_SEG2 >= 2U && PORT_NOM_SEG2 <= 128U,
               "nominal bit timing out of the NBTP range");
_Static_assert(PORT_DAT_SEG1 >= 1U && PORT_DAT_SEG1 <= 32U && PORT_DAT_SEG2 >= 1U && PORT_DAT_SEG2 <= 16U,
               "data bit timing out of the DBTP range");

/* ---------------------------------------------------------------- receive ring (IRQ -> main) */
#define PORT_RX_RING 32U /* power of two; FIFO 0 buffers 32 more */
static rm_can_frame_t g_rx[PORT_RX_RING];
static volatile uint32_t g_rx_head; /* written by the interrupt only */
static volatile uint32_t g_rx_tail; /* written by the main loop only */
static volatile uint32_t g_rx_lost; /* interrupt: ++, main loop: read and subtract */
static uint32_t g_rx_lost_reported;

static const uint8_t k_dlc_len[16] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};

static uint32_t len_to_dlc(uint8_t len)
{
    uint32_t dlc = 0;
    while (dlc < 15U && k_dlc_len[dlc] < len) {
        dlc++;
    }
    return dlc;
}

void FDCAN1_IT0_IRQHandler(void);
void FDCAN1_IT0_IRQHandler(void)
{
    const uint32_t ir = port_hw_fdcan_read(PORT_HW_FDCAN_IR);
    port_hw_fdcan_write(PORT_HW_FDCAN_IR, ir & (PORT_HW_IR_RF0N | PORT_HW_IR_RF0L)); /* w1c */
    if ((ir & PORT_HW_IR_RF0L) != 0U) {
        g_rx_lost = g_rx_lost + 1U; /* the FIFO overran: at least one frame lost */
    }
    for (;;) {
        const uint32_t s = port_hw_fdcan_read(PORT_HW_FDCAN_RXF0S);
        if ((s & 0x7FU) == 0U) {
            break; /* fill level 0 */
        }
        const uint32_t gi = (s >> 8) & 0x3FU;
        const uint32_t e = PORT_RAM_RXF0 + gi * PORT_ELEM_WORDS;
        const uint32_t r0 = port_hw_ram_read(e);
        const uint32_t r1 = port_hw_ram_read(e + 1U);
        const uint32_t head = g_rx_head;
        if (head - g_rx_tail < PORT_RX_RING && (r0 & (1U << 30)) == 0U) { /* room, standard id */
            rm_can_frame_t *f = &g_rx[head % PORT_RX_RING];
            f->id = (r0 >> 18) & 0x7FFU;
            f->len = k_dlc_len[(r1 >> 16) & 0xFU];
            f->fd = (uint8_t)((r1 >> 21) & 1U);
            for (uint32_t w = 0; w < (f->len + 3U) / 4U; w++) {
                const uint32_t d = port_hw_ram_read(e + 2U + w);
                memcpy(&f->data[4U * w], &d, 4U); /* little endian, as the message RAM */
            }
            port_hw_barrier();
            g_rx_head = head + 1U;
        } else {
            g_rx_lost = g_rx_lost + 1U;
        }
        port_hw_fdcan_write(PORT_HW_FDCAN_RXF0A, gi);
    }
}

/* ---------------------------------------------------------------- the port contract */
void port_init(void)
{
    port_hw_board_init();
    port_hw_timer_init();
}

uint32_t rm_port_now_us(void) { return port_hw_timer_us(); }

int rm_port_can_open(const uint32_t *ids, size_t n)
{
    if (n > PORT_FILTERS) {
        return -1;
    }
    port_hw_fdcan_clock_on();
    port_hw_fdcan_config_mode(1);
    port_hw_fdcan_write(PORT_HW_FDCAN_CCCR,
                        port_hw_fdcan_read(PORT_HW_FDCAN_CCCR) | PORT_HW_CCCR_FDOE | PORT_HW_CCCR_BRSE);
    port_hw_fdcan_write(PORT_HW_FDCAN_NBTP, ((PORT_NOM_SEG2 - 1U) << 25) | ((PORT_NOM_SEG1 - 1U) << 8) |
                                                (PORT_NOM_SEG2 - 1U));
    port_hw_fdcan_write(PORT_HW_FDCAN_DBTP, (1U << 23) /* TDC */ | ((PORT_DAT_SEG1 - 1U) << 8) |
                                                ((PORT_DAT_SEG2 - 1U) << 4) | (PORT_DAT_SEG2 - 1U));
    port_hw_fdcan_write(PORT_HW_FDCAN_TDCR, (PORT_DAT_SEG1 + 1U) << 8); /* TDCO */
    /* filters: dual-id elements (SFT = 01) storing into FIFO 0 (SFEC = 001); others rejected */
    for (size_t i = 0; i < n; i++) {
        const uint32_t id = ids[i] & 0x7FFU;
        port_hw_ram_write(PORT_RAM_FILTERS + (uint32_t)i, (1U << 30) | (1U << 27) | (id << 16) | id);
    }
    port_hw_fdcan_write(PORT_HW_FDCAN_SIDFC, ((uint32_t)n << 16) | (PORT_RAM_FILTERS * 4U));
    port_hw_fdcan_write(PORT_HW_FDCAN_GFC, (2U << 4) | (2U << 2) | 3U);
    port_hw_fdcan_write(PORT_HW_FDCAN_RXF0C, (PORT_RXF0_ELEMS << 16) | (PORT_RAM_RXF0 * 4U));
    port_hw_fdcan_write(PORT_HW_FDCAN_RXESC, PORT_HW_ELEMENT_DS_64);
    port_hw_fdcan_write(PORT_HW_FDCAN_TXBC, (PORT_TXF_ELEMS << 24) | (PORT_RAM_TXF * 4U)); /* FIFO mode */
    port_hw_fdcan_write(PORT_HW_FDCAN_TXESC, PORT_HW_ELEMENT_DS_64);
    port_hw_fdcan_write(PORT_HW_FDCAN_IE, PORT_HW_IR_RF0N | PORT_HW_IR_RF0L);
    port_hw_fdcan_write(PORT_HW_FDCAN_ILE, 1U); /* EINT0: every source on line 0 */
    port_hw_fdcan_config_mode(0);
    port_hw_irq_enable(PORT_HW_IRQ_FDCAN1_IT0);
    return 0;
}

int rm_port_can_send(const rm_can_frame_t *frame)
{
    if ((port_hw_fdcan_read(PORT_HW_FDCAN_PSR) & PORT_HW_PSR_BO) != 0U) {
        return -1; /* bus off: the frame is lost (counted by the caller) */
    }
    const uint32_t q = port_hw_fdcan_read(PORT_HW_FDCAN_TXFQS);
    if ((q & (1U << 21)) != 0U) {
        return RM_PORT_BUSY; /* TFQF: every element in use */
    }
    const uint32_t pi = (q >> 16) & 0x1FU;
    const uint32_t e = PORT_RAM_TXF + pi * PORT_ELEM_WORDS;
    const uint32_t dlc = len_to_dlc(frame->len);
    uint8_t padded[RM_CAN_MAX_DLEN] = {0}; /* FD lengths between the valid ones pad with 0 */
    memcpy(padded, frame->data, frame->len <= RM_CAN_MAX_DLEN ? frame->len : RM_CAN_MAX_DLEN);
    port_hw_ram_write(e, (frame->id & 0x7FFU) << 18);
    port_hw_ram_write(e + 1U, (1U << 21) /* FDF */ | (1U << 20) /* BRS */ | (dlc << 16));
    for (uint32_t w = 0; w < ((uint32_t)k_dlc_len[dlc] + 3U) / 4U; w++) {
        uint32_t d;
        memcpy(&d, &padded[4U * w], 4U);
        port_hw_ram_write(e + 2U + w, d);
    }
    port_hw_fdcan_write(PORT_HW_FDCAN_TXBAR, 1U << pi);
    return RM_PORT_SENT;
}

int rm_port_can_receive(rm_can_frame_t *frame)
{
    const uint32_t tail = g_rx_tail;
    if (g_rx_head == tail) {
        return 0;
    }
    port_hw_barrier();
    *frame = g_rx[tail % PORT_RX_RING];
    g_rx_tail = tail + 1U;
    return 1;
}

uint32_t rm_port_rx_lost(void)
{
    const uint32_t lost = g_rx_lost; /* only grows: report the difference */
    const uint32_t n = lost - g_rx_lost_reported;
    g_rx_lost_reported = lost;
    return n;
}

const uint8_t *rm_port_table_blob(size_t *len)
{
    size_t size = 0;
    const uint8_t *slot = port_hw_table_slot(&size);
    rm_table_t probe;
    /* an erased or stale slot (0xFF, wrong CRC) means: use the built-in table */
    if (size < RM_TABLE_BLOB_BYTES || rm_table_from_blob(slot, RM_TABLE_BLOB_BYTES, &probe) != 0) {
        *len = 0;
        return NULL;
    }
    *len = RM_TABLE_BLOB_BYTES;
    return slot;
}

int rm_port_stop_requested(void) { return port_hw_stop_requested(); }

void rm_port_sleep_us(uint32_t us)
{
    /* WFI wakes on any interrupt (the FDCAN receive, SysTick if the board runs it); the main
     * loop polls again at most RM_PORT_MAX_POLL_US later, so a short busy wait is the fallback. */
    const uint32_t t0 = port_hw_timer_us();
    if (us >= RM_PORT_MAX_POLL_US) {
        port_hw_wait_for_interrupt();
    }
    while ((uint32_t)(port_hw_timer_us() - t0) < us && g_rx_head == g_rx_tail) {
    }
}

/* ---------------------------------------------------------------- local amplifiers and sensors */
static int32_t g_a_max = 1;

void port_amp_set_range(int32_t a_max_q11) { g_a_max = a_max_q11 > 0 ? a_max_q11 : 1; }

int rm_port_amp_ramp(uint16_t channel, int32_t volt_q11, uint16_t slew_v_per_ms)
{
    /* the glue never asks beyond +-A_max; clamping here is the second line of defence */
    const int64_t v = volt_q11 < -g_a_max ? -g_a_max : (volt_q11 > g_a_max ? g_a_max : volt_q11);
    const int64_t span = 2 * (int64_t)g_a_max;
    const uint32_t code = (uint32_t)(((v + g_a_max) * PORT_HW_DAC_MAX_CODE + span / 2) / span);
    const uint32_t rate = (uint32_t)(((int64_t)slew_v_per_ms * RM_VOLT_ONE * PORT_HW_DAC_MAX_CODE + span - 1) / span);
    return port_hw_amp_ramp(channel, code, rate);
}

#if PORT_HAS_AMPLIFIERS
#define PORT_PENDING 64U /* measured segments in flight: at most one per amplifier */
typedef struct pending {
    uint32_t due;
    uint16_t channel;
    uint8_t seq;
} pending_t;
static pending_t g_pending[PORT_PENDING];
static uint32_t g_n_pending;
static int32_t g_v_now[RM_MAX_CHANNELS]; /* the voltage each channel ramps to, Q20.11 */

void port_local_drive(const rm_can_frame_t *frame, uint32_t now_us)
{
    rm_wire_drive_segments_t d;
    if (rm_can_base(frame->id) != RM_WIRE_DRIVE_SEGMENTS_BASE ||
        rm_wire_drive_segments_unpack(&d, frame->data, frame->len) != 0 || d.slew == 0U) {
        return;
    }
    for (uint32_t k = 0; k < d.count && k < RM_WIRE_DRIVE_SEGMENTS_SLOTS; k++) {
        const uint16_t c = d.slot[k].channel;
        if (c >= RM_MAX_CHANNELS) {
            continue;
        }
        const int32_t v = rm_volt_from_afrac(d.slot[k].voltage, g_a_max);
        const int64_t dv = (int64_t)v - g_v_now[c];
        const int64_t span_us = ((dv < 0 ? -dv : dv) * 1000 + (int64_t)d.slew * RM_VOLT_ONE - 1) /
                                ((int64_t)d.slew * RM_VOLT_ONE);
        g_v_now[c] = v;
        (void)rm_port_amp_ramp(c, v, d.slew);
        if (d.slot[k].measure && g_n_pending < PORT_PENDING) {
            g_pending[g_n_pending++] = (pending_t){.due = now_us + (uint32_t)span_us, .channel = c, .seq = d.seq};
        }
    }
}

int port_local_measurements(uint32_t now_us, rm_can_frame_t *out)
{
    rm_wire_measurements_t m;
    uint32_t keep = 0;
    memset(&m, 0, sizeof m);
    for (uint32_t i = 0; i < g_n_pending; i++) {
        const pending_t p = g_pending[i];
        const int due = (int32_t)(now_us - p.due) >= 0;
        if (due && m.count < RM_WIRE_MEASUREMENTS_SLOTS && (m.count == 0U || m.seq == p.seq)) {
            m.seq = p.seq;
            m.slot[m.count].channel = p.channel;
            m.slot[m.count].remnant = port_hw_sensor_read(p.channel);
            m.count++;
        } else {
            g_pending[keep++] = p;
        }
    }
    g_n_pending = keep;
    if (m.count == 0U) {
        return 0;
    }
    out->id = rm_can_id(RM_WIRE_MEASUREMENTS_BASE, 0); /* the node is filled in by the caller */
    out->fd = 1;
    out->len = RM_WIRE_MEASUREMENTS_LENGTH;
    return rm_wire_measurements_pack(out->data, sizeof out->data, &m) == RM_WIRE_MEASUREMENTS_LENGTH;
}
#else
void port_local_drive(const rm_can_frame_t *frame, uint32_t now_us)
{
    (void)frame;
    (void)now_us;
}

int port_local_measurements(uint32_t now_us, rm_can_frame_t *out)
{
    (void)now_us;
    (void)out;
    return 0;
}
#endif
