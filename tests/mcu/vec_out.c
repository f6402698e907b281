/* Integer formatting for the vector programs (see vec_out.h): no printf, no floating point. */
#include "vec_out.h"

#include <stddef.h>

static char *put_str(char *p, const char *s)
{
    while (*s != '\0') {
        *p++ = *s++;
    }
    return p;
}

static char *put_udec(char *p, uint64_t v)
{
    char tmp[24];
    size_t n = 0;
    do {
        tmp[n++] = (char)('0' + (int)(v % 10U));
        v /= 10U;
    } while (v != 0U);
    while (n > 0U) {
        *p++ = tmp[--n];
    }
    return p;
}

static char *put_dec(char *p, int64_t v)
{
    if (v < 0) {
        *p++ = '-';
        return put_udec(p, (uint64_t)0 - (uint64_t)v); /* INT64_MIN safe */
    }
    return put_udec(p, (uint64_t)v);
}

void vec_int(const char *key, int64_t value)
{
    char line[96];
    char *p = put_str(line, key);
    *p++ = ' ';
    p = put_dec(p, value);
    *p++ = '\n';
    *p = '\0';
    vec_write(line);
}

void vec_hex(const char *key, uint32_t value)
{
    static const char digits[] = "0123456789abcdef";
    char line[96];
    char *p = put_str(line, key);
    p = put_str(p, " 0x");
    for (int shift = 28; shift >= 0; shift -= 4) {
        *p++ = digits[(value >> (unsigned)shift) & 0xFU];
    }
    *p++ = '\n';
    *p = '\0';
    vec_write(line);
}

void vec_int_at(const char *prefix, unsigned i, int64_t value)
{
    char key[64];
    char *p = put_str(key, prefix);
    *p++ = '[';
    p = put_udec(p, i);
    *p++ = ']';
    *p = '\0';
    vec_int(key, value);
}
