/* remnant core: error codes.
 *
 * Every function of the core that can fail returns an int: 0 on success, or one of the codes
 * below NEGATED (libcanard style), e.g. `return -RM_ERR_INVALID_ARGUMENT;`. Functions that
 * return a count return it as a non-negative int, or a negated error code.
 * A function that fails leaves every object it was given unchanged unless its documentation
 * says otherwise. */
#ifndef REMNANT_ERROR_H
#define REMNANT_ERROR_H

#ifdef __cplusplus
extern "C" {
#endif

enum {
    RM_OK = 0,
    RM_ERR_INVALID_ARGUMENT = 1, /* NULL pointer, value out of its documented range */
    RM_ERR_DIV_ZERO = 2,         /* division by zero refused */
    RM_ERR_TINY_DENOMINATOR = 3, /* |denominator| below the caller's noise floor */
    RM_ERR_OVERFLOW = 4,         /* result does not fit its format */
    /* table blobs (rm_table_from_blob) */
    RM_ERR_BLOB_MAGIC = 5,     /* not a table blob */
    RM_ERR_BLOB_VERSION = 6,   /* unknown format version */
    RM_ERR_BLOB_LEVELS = 7,    /* grid levels != RM_MODEL_LEVELS */
    RM_ERR_BLOB_LENGTH = 8,    /* blob shorter/longer than header + payload, or bad payload length */
    RM_ERR_BLOB_CRC = 9,       /* CRC-32 mismatch */
    RM_ERR_BLOB_MONOTONE = 10, /* Everett table not monotone (a negative cell mass) or E(t,t) != 0 */
    RM_ERR_BLOB_A_MAX = 11,    /* A_max outside [1 V, RM_A_MAX_LIMIT] */
    RM_ERR_BLOB_FORMAT = 12,   /* Q formats / layout in the header differ from the firmware's */
    RM_ERR_BLOB_ALIGNMENT = 13, /* payload not 4-byte aligned (zero-copy view impossible) */
    /* core */
    RM_ERR_BAD_CHANNEL = 14, /* channel (or channel range) outside the node's channels */
    RM_ERR_BAD_OPCODE = 15,  /* unknown NodeCommand opcode */
    RM_ERR_BAD_LAW = 16,     /* unknown update law */
    RM_ERR_BAD_PARAM = 17,   /* unknown parameter id or value out of range */
    RM_ERR_STATE = 18,       /* operation not valid in the channel's current state */
    RM_ERR_CHANNELS_FAULTED = 19,     /* START refused: channels of the range are in FAULT */
    RM_ERR_HARD_LIMIT = 20,           /* beyond a hard limit of the build or node (limits.h) */
    RM_ERR_LAW_FAULT = 21,            /* the law stopped with FAULT (a fault cause) */
    RM_ERR_MEASUREMENTS_STOPPED = 22, /* no measurement for timeout_us while some were due */
    /* fault causes the core raises with the wire's codes of the CAN glue (same values) */
    RM_ERR_SENSOR_LOST = 36,          /* the sensor reported the channel lost */
    RM_ERR_MEASUREMENT_TIMEOUT = 37   /* the channel's measurement did not come within timeout_us */
};

/* Human-readable text of an error code, negated or not (the schema's text of the wire code;
 * "no error" for 0, "unknown error" for a code the wire does not know). Never NULL. */
const char *rm_core_strerror(int err);

#ifdef __cplusplus
}
#endif
#endif
