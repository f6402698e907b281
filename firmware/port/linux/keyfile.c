/* remnant-node --key-file (keyfile.h). */
#define _GNU_SOURCE
#include "keyfile.h"

#include <ctype.h>
#include <errno.h>
#include <stdio.h>
#include <string.h>

static int hexval(int c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    c = tolower(c);
    return (c >= 'a' && c <= 'f') ? c - 'a' + 10 : -1;
}

int rm_keyfile_load(const char *path, uint8_t key[16], char *msg, size_t msg_size)
{
    char buf[128];
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        snprintf(msg, msg_size, "cannot read key file '%s': %s", path, strerror(errno));
        return -1;
    }
    const size_t n = fread(buf, 1, sizeof buf - 1U, f);
    const int long_file = !feof(f);
    fclose(f);
    buf[n] = '\0';
    size_t a = 0, b = n;
    while (a < b && isspace((unsigned char)buf[a])) {
        a++;
    }
    while (b > a && isspace((unsigned char)buf[b - 1U])) {
        b--;
    }
    if (long_file || b - a != 32U) {
        snprintf(msg, msg_size, "key file '%s': expected 32 hex digits (16 bytes, e.g. `openssl rand -hex 16`)",
                 path);
        return -1;
    }
    for (size_t i = 0; i < 16U; i++) {
        const int hi = hexval(buf[a + 2U * i]), lo = hexval(buf[a + 2U * i + 1U]);
        if (hi < 0 || lo < 0) {
            snprintf(msg, msg_size, "key file '%s': '%c%c' is not a hex byte", path, buf[a + 2U * i],
                     buf[a + 2U * i + 1U]);
            return -1;
        }
        key[i] = (uint8_t)(hi * 16 + lo);
    }
    return 0;
}
