/* Command-line options of remnant-node. */
#ifndef REMNANT_PORT_LINUX_OPTIONS_H
#define REMNANT_PORT_LINUX_OPTIONS_H

#include <stdint.h>
#include <stdio.h>

typedef struct rm_node_options {
    const char *bus;        /* SocketCAN interface, e.g. "vcan0" */
    uint8_t node;           /* node number 0..15 (low 4 bits of every identifier) */
    uint16_t channels;      /* channels of this node, 1..1024 */
    uint32_t tick_us;       /* control loop period in microseconds */
    uint16_t amplifiers;    /* amplifiers shared by the channels (multiplexing), >= 1 */
    const char *table;      /* Everett table blob (remnant table build -o table.bin) */
    const char *key_file;   /* command key (32 hex digits): authenticated commands; NULL = off */
    int canopen_ids;        /* 1: the CANopen-clear identifier layout (rm_can_bases_canopen) */
    const char *state;      /* state file (targets, laws, parameters across restarts); NULL = none */
    int verbose;            /* print received/sent frame counts at exit */
} rm_node_options_t;

enum { RM_OPTS_OK = 0, RM_OPTS_EXIT_OK = 1, RM_OPTS_ERROR = 2 };

/* Parses argv into opts (defaults filled in). Returns RM_OPTS_OK, RM_OPTS_EXIT_OK after
 * printing --help to out, or RM_OPTS_ERROR after printing a message to err. */
int rm_options_parse(rm_node_options_t *opts, int argc, char **argv, FILE *out, FILE *err);

void rm_options_usage(FILE *f);

#endif
