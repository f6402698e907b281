/* remnant-node: the remnant-control node on Linux (SocketCAN, CAN FD).
 *   remnant-node --bus vcan0 --node 0 --channels 256 --tick-us 1000 --amplifiers 8 --table t.bin
 * See --help. */
#define _GNU_SOURCE
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "keyfile.h"
#include "loop.h"
#include "node.h"
#include "options.h"
#include "socketcan.h"
#include "state.h"
#include "tablefile.h"

static rm_node_t g_node; /* large (per-channel state): static, not on the stack */
static _Alignas(4) uint8_t g_builtin_table[RM_TABLE_BLOB_BYTES]; /* --table not given */

int main(int argc, char **argv)
{
    rm_node_options_t opts;
    rm_core_config_t cfg;
    rm_table_t table;
    rm_loop_stats_t stats;
    rm_loop_app_t app;
    uint8_t *blob = NULL;
    uint32_t ids[RM_CAN_RX_IDS];
    size_t n_ids;
    char msg[256];
    int fd;
    int r;

    setvbuf(stdout, NULL, _IOLBF, 0);
    r = rm_options_parse(&opts, argc, argv, stdout, stderr);
    if (r == RM_OPTS_EXIT_OK) {
        return 0;
    }
    if (r != RM_OPTS_OK) {
        return 2;
    }
    if (opts.table != NULL) {
        r = rm_tablefile_load(opts.table, &table, &blob, msg, sizeof msg);
    } else {
        r = rm_table_build_uniform(g_builtin_table, sizeof g_builtin_table,
                                   RM_DEFAULT_A_MAX_V * RM_VOLT_ONE, &table);
        if (r != 0) {
            snprintf(msg, sizeof msg, "built-in table rejected: %s (error %d)",
                     rm_core_strerror(r), r);
        }
    }
    if (r != 0) {
        fprintf(stderr, "remnant-node: %s\n", msg);
        return 1;
    }

    rm_core_config_default(&cfg);
    cfg.table = &table;
    cfg.channels = opts.channels;
    cfg.n_amp = opts.amplifiers;
    r = rm_core_init(&g_node.core, &cfg);
    if (r != 0) {
        fprintf(stderr, "remnant-node: cannot start the controller core: %s (error %d)\n",
                rm_core_strerror(r), r);
        free(blob);
        return 1;
    }
    r = rm_can_glue_init(&g_node.glue, opts.node, opts.channels, rm_loop_now_us());
    if (r != 0) {
        fprintf(stderr, "remnant-node: cannot start the CAN glue: %s (error %d)\n",
                rm_core_strerror(r), r);
        free(blob);
        return 1;
    }
    if (opts.key_file != NULL) {
        uint8_t key[16];
        if (rm_keyfile_load(opts.key_file, key, msg, sizeof msg) != 0) {
            fprintf(stderr, "remnant-node: %s\n", msg);
            free(blob);
            return 1;
        }
        rm_can_set_key(&g_node.glue, key);
        memset(key, 0, sizeof key);
    }
    int restored = 0;
    if (opts.state != NULL) {
        if (rm_state_load(opts.state, &g_node, &restored, msg, sizeof msg) != 0) {
            fprintf(stderr, "remnant-node: %s\n", msg);
            free(blob);
            return 1;
        }
        g_node.state_path = opts.state;
        g_node.state_next_us = rm_loop_now_us();
    }
    if (opts.canopen_ids) {
        (void)rm_can_set_bases(&g_node.glue, rm_can_bases_canopen()); /* a valid built-in layout */
    }
    n_ids = rm_can_rx_ids(&g_node.glue, ids, sizeof ids / sizeof ids[0]);
    fd = rm_socketcan_open(opts.bus, ids, n_ids, msg, sizeof msg);
    if (fd < 0) {
        fprintf(stderr, "remnant-node: %s\n", msg);
        free(blob);
        return 1;
    }
    printf("remnant-node: node %u on %s: %u channels, %u amplifiers, tick %u us, table %s "
           "(A_max %d.%03d V), commands %s, identifiers %s\n",
           (unsigned)opts.node, opts.bus, (unsigned)opts.channels, (unsigned)opts.amplifiers,
           (unsigned)opts.tick_us, opts.table != NULL ? opts.table : "built-in uniform",
           (int)(table.a_max / RM_VOLT_ONE),
           (int)(((table.a_max % RM_VOLT_ONE) * 1000) / RM_VOLT_ONE),
           opts.key_file != NULL ? "authenticated" : "not authenticated (no --key-file)",
           opts.canopen_ids ? "canopen layout" : "schema layout");
    if (opts.state != NULL) {
        printf("remnant-node: state %s: %s\n", opts.state,
               restored ? "restored, engaged channels verified by a measurement" : "none yet, starting fresh");
    }

    app = rm_node_app(&g_node);
    r = rm_loop_run(fd, opts.tick_us, &app, &stats, msg, sizeof msg);
    if (opts.verbose || r != 0 || stats.stop_timed_out) {
        rm_can_counters_t cnt;
        rm_can_get_counters(&g_node.glue, &cnt);
        fprintf(stderr,
                "remnant-node: rx %llu tx %llu (segments %lu) retries %llu errors %llu ticks %llu "
                "late %llu rx-paused %llu dropped %lu\n",
                (unsigned long long)stats.rx_frames, (unsigned long long)stats.tx_frames,
                (unsigned long)cnt.tx_segments,
                (unsigned long long)stats.tx_retries, (unsigned long long)stats.tx_errors,
                (unsigned long long)stats.ticks, (unsigned long long)stats.late_ticks,
                (unsigned long long)stats.rx_deferred,
                (unsigned long)cnt.dropped);
    }
    if (r != 0) {
        fprintf(stderr, "remnant-node: %s\n", msg);
    } else if (stats.stop_timed_out) {
        fprintf(stderr, "remnant-node: shutdown timed out before every channel was at 0 V\n");
    } else {
        printf("remnant-node: stopped (signal %d), every channel at 0 V\n", stats.stop_signal);
    }
    free(blob);
    return (r != 0 || stats.stop_timed_out) ? 1 : 0;
}
