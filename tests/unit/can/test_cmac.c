/* AES-128 and AES-CMAC of the glue (firmware/can/src/cmac.c) against FIPS-197 appendix C.1, the
 * four RFC 4493 test vectors, and tags made by the `cryptography` package (the host's signer),
 * plus truncated checks that must fail on any changed bit. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <cmocka.h>

#include "remnant/can/cmac.h"

static size_t unhex(const char *s, uint8_t *out, size_t cap)
{
    size_t n = 0;
    for (; s[0] != '\0' && s[1] != '\0' && n < cap; s += 2) {
        unsigned v = 0;
        if (sscanf(s, "%2x", &v) != 1) fail_msg("bad hex %s", s);
        out[n++] = (uint8_t)v;
    }
    return n;
}

static void expect_tag(const rm_cmac_key_t *k, const char *msg_hex, const char *tag_hex)
{
    uint8_t msg[64], want[16], tag[16];
    const size_t n = unhex(msg_hex, msg, sizeof msg);
    assert_int_equal(unhex(tag_hex, want, sizeof want), 16);
    rm_cmac(k, msg, n, tag);
    assert_memory_equal(tag, want, 16);
    assert_int_equal(rm_cmac_check(k, msg, n, want, 4), 1);
}

static void test_aes_fips197(void **st)
{
    (void)st;
    uint8_t key[16], in[16], want[16], out[16];
    unhex("000102030405060708090a0b0c0d0e0f", key, 16);
    unhex("00112233445566778899aabbccddeeff", in, 16);
    unhex("69c4e0d86a7b0430d8cdb78070b4c55a", want, 16);
    rm_cmac_key_t k;
    rm_cmac_init(&k, key);
    rm_aes128_encrypt(&k, in, out);
    assert_memory_equal(out, want, 16);
    rm_aes128_encrypt(&k, in, in); /* in place */
    assert_memory_equal(in, want, 16);
}

static void test_cmac_rfc4493(void **st)
{
    (void)st;
    uint8_t key[16];
    unhex("2b7e151628aed2a6abf7158809cf4f3c", key, 16);
    rm_cmac_key_t k;
    rm_cmac_init(&k, key);
    uint8_t k1[16], k2[16];
    unhex("fbeed618357133667c85e08f7236a8de", k1, 16);
    unhex("f7ddac306ae266ccf90bc11ee46d513b", k2, 16);
    assert_memory_equal(k.k1, k1, 16);
    assert_memory_equal(k.k2, k2, 16);
    expect_tag(&k, "", "bb1d6929e95937287fa37d129b756746");
    expect_tag(&k, "6bc1bee22e409f96e93d7e117393172a", "070a16b46b4d4144f79bdd9dd04a287c");
    expect_tag(&k, "6bc1bee22e409f96e93d7e117393172aae2d8a571e03ac9c9eb76fac45af8e5130c81c46a35ce411",
               "dfa66747de9ae63030ca32611497c827");
    expect_tag(&k,
               "6bc1bee22e409f96e93d7e117393172aae2d8a571e03ac9c9eb76fac45af8e51"
               "30c81c46a35ce411e5fbc1191a0a52eff69f2445df4f9b17ad2b417be66c3710",
               "51f0bebf7e3b9d92fc49741779363cfe");
}

/* tags of the host's signer: python3 -c 'from cryptography.hazmat.primitives.cmac import CMAC; ...'
 * key 10 11 .. 1f, messages the first n bytes of sha256(b"remnant%d" % n) * 3 */
static void test_cmac_matches_cryptography(void **st)
{
    (void)st;
    static const char *const vec[][2] = {
    {"10", "df43da403f679c4d0ba691fc2151f4ae"},
    {"93d38b0f625102643b722ab777022f", "0abffceac2528ea94d23e7fd53d4837b"},
    {"98966232e383577b4bbc7279970f4f2158", "e3511f9779a2adab5b50c3dd6ba3e138"},
    {"981e0688ebd2dd97bd906fbde73fe8b766e188a0", "e291f3ff829c3c151be57dd4a412b175"},
    {"1a4825a096e3c6608407667ce43826eca0fcf4df3b9f4569e9069c09662f79", "5ded4a40ce9520b8e78fdbec8924ca63"},
    {"6135c8bdb41cd65b4af4020167ddcb27324aa3fcfa17294d1f75eb669913f5996135c8bdb41cd65b4af4020167ddcb27324aa3fcfa17294d1f75", "a637f69ef3fc567f71b4ce6dfca52d86"},
    {"4189940ce7087292a8f39291799da23c396a024b4f69f4f39048ba388029a5fe4189940ce7087292a8f39291799da23c396a024b4f69f4f39048ba388029a5fe", "26667de0ba76851d7d47ac57ff1aeb27"},
    };
    uint8_t key[16];
    for (unsigned i = 0; i < 16; i++) key[i] = (uint8_t)(0x10 + i);
    rm_cmac_key_t k;
    rm_cmac_init(&k, key);
    for (size_t i = 0; i < sizeof vec / sizeof vec[0]; i++) expect_tag(&k, vec[i][0], vec[i][1]);
}

/* a truncated tag is refused when one bit of the message or of the tag changes */
static void test_check_refuses_any_change(void **st)
{
    (void)st;
    uint8_t key[16] = {1}, msg[20], tag[16];
    for (unsigned i = 0; i < sizeof msg; i++) msg[i] = (uint8_t)(i * 7);
    rm_cmac_key_t k;
    rm_cmac_init(&k, key);
    rm_cmac(&k, msg, sizeof msg, tag);
    assert_int_equal(rm_cmac_check(&k, msg, sizeof msg, tag, 4), 1);
    for (unsigned bit = 0; bit < 8U * sizeof msg; bit++) {
        msg[bit / 8] ^= (uint8_t)(1U << (bit % 8));
        assert_int_equal(rm_cmac_check(&k, msg, sizeof msg, tag, 4), 0);
        msg[bit / 8] ^= (uint8_t)(1U << (bit % 8));
    }
    for (unsigned bit = 0; bit < 32U; bit++) {
        tag[bit / 8] ^= (uint8_t)(1U << (bit % 8));
        assert_int_equal(rm_cmac_check(&k, msg, sizeof msg, tag, 4), 0);
        tag[bit / 8] ^= (uint8_t)(1U << (bit % 8));
    }
    assert_int_equal(rm_cmac_check(&k, msg, sizeof msg, tag, 0), 0);
    assert_int_equal(rm_cmac_check(&k, msg, sizeof msg, tag, 17), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_aes_fips197),
        cmocka_unit_test(test_cmac_rfc4493),
        cmocka_unit_test(test_cmac_matches_cryptography),
        cmocka_unit_test(test_check_refuses_any_change),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
