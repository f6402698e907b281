/* Command-line options of remnant-node (getopt_long). */
#define _GNU_SOURCE
#include "options.h"

#include <errno.h>
#include <getopt.h>
#include <stdlib.h>
#include <string.h>

#include "remnant/core.h"
#include "remnant_wire.h"
#include "tablefile.h"

#define DEFAULT_BUS "vcan0"
#define DEFAULT_CHANNELS (RM_MAX_CHANNELS < 256 ? RM_MAX_CHANNELS : 256)
#define DEFAULT_TICK_US 1000u
#define DEFAULT_AMPLIFIERS 8u

void rm_options_usage(FILE *f)
{
    fprintf(f,
            "Usage: remnant-node [OPTIONS]\n"
            "Remnant-control node: drives the piezo pixels of a hysteretic deformable mirror\n"
            "over CAN FD (SocketCAN), protocol in protocol/remnant.dbc.\n"
            "\n"
            "Options:\n"
            "  -b, --bus IFACE       SocketCAN interface (default " DEFAULT_BUS ")\n"
            "  -n, --node N          node number 0..15, the low 4 bits of its CAN ids (default 0)\n"
            "  -c, --channels C      channels (pixels) of this node, 1..%u (default %u)\n"
            "  -t, --tick-us T       control loop period in microseconds, 50..1000000\n"
            "                        (default %u)\n"
            "  -a, --amplifiers K    amplifiers shared by the channels (at most K channels are\n"
            "                        driven at once), 1..C (default %u)\n"
            "  -T, --table PATH      Everett table blob written by `remnant table build -o PATH`\n"
            "                        (default: built-in uniform Preisach table, A_max %d V)\n"
            "  -k, --key-file PATH   command key, 32 hex digits (`openssl rand -hex 16`): commands\n"
            "                        that move the mirror must then be SecuredCommand /\n"
            "                        SecuredTargets signed with it (remnant --key-file /\n"
            "                        REMNANT_KEY_FILE); default: no key, no authentication\n"
            "  -s, --state FILE      keep targets, laws, parameters and the engaged channels in\n"
            "                        FILE (written atomically when they change); a restarted\n"
            "                        node restores them, verifies each engaged channel with a\n"
            "                        measurement only (no pulse) and re-engages those outside\n"
            "                        tol (default: nothing kept, a restart starts all IDLE)\n"
            "  -i, --ids LAYOUT      identifier layout: schema (default: protocol/remnant.dbc, what\n"
            "                        the remnant host tools speak) or canopen (clear of CANopen's\n"
            "                        predefined identifiers, NodeError 0x010 above all routine\n"
            "                        traffic, drive 0x680, measurements 0x690, status 0x6A0,\n"
            "                        heartbeat 0x780, commands 0x020..0x06F; + node)\n"
            "  -v, --verbose         print frame counters at exit\n"
            "  -V, --version         print the firmware and protocol versions and exit\n"
            "  -h, --help            show this help and exit\n"
            "\n"
            "Stops on SIGTERM/SIGINT after ramping every channel to 0 V. Exit status: 0 on a\n"
            "clean stop, 1 on a runtime error (CAN bus missing, bad table), 2 on bad options.\n",
            (unsigned)RM_MAX_CHANNELS, (unsigned)DEFAULT_CHANNELS, DEFAULT_TICK_US,
            DEFAULT_AMPLIFIERS, RM_DEFAULT_A_MAX_V);
}

static int parse_u32(const char *s, unsigned long lo, unsigned long hi, uint32_t *out)
{
    char *end = NULL;
    errno = 0;
    if (s == NULL || *s == '\0' || *s == '-') {
        return -1;
    }
    unsigned long v = strtoul(s, &end, 0);
    if (errno != 0 || end == s || *end != '\0' || v < lo || v > hi) {
        return -1;
    }
    *out = (uint32_t)v;
    return 0;
}

int rm_options_parse(rm_node_options_t *opts, int argc, char **argv, FILE *out, FILE *err)
{
    static const struct option longopts[] = {
        {"bus", required_argument, NULL, 'b'},
        {"node", required_argument, NULL, 'n'},
        {"channels", required_argument, NULL, 'c'},
        {"tick-us", required_argument, NULL, 't'},
        {"amplifiers", required_argument, NULL, 'a'},
        {"table", required_argument, NULL, 'T'},
        {"key-file", required_argument, NULL, 'k'},
        {"state", required_argument, NULL, 's'},
        {"ids", required_argument, NULL, 'i'},
        {"verbose", no_argument, NULL, 'v'},
        {"help", no_argument, NULL, 'h'},
        {"version", no_argument, NULL, 'V'},
        {NULL, 0, NULL, 0},
    };
    uint32_t v = 0;
    int amplifiers_given = 0;

    memset(opts, 0, sizeof *opts);
    opts->bus = DEFAULT_BUS;
    opts->channels = (uint16_t)DEFAULT_CHANNELS;
    opts->tick_us = DEFAULT_TICK_US;
    opts->amplifiers = DEFAULT_AMPLIFIERS;

    optind = 1;
    opterr = 0;
    for (;;) {
        int c = getopt_long(argc, argv, ":b:n:c:t:a:T:k:s:i:vhV", longopts, NULL);
        if (c == -1) {
            break;
        }
        switch (c) {
        case 'b':
            if (optarg[0] == '\0' || strlen(optarg) >= 16) {
                fprintf(err, "remnant-node: bad --bus '%s' (an interface name, 1..15 chars)\n",
                        optarg);
                return RM_OPTS_ERROR;
            }
            opts->bus = optarg;
            break;
        case 'n':
            if (parse_u32(optarg, 0, 15, &v) != 0) {
                fprintf(err, "remnant-node: bad --node '%s' (0..15)\n", optarg);
                return RM_OPTS_ERROR;
            }
            opts->node = (uint8_t)v;
            break;
        case 'c':
            if (parse_u32(optarg, 1, RM_MAX_CHANNELS, &v) != 0) {
                fprintf(err, "remnant-node: bad --channels '%s' (1..%u)\n", optarg,
                        (unsigned)RM_MAX_CHANNELS);
                return RM_OPTS_ERROR;
            }
            opts->channels = (uint16_t)v;
            break;
        case 't':
            if (parse_u32(optarg, 50, 1000000, &v) != 0) {
                fprintf(err, "remnant-node: bad --tick-us '%s' (50..1000000)\n", optarg);
                return RM_OPTS_ERROR;
            }
            opts->tick_us = v;
            break;
        case 'a':
            if (parse_u32(optarg, 1, 1024, &v) != 0) {
                fprintf(err, "remnant-node: bad --amplifiers '%s' (1..1024)\n", optarg);
                return RM_OPTS_ERROR;
            }
            opts->amplifiers = (uint16_t)v;
            amplifiers_given = 1;
            break;
        case 'T':
            opts->table = optarg;
            break;
        case 'k':
            opts->key_file = optarg;
            break;
        case 'i':
            if (strcmp(optarg, "schema") != 0 && strcmp(optarg, "canopen") != 0) {
                fprintf(err, "remnant-node: bad --ids '%s' (schema or canopen)\n", optarg);
                return RM_OPTS_ERROR;
            }
            opts->canopen_ids = strcmp(optarg, "canopen") == 0;
            break;
        case 's':
            if (optarg[0] == '\0') {
                fprintf(err, "remnant-node: bad --state '' (a file path)\n");
                return RM_OPTS_ERROR;
            }
            opts->state = optarg;
            break;
        case 'v':
            opts->verbose = 1;
            break;
        case 'h':
            rm_options_usage(out);
            return RM_OPTS_EXIT_OK;
        case 'V':
            fprintf(out, "remnant-node %s (protocol %d, up to %u channels)\n", RM_FIRMWARE_VERSION,
                    (int)RM_WIRE_PROTOCOL_VERSION, (unsigned)RM_MAX_CHANNELS);
            return RM_OPTS_EXIT_OK;
        case ':':
            fprintf(err, "remnant-node: option '%s' needs a value (see --help)\n",
                    argv[optind - 1]);
            return RM_OPTS_ERROR;
        default:
            fprintf(err, "remnant-node: unknown option '%s' (see --help)\n", argv[optind - 1]);
            return RM_OPTS_ERROR;
        }
    }
    if (optind < argc) {
        fprintf(err, "remnant-node: unexpected argument '%s' (see --help)\n", argv[optind]);
        return RM_OPTS_ERROR;
    }
    if (opts->amplifiers > opts->channels) {
        if (amplifiers_given) {
            fprintf(err, "remnant-node: --amplifiers %u exceeds --channels %u\n",
                    (unsigned)opts->amplifiers, (unsigned)opts->channels);
            return RM_OPTS_ERROR;
        }
        opts->amplifiers = opts->channels;
    }
    return RM_OPTS_OK;
}
