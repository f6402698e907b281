/* The consumer of an installed remnant firmware (CMakeLists.txt): a node of the package's
 * channel count on the port contract, a fake bus in memory: SET_TARGET_ALL and START arrive,
 * the node must answer both with a zero CommandAck and drive (DriveSegments frames), then shut
 * down to 0 V (RM_PORT_STOPPED). Prints what it saw; exit 0 only if all of that happened. */
#include <stdio.h>

#include "remnant/can/glue.h"
#include "remnant/port.h"
#include "remnant/remnant_core.h"

static rm_core_t core;
static rm_can_glue_t glue;
static rm_table_t table;
static _Alignas(4) uint8_t blob[RM_TABLE_BLOB_BYTES];
static uint32_t now;
static rm_can_frame_t inbox[2];
static unsigned in_n, in_next, acks_ok, acks_bad, drive_frames;

uint32_t rm_port_now_us(void) { return now; }
int rm_port_can_open(const uint32_t *ids, size_t n) { return ids != NULL && n > 0U ? 0 : -1; }
uint32_t rm_port_rx_lost(void) { return 0; }
const uint8_t *rm_port_table_blob(size_t *len) { *len = 0; return NULL; }
int rm_port_amp_ramp(uint16_t channel, int32_t volt_q11, uint16_t slew_v_per_ms)
{
    (void)channel, (void)volt_q11, (void)slew_v_per_ms;
    return 0;
}
int rm_port_stop_requested(void) { return now > 300000U; } /* 300 ms of driving, then shut down */
void rm_port_sleep_us(uint32_t us) { now += us > 0U ? us : 1U; }

int rm_port_can_receive(rm_can_frame_t *frame)
{
    if (in_next == in_n) {
        return 0;
    }
    *frame = inbox[in_next++];
    return 1;
}

int rm_port_can_send(const rm_can_frame_t *frame)
{
    const uint32_t base = rm_can_base(frame->id);
    if (base == RM_WIRE_COMMAND_ACK_BASE) {
        rm_wire_command_ack_t a;
        if (rm_wire_command_ack_unpack(&a, frame->data, frame->len) == 0 && a.result == 0) {
            acks_ok++;
        } else {
            acks_bad++;
        }
    } else if (base == RM_WIRE_DRIVE_SEGMENTS_BASE) {
        drive_frames++;
    }
    return RM_PORT_SENT;
}

static void command(uint8_t opcode, uint8_t seq, int32_t value)
{
    const rm_wire_node_command_t c = {.opcode = opcode, .seq = seq, .value = value};
    inbox[in_n].id = rm_can_id(RM_WIRE_NODE_COMMAND_BASE, 0);
    inbox[in_n].fd = 1U;
    inbox[in_n].len = (uint8_t)rm_wire_node_command_pack(inbox[in_n].data, sizeof inbox[in_n].data, &c);
    in_n++;
}

int main(void)
{
    rm_core_config_t cfg;
    if (rm_table_build_uniform(blob, sizeof blob, 200 * RM_VOLT_ONE, &table) != 0) {
        return 1;
    }
    rm_core_config_default(&cfg);
    cfg.table = &table;
    if (cfg.channels != CONSUMER_MAX_CHANNELS || rm_core_init(&core, &cfg) != 0 ||
        rm_can_glue_init(&glue, 0, cfg.channels, now) != 0) {
        fprintf(stderr, "consumer: node setup failed (channels %u, package %d)\n", cfg.channels,
                CONSUMER_MAX_CHANNELS);
        return 1;
    }
    command(RM_OP_SET_TARGET_ALL, 1, 300000);
    command(RM_OP_START, 2, 0);
    rm_port_service_t s = {.core = &core, .glue = &glue, .stop_grace_us = 2000000U};
    int r = RM_PORT_RUNNING;
    while (r == RM_PORT_RUNNING && now < 5000000U) {
        r = rm_port_service(&s, now);
        rm_port_sleep_us(rm_port_service_idle_us(&s, now));
    }
    printf("consumer: %u channels, acks ok %u bad %u, drive frames %u, %s at %u us\n", cfg.channels,
           acks_ok, acks_bad, drive_frames, r == RM_PORT_STOPPED ? "stopped" : "NOT stopped", now);
    return acks_ok == 2U && acks_bad == 0U && drive_frames > 0U && r == RM_PORT_STOPPED ? 0 : 1;
}
