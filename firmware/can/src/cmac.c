/* remnant CAN glue: AES-128 encryption (FIPS-197) and AES-CMAC (RFC 4493). See cmac.h. */
#include "remnant/can/cmac.h"

#include <string.h>

/* FIPS-197 figure 7 */
static const uint8_t sbox[256] = {
    0x63, 0x7c, 0x77, 0x7b, 0xf2, 0x6b, 0x6f, 0xc5, 0x30, 0x01, 0x67, 0x2b, 0xfe, 0xd7, 0xab, 0x76,
    0xca, 0x82, 0xc9, 0x7d, 0xfa, 0x59, 0x47, 0xf0, 0xad, 0xd4, 0xa2, 0xaf, 0x9c, 0xa4, 0x72, 0xc0,
    0xb7, 0xfd, 0x93, 0x26, 0x36, 0x3f, 0xf7, 0xcc, 0x34, 0xa5, 0xe5, 0xf1, 0x71, 0xd8, 0x31, 0x15,
    0x04, 0xc7, 0x23, 0xc3, 0x18, 0x96, 0x05, 0x9a, 0x07, 0x12, 0x80, 0xe2, 0xeb, 0x27, 0xb2, 0x75,
    0x09, 0x83, 0x2c, 0x1a, 0x1b, 0x6e, 0x5a, 0xa0, 0x52, 0x3b, 0xd6, 0xb3, 0x29, 0xe3, 0x2f, 0x84,
    0x53, 0xd1, 0x00, 0xed, 0x20, 0xfc, 0xb1, 0x5b, 0x6a, 0xcb, 0xbe, 0x39, 0x4a, 0x4c, 0x58, 0xcf,
    0xd0, 0xef, 0xaa, 0xfb, 0x43, 0x4d, 0x33, 0x85, 0x45, 0xf9, 0x02, 0x7f, 0x50, 0x3c, 0x9f, 0xa8,
    0x51, 0xa3, 0x40, 0x8f, 0x92, 0x9d, 0x38, 0xf5, 0xbc, 0xb6, 0xda, 0x21, 0x10, 0xff, 0xf3, 0xd2,
    0xcd, 0x0c, 0x13, 0xec, 0x5f, 0x97, 0x44, 0x17, 0xc4, 0xa7, 0x7e, 0x3d, 0x64, 0x5d, 0x19, 0x73,
    0x60, 0x81, 0x4f, 0xdc, 0x22, 0x2a, 0x90, 0x88, 0x46, 0xee, 0xb8, 0x14, 0xde, 0x5e, 0x0b, 0xdb,
    0xe0, 0x32, 0x3a, 0x0a, 0x49, 0x06, 0x24, 0x5c, 0xc2, 0xd3, 0xac, 0x62, 0x91, 0x95, 0xe4, 0x79,
    0xe7, 0xc8, 0x37, 0x6d, 0x8d, 0xd5, 0x4e, 0xa9, 0x6c, 0x56, 0xf4, 0xea, 0x65, 0x7a, 0xae, 0x08,
    0xba, 0x78, 0x25, 0x2e, 0x1c, 0xa6, 0xb4, 0xc6, 0xe8, 0xdd, 0x74, 0x1f, 0x4b, 0xbd, 0x8b, 0x8a,
    0x70, 0x3e, 0xb5, 0x66, 0x48, 0x03, 0xf6, 0x0e, 0x61, 0x35, 0x57, 0xb9, 0x86, 0xc1, 0x1d, 0x9e,
    0xe1, 0xf8, 0x98, 0x11, 0x69, 0xd9, 0x8e, 0x94, 0x9b, 0x1e, 0x87, 0xe9, 0xce, 0x55, 0x28, 0xdf,
    0x8c, 0xa1, 0x89, 0x0d, 0xbf, 0xe6, 0x42, 0x68, 0x41, 0x99, 0x2d, 0x0f, 0xb0, 0x54, 0xbb, 0x16};

/* x * {02} in GF(2^8) mod x^8 + x^4 + x^3 + x + 1 */
static uint8_t xtime(uint8_t x) { return (uint8_t)(((unsigned)x << 1) ^ ((x & 0x80U) != 0U ? 0x1bU : 0x00U)); }

static void expand_key(uint8_t rk[11][RM_AES_BLOCK], const uint8_t key[RM_AES_KEY_BYTES])
{
    uint8_t rcon = 0x01;
    memcpy(rk[0], key, RM_AES_KEY_BYTES);
    for (unsigned r = 1; r < 11U; r++) {
        const uint8_t *p = rk[r - 1U];
        uint8_t t[4] = {sbox[p[13]], sbox[p[14]], sbox[p[15]], sbox[p[12]]}; /* SubWord(RotWord) */
        t[0] ^= rcon;
        rcon = xtime(rcon);
        for (unsigned i = 0; i < 16U; i++) {
            rk[r][i] = (uint8_t)(p[i] ^ (i < 4U ? t[i] : rk[r][i - 4U]));
        }
    }
}

void rm_aes128_encrypt(const rm_cmac_key_t *key, const uint8_t in[RM_AES_BLOCK], uint8_t out[RM_AES_BLOCK])
{
    uint8_t s[RM_AES_BLOCK];
    for (unsigned i = 0; i < 16U; i++) {
        s[i] = (uint8_t)(in[i] ^ key->round_key[0][i]);
    }
    for (unsigned r = 1; r < 11U; r++) {
        uint8_t t[RM_AES_BLOCK];
        /* SubBytes + ShiftRows: column c, row j takes byte (c + j) mod 4 of row j (column-major state) */
        for (unsigned c = 0; c < 4U; c++) {
            for (unsigned j = 0; j < 4U; j++) {
                t[4U * c + j] = sbox[s[4U * ((c + j) & 3U) + j]];
            }
        }
        if (r < 10U) { /* MixColumns, not in the last round */
            for (unsigned c = 0; c < 4U; c++) {
                uint8_t *col = &t[4U * c];
                const uint8_t a0 = col[0], a1 = col[1], a2 = col[2], a3 = col[3];
                const uint8_t all = (uint8_t)(a0 ^ a1 ^ a2 ^ a3);
                col[0] = (uint8_t)(a0 ^ all ^ xtime((uint8_t)(a0 ^ a1)));
                col[1] = (uint8_t)(a1 ^ all ^ xtime((uint8_t)(a1 ^ a2)));
                col[2] = (uint8_t)(a2 ^ all ^ xtime((uint8_t)(a2 ^ a3)));
                col[3] = (uint8_t)(a3 ^ all ^ xtime((uint8_t)(a3 ^ a0)));
            }
        }
        for (unsigned i = 0; i < 16U; i++) {
            s[i] = (uint8_t)(t[i] ^ key->round_key[r][i]);
        }
    }
    memcpy(out, s, RM_AES_BLOCK);
}

/* out = in << 1 (as a 128-bit big-endian number), xor Rb = 0x87 if the top bit was set */
static void dbl(const uint8_t in[RM_AES_BLOCK], uint8_t out[RM_AES_BLOCK])
{
    const uint8_t carry = (uint8_t)(in[0] >> 7);
    for (unsigned i = 0; i < 15U; i++) {
        out[i] = (uint8_t)((in[i] << 1) | (in[i + 1U] >> 7));
    }
    out[15] = (uint8_t)(((unsigned)in[15] << 1) ^ (carry != 0U ? 0x87U : 0x00U));
}

void rm_cmac_init(rm_cmac_key_t *key, const uint8_t raw[RM_AES_KEY_BYTES])
{
    static const uint8_t zero[RM_AES_BLOCK] = {0};
    uint8_t l[RM_AES_BLOCK];
    expand_key(key->round_key, raw);
    rm_aes128_encrypt(key, zero, l);
    dbl(l, key->k1);
    dbl(key->k1, key->k2);
}

void rm_cmac(const rm_cmac_key_t *key, const uint8_t *msg, size_t len, uint8_t tag[RM_AES_BLOCK])
{
    uint8_t x[RM_AES_BLOCK] = {0};
    size_t off = 0;
    /* every block but the last: CBC-MAC */
    while (len - off > RM_AES_BLOCK) {
        for (unsigned i = 0; i < 16U; i++) {
            x[i] ^= msg[off + i];
        }
        rm_aes128_encrypt(key, x, x);
        off += RM_AES_BLOCK;
    }
    /* the last block: complete -> xor K1; partial or empty -> pad 10..0, xor K2 */
    const size_t rest = len - off;
    const uint8_t *k = rest == RM_AES_BLOCK ? key->k1 : key->k2;
    for (unsigned i = 0; i < 16U; i++) {
        const uint8_t m = i < rest ? msg[off + i] : (i == rest ? 0x80U : 0x00U);
        x[i] = (uint8_t)(x[i] ^ m ^ k[i]);
    }
    rm_aes128_encrypt(key, x, tag);
}

int rm_cmac_check(const rm_cmac_key_t *key, const uint8_t *msg, size_t len, const uint8_t *mac, size_t n)
{
    uint8_t tag[RM_AES_BLOCK];
    uint8_t diff = 0;
    if (n == 0U || n > RM_AES_BLOCK) {
        return 0;
    }
    rm_cmac(key, msg, len, tag);
    for (size_t i = 0; i < n; i++) {
        diff = (uint8_t)(diff | (tag[i] ^ mac[i]));
    }
    return diff == 0U;
}
