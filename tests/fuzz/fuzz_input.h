/* The fuzz input as a byte stream, for the harnesses (fuzz_glue.c, fuzz_table.c): bytes past
 * the end read as 0, so every input decodes to something. */
#ifndef REMNANT_FUZZ_INPUT_H
#define REMNANT_FUZZ_INPUT_H

#include <stddef.h>
#include <stdint.h>

typedef struct input {
    const uint8_t *p;
    size_t n;
} input_t;

static inline uint8_t take(input_t *in)
{
    if (in->n == 0U) {
        return 0U;
    }
    in->n--;
    return *in->p++;
}

static inline void take_n(input_t *in, uint8_t *out, size_t n)
{
    for (size_t k = 0; k < n; k++) {
        out[k] = take(in);
    }
}

/* u16 / u32, little endian. */
static inline uint16_t take16(input_t *in)
{
    const uint8_t lo = take(in);
    return (uint16_t)(lo | (take(in) << 8));
}

static inline uint32_t take32(input_t *in)
{
    uint32_t v = 0;
    for (unsigned k = 0; k < 4U; k++) {
        v |= (uint32_t)take(in) << (8U * k);
    }
    return v;
}

#endif
