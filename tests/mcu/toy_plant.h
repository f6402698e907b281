/* The toy plant of the vector and bench programs (tests/mcu/vectors.c, bench/mcu/bench.c):
 * one model per channel takes each segment the node drives; the measured ones are answered
 * in one Measurements frame. */
#ifndef REMNANT_MCU_TOY_PLANT_H
#define REMNANT_MCU_TOY_PLANT_H

#include <stdint.h>

#include "remnant/can/glue.h"
#include "remnant/remnant_core.h"
#include "remnant_wire.h"

typedef struct toy_plant {
    rm_model_t *model; /* one per channel */
    uint16_t channels;
    int32_t a_max; /* the node's table's (Q20.11): Voltage raw is a fraction of it */
    uint32_t segments, measured;
    uint32_t faults; /* segments of a channel not the plant's, or a voltage its model refused */
} toy_plant_t;

/* Applies every segment of the DriveSegments frame f to its channel's model and packs the
 * measured channels' outputs into out. 1: out holds a Measurements frame; 0: nothing was
 * measured; -1: f does not unpack or the answer does not pack. */
int toy_plant_frame(toy_plant_t *p, const rm_can_frame_t *f, uint8_t out[RM_WIRE_MEASUREMENTS_LENGTH]);

#endif
