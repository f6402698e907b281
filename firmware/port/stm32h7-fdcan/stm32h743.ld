/* STM32H743 (2 MiB flash, AXI SRAM 512 KiB): code and constants in bank 1, the Everett table
 * slot in the last 128 KiB sector of bank 2 (section .rm_table: written with the programmer,
 * `remnant table build -o table.bin`), all RAM (core, glue, stack) in AXI SRAM. */
MEMORY
{
  FLASH (rx)   : ORIGIN = 0x08000000, LENGTH = 1920K
  TABLE (r)    : ORIGIN = 0x081E0000, LENGTH = 128K
  AXISRAM (rw) : ORIGIN = 0x24000000, LENGTH = 512K
}
ENTRY(Reset_Handler)
_stack_size = 4K; /* 1.7 KiB measured (tests/mcu vector run, stack painting) */
SECTIONS
{
  .isr_vector : { KEEP(*(.isr_vector)) } > FLASH
  .text : { *(.text*) . = ALIGN(4); } > FLASH
  .rodata : { *(.rodata*) . = ALIGN(4); } > FLASH
  .ARM.exidx : { *(.ARM.exidx*) } > FLASH
  _sidata = LOADADDR(.data);
  .data : { _sdata = .; *(.data*) . = ALIGN(4); _edata = .; } > AXISRAM AT > FLASH
  .bss (NOLOAD) : { _sbss = .; *(.bss*) *(COMMON) . = ALIGN(4); _ebss = .; } > AXISRAM
  .stack (NOLOAD) : { . = ALIGN(8); . = . + _stack_size; _estack = .; } > AXISRAM
  .rm_table (NOLOAD) : { __rm_table_start = .; . = . + 128K; __rm_table_end = .; } > TABLE
}
