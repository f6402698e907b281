/* Table blobs: a valid blob loads (zero copy); every kind of bad blob is rejected with its
 * own error code. The blob is written in C (support.c), so ctest needs no Python. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "support.h"

#define HOST_TOOL_UNIFORM_1000_CRC 0xea6ea6f1U

static _Alignas(8) uint8_t blob[RM_TABLE_BLOB_BYTES + 8];
static ts_cells_t cells;

static int setup(void **st)
{
    (void)st;
    ts_cells_uniform(&cells, 400.0);
    ts_write_blob(&cells, 0, 0, blob);
    return 0;
}

static void wr32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); p[2] = (uint8_t)(v >> 16); p[3] = (uint8_t)(v >> 24);
}

static void test_valid(void **st)
{
    (void)st;
    rm_table_t t;
    assert_int_equal(rm_table_from_blob(blob, RM_TABLE_BLOB_BYTES, &t), 0);
    assert_ptr_equal((const void *)t.everett, (const void *)(blob + RM_TABLE_HEADER_SIZE)); /* zero copy */
    assert_int_equal(t.a_max, RM_VOLTS(400));
    assert_int_equal(t.levels, RM_MODEL_LEVELS);
    assert_int_equal(rm_table_at(&t, RM_MODEL_LEVELS - 1, 0), RM_EV_ONE);
    assert_int_equal(t.gain, RM_GAIN_ONE);
}

static void expect(uint8_t *b, size_t len, int err)
{
    rm_table_t t;
    memset(&t, 0xA5, sizeof(t));
    rm_table_t before = t;
    assert_int_equal(rm_table_from_blob(b, len, &t), -err);
    assert_memory_equal(&t, &before, sizeof(t)); /* untouched on error */
}

static void with_change(size_t off, const uint8_t *bytes, size_t nb, int fix_crc, int err)
{
    static _Alignas(8) uint8_t b[RM_TABLE_BLOB_BYTES];
    memcpy(b, blob, RM_TABLE_BLOB_BYTES);
    memcpy(b + off, bytes, nb);
    if (fix_crc) {
        ts_fix_crc(b, RM_TABLE_BLOB_BYTES);
    }
    expect(b, RM_TABLE_BLOB_BYTES, err);
}

static void test_bad(void **st)
{
    (void)st;
    rm_table_t t;
    assert_int_equal(rm_table_from_blob(NULL, 10, &t), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_table_from_blob(blob, RM_TABLE_BLOB_BYTES, NULL), -RM_ERR_INVALID_ARGUMENT);
    expect(blob, 10, RM_ERR_BLOB_LENGTH);
    expect(blob, RM_TABLE_BLOB_BYTES - 4, RM_ERR_BLOB_LENGTH);
    expect(blob, RM_TABLE_BLOB_BYTES + 4, RM_ERR_BLOB_LENGTH);
    with_change(0, (const uint8_t *)"RMEX", 4, 1, RM_ERR_BLOB_MAGIC);
    const uint8_t v2[2] = {2, 0};
    with_change(4, v2, 2, 1, RM_ERR_BLOB_VERSION);
    const uint8_t l32[2] = {32, 0};
    with_change(8, l32, 2, 1, RM_ERR_BLOB_LEVELS);
    const uint8_t fb[1] = {29};
    with_change(10, fb, 1, 1, RM_ERR_BLOB_FORMAT);
    const uint8_t lay[1] = {1};
    with_change(14, lay, 1, 1, RM_ERR_BLOB_FORMAT);
    uint8_t pl[4];
    wr32(pl, RM_TABLE_PAYLOAD_BYTES - 4);
    with_change(28, pl, 4, 1, RM_ERR_BLOB_LENGTH);
    /* CRC: flip one payload bit without fixing the CRC; and a header bit */
    const uint8_t junk[1] = {0x5A};
    with_change(RM_TABLE_HEADER_SIZE + 100, junk, 1, 0, RM_ERR_BLOB_CRC);
    with_change(40, junk, 1, 0, RM_ERR_BLOB_CRC);
    /* A_max: 0, negative, above RM_A_MAX_LIMIT (2000 V) */
    uint8_t am[4];
    wr32(am, 0);
    with_change(16, am, 4, 1, RM_ERR_BLOB_A_MAX);
    wr32(am, (uint32_t)(int32_t)-RM_VOLTS(400));
    with_change(16, am, 4, 1, RM_ERR_BLOB_A_MAX);
    wr32(am, (uint32_t)(RM_A_MAX_LIMIT + 1));
    with_change(16, am, 4, 1, RM_ERR_BLOB_A_MAX);
    wr32(am, (uint32_t)RM_A_MAX_LIMIT); /* the limit itself is fine */
    {
        static _Alignas(8) uint8_t b[RM_TABLE_BLOB_BYTES];
        memcpy(b, blob, sizeof(b));
        memcpy(b + 16, am, 4);
        ts_fix_crc(b, sizeof(b));
        assert_int_equal(rm_table_from_blob(b, sizeof(b), &t), 0);
    }
    /* gain <= 0 */
    wr32(am, 0);
    with_change(20, am, 4, 1, RM_ERR_BLOB_FORMAT);
    /* non-monotone: make one interior value larger (a negative neighbouring cell mass) */
    {
        const size_t i = 30, j = 10;
        const size_t off = RM_TABLE_HEADER_SIZE + 4 * (i * (i + 1) / 2 + j);
        uint32_t v = (uint32_t)blob[off] | ((uint32_t)blob[off + 1] << 8) | ((uint32_t)blob[off + 2] << 16) |
                     ((uint32_t)blob[off + 3] << 24);
        wr32(pl, v + 1000000U); /* > one cell mass */
        with_change(off, pl, 4, 1, RM_ERR_BLOB_MONOTONE);
        /* a nonzero diagonal */
        const size_t offd = RM_TABLE_HEADER_SIZE + 4 * (5 * 6 / 2 + 5);
        wr32(pl, 1);
        with_change(offd, pl, 4, 1, RM_ERR_BLOB_MONOTONE);
    }
    /* misaligned payload */
    memmove(blob + 1, blob, RM_TABLE_BLOB_BYTES);
    expect(blob + 1, RM_TABLE_BLOB_BYTES, RM_ERR_BLOB_ALIGNMENT);
    memmove(blob, blob + 1, RM_TABLE_BLOB_BYTES);
    assert_int_equal(rm_table_from_blob(blob, RM_TABLE_BLOB_BYTES, &t), 0);
}

static void test_crc(void **st)
{
    (void)st;
    /* the standard check value of CRC-32/ISO-HDLC (= zlib.crc32) */
    assert_int_equal(rm_crc32(0, (const uint8_t *)"123456789", 9), 0xCBF43926U);
    const uint32_t a = rm_crc32(0, (const uint8_t *)"1234", 4);
    assert_int_equal(rm_crc32(a, (const uint8_t *)"56789", 5), 0xCBF43926U);
}

/* The paper plant (sim, n = 1000 uniform, centres) through the C test writer gives exactly the
 * blob `remnant table build --weights uniform --a-max 400` writes (host_tools/remnant/table_blob.py;
 * tests/python/test_table_blob.py pins the same bytes by SHA-256): same CRC. */
static void test_same_as_host_tool(void **st)
{
    (void)st;
    static _Alignas(8) uint8_t b[RM_TABLE_BLOB_BYTES];
    static ts_cells_t c;
    rs_plant *p = rs_plant_new_uniform(1000, 400.0, 0);
    assert_non_null(p);
    ts_cells_from_plant(&c, p);
    rs_plant_free(p);
    ts_write_blob(&c, 0, 0, b);
    const uint32_t crc = (uint32_t)b[60] | ((uint32_t)b[61] << 8) | ((uint32_t)b[62] << 16) | ((uint32_t)b[63] << 24);
    assert_int_equal(crc, HOST_TOOL_UNIFORM_1000_CRC);
    rm_table_t t;
    assert_int_equal(rm_table_from_blob(b, sizeof(b), &t), 0);
}

/* The built-in default table (rm_table_build_uniform): a valid blob of the uniform density,
 * F[i][j] = ((i - j) / (n - 1))^2, for any A_max up to the limit; refuses what it cannot build. */
static void test_build_uniform(void **st)
{
    (void)st;
    static _Alignas(8) uint8_t b[RM_TABLE_BLOB_BYTES + 4];
    rm_table_t t;
    const int32_t amaxes[] = {RM_VOLT_ONE, RM_VOLTS(400), RM_VOLTS(1500), RM_A_MAX_LIMIT};
    for (size_t k = 0; k < sizeof amaxes / sizeof amaxes[0]; k++) {
        memset(&t, 0, sizeof t);
        assert_int_equal(rm_table_build_uniform(b, RM_TABLE_BLOB_BYTES, amaxes[k], &t), 0);
        assert_int_equal(t.a_max, amaxes[k]);
        assert_int_equal(t.gain, RM_GAIN_ONE);
        assert_int_equal(t.offset, 0);
        assert_ptr_equal(t.everett, (const int32_t *)(const void *)(b + RM_TABLE_HEADER_SIZE));
        assert_int_equal(rm_table_at(&t, RM_MODEL_LEVELS - 1, 0), RM_EV_ONE);
        assert_int_equal(rm_table_at(&t, 5, 5), 0);
        const int64_t n1 = RM_MODEL_LEVELS - 1;
        assert_int_equal(rm_table_at(&t, 21, 0), (int32_t)((21 * 21 * ((int64_t)1 << 30) + n1 * n1 / 2) / (n1 * n1)));
        rm_table_t again;
        assert_int_equal(rm_table_from_blob(b, RM_TABLE_BLOB_BYTES, &again), 0);
    }
    /* the same values as the test writer's uniform density, within its cumulative rounding of
     * the cell masses (<= 1 LSB per row of cells summed) */
    static _Alignas(8) uint8_t w[RM_TABLE_BLOB_BYTES];
    ts_cells_t c;
    ts_cells_uniform(&c, 400.0);
    ts_write_blob(&c, 1.0, 0, w);
    rm_table_t tw;
    assert_int_equal(rm_table_from_blob(w, sizeof w, &tw), 0);
    assert_int_equal(rm_table_build_uniform(b, RM_TABLE_BLOB_BYTES, RM_VOLTS(400), &t), 0);
    for (unsigned i = 0; i < RM_MODEL_LEVELS; i += 3)
        for (unsigned j = 0; j <= i; j += 2) assert_true(abs(rm_table_at(&t, i, j) - rm_table_at(&tw, i, j)) <= RM_MODEL_LEVELS);
    /* refusals; out untouched */
    memset(&t, 0x5A, sizeof t);
    const rm_table_t before = t;
    assert_int_equal(rm_table_build_uniform(b, RM_TABLE_BLOB_BYTES, 0, &t), -RM_ERR_BLOB_A_MAX);
    assert_int_equal(rm_table_build_uniform(b, RM_TABLE_BLOB_BYTES, RM_VOLT_ONE - 1, &t), -RM_ERR_BLOB_A_MAX);
    assert_int_equal(rm_table_build_uniform(b, RM_TABLE_BLOB_BYTES, RM_A_MAX_LIMIT + 1, &t), -RM_ERR_BLOB_A_MAX);
    assert_int_equal(rm_table_build_uniform(b, RM_TABLE_BLOB_BYTES - 1, RM_VOLTS(400), &t), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_table_build_uniform(NULL, RM_TABLE_BLOB_BYTES, RM_VOLTS(400), &t), -RM_ERR_INVALID_ARGUMENT);
    assert_int_equal(rm_table_build_uniform(b + 2, RM_TABLE_BLOB_BYTES, RM_VOLTS(400), &t), -RM_ERR_BLOB_ALIGNMENT);
    assert_memory_equal(&t, &before, sizeof t);
    assert_int_equal(rm_table_build_uniform(b, RM_TABLE_BLOB_BYTES, RM_VOLTS(400), NULL), 0); /* blob only */
}

/* rm_core_strerror: the schema's text, for a code negated or not; never NULL. */
static void test_strerror(void **st)
{
    (void)st;
    assert_string_equal(rm_core_strerror(0), "no error");
    assert_string_equal(rm_core_strerror(-RM_ERR_BLOB_CRC), "table blob: CRC-32 mismatch");
    assert_string_equal(rm_core_strerror(RM_ERR_BLOB_CRC), "table blob: CRC-32 mismatch");
    for (int e = RM_ERR_INVALID_ARGUMENT; e <= RM_ERR_STATE; e++) {
        assert_non_null(rm_core_strerror(-e));
        assert_string_not_equal(rm_core_strerror(-e), "unknown error");
    }
    assert_string_equal(rm_core_strerror(-1000), "unknown error");
    assert_non_null(rm_core_strerror(INT32_MIN));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_valid, setup),
        cmocka_unit_test_setup(test_bad, setup),
        cmocka_unit_test(test_crc),
        cmocka_unit_test(test_same_as_host_tool),
        cmocka_unit_test(test_build_uniform),
        cmocka_unit_test(test_strerror),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
