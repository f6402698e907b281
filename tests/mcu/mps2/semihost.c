/* Bare-metal start-up and semihosting for the emulated mps2 boards (qemu-system-arm -M
 * mps2-an385 (Cortex-M3; also runs the Cortex-M0+ build, ARMv6-M being a subset) or
 * mps2-an500 (Cortex-M7) -semihosting): the vector table, .data / .bss set-up, main(), and
 * the result as the emulator's exit status. No interrupts are used. The FPU stays OFF (CPACR
 * untouched): a floating-point instruction executed by the firmware would fault (NOCP), and a
 * fault ends the run with a failure. */
#include <stdint.h>
#include <string.h>

#include "vec_out.h"

int main(void);

#define SYS_WRITE0 0x04U
#define SYS_EXIT 0x18U
#define ADP_STOPPED_APPLICATION_EXIT 0x20026U /* exit status 0 */
#define ADP_STOPPED_RUNTIME_ERROR 0x20023U    /* exit status 1 */

static uintptr_t semihost(uintptr_t op, uintptr_t arg)
{
    register uintptr_t r0 __asm__("r0") = op;
    register uintptr_t r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void vec_write(const char *s) { (void)semihost(SYS_WRITE0, (uintptr_t)s); }

static void __attribute__((noreturn)) finish(int status)
{
    (void)semihost(SYS_EXIT, status == 0 ? ADP_STOPPED_APPLICATION_EXIT : ADP_STOPPED_RUNTIME_ERROR);
    for (;;) {
    }
}

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _sstack, _estack;

#define STACK_PAINT 0xA5A5A5A5U

/* Stack high-water mark: the stack is painted before main(); the deepest word overwritten
 * gives the bytes used. Printed as "mcu.stack_used" (not a host line: scripts/mcu-test drops
 * mcu.* lines before comparing). */
static void paint_stack(void)
{
    volatile uint32_t here = 0;
    const uintptr_t below = (uintptr_t)&here - 64U; /* leave this frame alone */
    for (uint32_t *p = &_sstack; (uintptr_t)p < below; p++) {
        *p = STACK_PAINT;
    }
}

static uint32_t stack_used(void)
{
    const uint32_t *p = &_sstack;
    while (p < &_estack && *p == STACK_PAINT) {
        p++;
    }
    return (uint32_t)((uintptr_t)&_estack - (uintptr_t)p);
}

void reset_handler(void);
void reset_handler(void)
{
    memcpy(&_sdata, &_sidata, (size_t)((uintptr_t)&_edata - (uintptr_t)&_sdata));
    memset(&_sbss, 0, (size_t)((uintptr_t)&_ebss - (uintptr_t)&_sbss));
    paint_stack();
    const int r = main();
    vec_int("mcu.stack_used", stack_used());
    finish(r);
}

static void fault_handler(void)
{
    vec_write("FAULT: the program trapped (hard fault, usage fault: an FPU instruction?)\n");
    finish(1);
}

/* Cortex-M vector table: initial stack, reset, then the system exceptions (all faults fail). */
__attribute__((section(".vectors"), used)) static void (*const g_vectors[16])(void) = {
    (void (*)(void))(uintptr_t)&_estack, reset_handler, fault_handler, fault_handler,
    fault_handler, fault_handler, fault_handler, 0, 0, 0, 0, fault_handler, fault_handler, 0,
    fault_handler, fault_handler};
