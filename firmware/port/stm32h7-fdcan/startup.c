/* STM32H7 start-up without CMSIS: vector table (system exceptions + FDCAN1_IT0), .data / .bss
 * set-up, FPU access for application code (the firmware itself uses none), then main(). */
#include <stdint.h>
#include <string.h>

#include "port_hw.h"

int main(void);
void FDCAN1_IT0_IRQHandler(void);
void Reset_Handler(void);

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;

void Reset_Handler(void)
{
    memcpy(&_sdata, &_sidata, (size_t)((uintptr_t)&_edata - (uintptr_t)&_sdata));
    memset(&_sbss, 0, (size_t)((uintptr_t)&_ebss - (uintptr_t)&_sbss));
#if defined(__ARM_FP)
    PORT_HW_REG(PORT_HW_SCB_CPACR) |= 0xFU << 20; /* CP10, CP11 full access */
    __asm__ volatile("dsb\n\tisb" ::: "memory");
#endif
    (void)main();
    for (;;) {
    }
}

static void Default_Handler(void)
{
    port_hw_hv_enable(0); /* a fault: high voltage off first */
    for (;;) {
    }
}

#define PORT_VECTORS (16U + PORT_HW_IRQ_FDCAN1_IT0 + 1U)
__attribute__((section(".isr_vector"), used)) static void (*const g_vectors[PORT_VECTORS])(void) = {
    [0] = (void (*)(void))(uintptr_t)&_estack,
    [1] = Reset_Handler,
    [2] = Default_Handler, /* NMI */
    [3] = Default_Handler, /* HardFault */
    [4] = Default_Handler, /* MemManage */
    [5] = Default_Handler, /* BusFault */
    [6] = Default_Handler, /* UsageFault */
    [16U + PORT_HW_IRQ_FDCAN1_IT0] = FDCAN1_IT0_IRQHandler,
};
