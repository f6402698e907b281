/* Output of the vector programs (tests/mcu/vectors.c, bench/mcu): lines of text with integers
 * formatted here, not by printf, because newlib's printf pulls floating-point code into the
 * image. The sink is the only difference between the host build (stdout) and the MCU build
 * (semihosting on the emulated board, tests/mcu/mps2/semihost.c). */
#ifndef REMNANT_MCU_VEC_OUT_H
#define REMNANT_MCU_VEC_OUT_H

#include <stdint.h>

/* The sink: write a NUL-terminated string. */
void vec_write(const char *s);

/* "key value\n" with the value in decimal (signed 64 bit). */
void vec_int(const char *key, int64_t value);

/* "key 0x%08x\n". */
void vec_hex(const char *key, uint32_t value);

/* Keys with an index: "prefix[i] value\n" (decimal). */
void vec_int_at(const char *prefix, unsigned i, int64_t value);

#endif
