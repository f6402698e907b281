/* STM32H7 FDCAN port: EVERY hardware access of the port, in this one header (as CANopenNode's
 * CO_driver_target.h). The rest of the port (port_stm32h7.c, main.c) calls only these
 * functions, so it builds with no vendor HAL or CMSIS: registers are reached by address
 * (RM0433, STM32H742/743/750/753) through PORT_HW_REG. To bring up a board, fill in the
 * functions marked FILL IN (clocks, pins, the amplifiers' DAC, the sensor, flash writes) with
 * the vendor HAL, LL drivers or direct register code; nothing else in the port changes.
 *
 * Resources: FDCAN1 (its 10 KiB message RAM region at offset 0), TIM2 (32-bit, 1 MHz: the
 * microsecond clock), the FDCAN1 interrupt line 0 (receive FIFO 0 new message / lost), a flash
 * slot for the Everett table (section .rm_table, linker script). */
#ifndef REMNANT_PORT_STM32H7_HW_H
#define REMNANT_PORT_STM32H7_HW_H

#include <stddef.h>
#include <stdint.h>

#define PORT_HW_REG(addr) (*(volatile uint32_t *)(uintptr_t)(addr))

/* ---------------------------------------------------------------- board: FILL IN */
/* Kernel clock of FDCAN (RCC D2CCIP1R.FDCANSEL, e.g. PLL1Q) and TIM2's clock (APB1 timers). */
#ifndef PORT_HW_FDCAN_KERNEL_HZ
#define PORT_HW_FDCAN_KERNEL_HZ 80000000U
#endif
#ifndef PORT_HW_TIM2_CLOCK_HZ
#define PORT_HW_TIM2_CLOCK_HZ 200000000U
#endif
/* Full-scale code of the amplifiers' DAC (e.g. a 16-bit SPI DAC per channel group). */
#define PORT_HW_DAC_MAX_CODE 65535U

/* Clock tree, FDCAN and TIM2 kernel clocks on, pins (FDCAN1 TX/RX, transceiver standby, DAC
 * SPI), FDCAN1_IT0 in the NVIC. FILL IN (HAL_Init + SystemClock_Config + MX_*_Init). */
static inline void port_hw_board_init(void) {}

/* Local amplifiers: start a hardware ramp of `channel`'s DAC to `code` (0..PORT_HW_DAC_MAX_CODE,
 * mid-scale = 0 V) at `codes_per_ms`. FILL IN (SPI DAC with a ramp engine, or a timer + DMA). */
static inline int port_hw_amp_ramp(uint16_t channel, uint32_t code, uint32_t codes_per_ms)
{
    (void)channel;
    (void)code;
    (void)codes_per_ms;
    return 0;
}

/* Switch the high-voltage supply of the amplifiers on / off. FILL IN (enable pin). */
static inline void port_hw_hv_enable(int on) { (void)on; }

/* Local sensor: the remnant of `channel`, Q11.20 (RM_SENSOR_LOST when it cannot be read).
 * FILL IN (ADC / capacitive or optical sensor read-out, calibrated to full scale). */
static inline int32_t port_hw_sensor_read(uint16_t channel)
{
    (void)channel;
    return -(1 << 21); /* RM_SENSOR_LOST until filled in */
}

/* A shutdown request (supervisor input, power-fail comparator). FILL IN. */
static inline int port_hw_stop_requested(void) { return 0; }

/* Persistent storage: the table slot in flash (linker section .rm_table, one 128 KiB sector).
 * Reading is memory mapped; writing it (from a host tool over SWD: `st-flash write table.bin
 * <address of __rm_table_start>`, or a bootloader) is FILL IN if the node should update it. */
extern const uint8_t __rm_table_start[];
extern const uint8_t __rm_table_end[];
static inline const uint8_t *port_hw_table_slot(size_t *size)
{
    *size = (size_t)(__rm_table_end - __rm_table_start);
    return __rm_table_start;
}
static inline int port_hw_table_write(size_t offset, const uint8_t *data, size_t len)
{
    (void)offset;
    (void)data;
    (void)len;
    return -1; /* FILL IN: unlock FLASH_KEYR2, erase the sector, program 256-bit words */
}

/* ---------------------------------------------------------------- core (Cortex-M7) */
#define PORT_HW_SCB_CPACR 0xE000ED88U
#define PORT_HW_NVIC_ISER0 0xE000E100U
#define PORT_HW_IRQ_FDCAN1_IT0 19U

static inline void port_hw_wait_for_interrupt(void) { __asm__ volatile("wfi" ::: "memory"); }
static inline void port_hw_barrier(void) { __asm__ volatile("dmb" ::: "memory"); }
static inline void port_hw_irq_enable(unsigned irq)
{
    PORT_HW_REG(PORT_HW_NVIC_ISER0 + 4U * (irq / 32U)) = 1UL << (irq % 32U);
}

/* ---------------------------------------------------------------- TIM2: microseconds */
#define PORT_HW_TIM2 0x40000000U
#define PORT_HW_TIM_CR1 0x00U
#define PORT_HW_TIM_EGR 0x14U
#define PORT_HW_TIM_CNT 0x24U
#define PORT_HW_TIM_PSC 0x28U
#define PORT_HW_TIM_ARR 0x2CU
#define PORT_HW_RCC_APB1LENR 0x580244E8U /* RCC_APB1LENR, TIM2EN = bit 0 */

_Static_assert(PORT_HW_TIM2_CLOCK_HZ % 1000000U == 0U, "TIM2 clock must be a whole number of MHz");

static inline void port_hw_timer_init(void)
{
    PORT_HW_REG(PORT_HW_RCC_APB1LENR) |= 1U;
    PORT_HW_REG(PORT_HW_TIM2 + PORT_HW_TIM_PSC) = PORT_HW_TIM2_CLOCK_HZ / 1000000U - 1U;
    PORT_HW_REG(PORT_HW_TIM2 + PORT_HW_TIM_ARR) = 0xFFFFFFFFU; /* free running, wraps at 2^32 us */
    PORT_HW_REG(PORT_HW_TIM2 + PORT_HW_TIM_EGR) = 1U;          /* load the prescaler */
    PORT_HW_REG(PORT_HW_TIM2 + PORT_HW_TIM_CR1) = 1U;          /* CEN */
}

static inline uint32_t port_hw_timer_us(void) { return PORT_HW_REG(PORT_HW_TIM2 + PORT_HW_TIM_CNT); }

/* ---------------------------------------------------------------- FDCAN1 (M_CAN) */
#define PORT_HW_FDCAN1 0x4000A000U
#define PORT_HW_FDCAN_RAM 0x4000AC00U /* message RAM, 2560 words shared by FDCAN1/2 */
#define PORT_HW_FDCAN_RAM_WORDS 2560U
#define PORT_HW_RCC_APB1HENR 0x580244ECU /* FDCANEN = bit 8 */

enum {
    PORT_HW_FDCAN_DBTP = 0x00C, PORT_HW_FDCAN_CCCR = 0x018, PORT_HW_FDCAN_NBTP = 0x01C,
    PORT_HW_FDCAN_PSR = 0x044, PORT_HW_FDCAN_TDCR = 0x048, PORT_HW_FDCAN_IR = 0x050,
    PORT_HW_FDCAN_IE = 0x054, PORT_HW_FDCAN_ILE = 0x05C, PORT_HW_FDCAN_GFC = 0x080,
    PORT_HW_FDCAN_SIDFC = 0x084, PORT_HW_FDCAN_RXF0C = 0x0A0, PORT_HW_FDCAN_RXF0S = 0x0A4,
    PORT_HW_FDCAN_RXF0A = 0x0A8, PORT_HW_FDCAN_RXESC = 0x0BC, PORT_HW_FDCAN_TXBC = 0x0C0,
    PORT_HW_FDCAN_TXFQS = 0x0C4, PORT_HW_FDCAN_TXESC = 0x0C8, PORT_HW_FDCAN_TXBAR = 0x0D0
};
#define PORT_HW_CCCR_INIT (1U << 0)
#define PORT_HW_CCCR_CCE (1U << 1)
#define PORT_HW_CCCR_FDOE (1U << 8)
#define PORT_HW_CCCR_BRSE (1U << 9)
#define PORT_HW_IR_RF0N (1U << 0)
#define PORT_HW_IR_RF0L (1U << 3)
#define PORT_HW_IR_TC (1U << 9)
#define PORT_HW_PSR_BO (1U << 7)
#define PORT_HW_ELEMENT_DS_64 7U /* 64-byte data field (RXESC.F0DS, TXESC.TBDS) */

static inline uint32_t port_hw_fdcan_read(uint32_t reg) { return PORT_HW_REG(PORT_HW_FDCAN1 + reg); }
static inline void port_hw_fdcan_write(uint32_t reg, uint32_t v) { PORT_HW_REG(PORT_HW_FDCAN1 + reg) = v; }
/* Message RAM, by word index from the start of FDCAN1's region. */
static inline uint32_t port_hw_ram_read(uint32_t word) { return PORT_HW_REG(PORT_HW_FDCAN_RAM + 4U * word); }
static inline void port_hw_ram_write(uint32_t word, uint32_t v) { PORT_HW_REG(PORT_HW_FDCAN_RAM + 4U * word) = v; }

static inline void port_hw_fdcan_clock_on(void) { PORT_HW_REG(PORT_HW_RCC_APB1HENR) |= 1U << 8; }

/* INIT + CCE (configuration change enabled), or back to normal operation. */
static inline void port_hw_fdcan_config_mode(int on)
{
    if (on) {
        port_hw_fdcan_write(PORT_HW_FDCAN_CCCR, port_hw_fdcan_read(PORT_HW_FDCAN_CCCR) | PORT_HW_CCCR_INIT);
        while ((port_hw_fdcan_read(PORT_HW_FDCAN_CCCR) & PORT_HW_CCCR_INIT) == 0U) {
        }
        port_hw_fdcan_write(PORT_HW_FDCAN_CCCR, port_hw_fdcan_read(PORT_HW_FDCAN_CCCR) | PORT_HW_CCCR_CCE);
    } else {
        port_hw_fdcan_write(PORT_HW_FDCAN_CCCR, port_hw_fdcan_read(PORT_HW_FDCAN_CCCR) & ~PORT_HW_CCCR_INIT);
        while ((port_hw_fdcan_read(PORT_HW_FDCAN_CCCR) & PORT_HW_CCCR_INIT) != 0U) {
        }
    }
}

#endif
