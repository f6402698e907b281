/* remnant CAN glue: AES-128 (FIPS-197, encryption only) and AES-CMAC (NIST SP 800-38B,
 * RFC 4493), the MAC of authenticated commands (AUTOSAR SecOC style: a truncated CMAC over the
 * frame and a freshness counter; see docs/security.md).
 *
 * Portable C11: no heap, no floating point, no I/O, no globals but the const tables; byte
 * oriented (no alignment or endianness assumptions), constant tables only, so it runs on any
 * MCU the glue does. Not hardened against cache-timing or power analysis (a table S-box): an
 * MCU with an AES peripheral should use it behind the same two functions.
 * Checked against the RFC 4493 test vectors and the `cryptography` package's CMAC
 * (tests/unit/can/test_cmac.c). */
#ifndef REMNANT_CAN_CMAC_H
#define REMNANT_CAN_CMAC_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define RM_AES_BLOCK 16U
#define RM_AES_KEY_BYTES 16U

/* An expanded AES-128 key with its CMAC subkeys (set up once by rm_cmac_init). */
typedef struct rm_cmac_key {
    uint8_t round_key[11][RM_AES_BLOCK];
    uint8_t k1[RM_AES_BLOCK], k2[RM_AES_BLOCK];
} rm_cmac_key_t;

/* Expand the 16-byte key and derive the CMAC subkeys K1, K2. */
void rm_cmac_init(rm_cmac_key_t *key, const uint8_t raw[RM_AES_KEY_BYTES]);

/* One AES-128 block encryption (FIPS-197): out = AES_K(in); in and out may be the same. */
void rm_aes128_encrypt(const rm_cmac_key_t *key, const uint8_t in[RM_AES_BLOCK], uint8_t out[RM_AES_BLOCK]);

/* The full 16-byte AES-CMAC of msg[0 .. len) (len may be 0). */
void rm_cmac(const rm_cmac_key_t *key, const uint8_t *msg, size_t len, uint8_t tag[RM_AES_BLOCK]);

/* 1 when the first n (1..16) bytes of msg's CMAC equal mac[0 .. n) (compared in constant time),
 * else 0. */
int rm_cmac_check(const rm_cmac_key_t *key, const uint8_t *msg, size_t len, const uint8_t *mac, size_t n);

#ifdef __cplusplus
}
#endif
#endif
