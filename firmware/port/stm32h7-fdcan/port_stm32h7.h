/* STM32H7 FDCAN port: what main.c uses beyond the port contract (remnant/port.h). */
#ifndef REMNANT_PORT_STM32H7_H
#define REMNANT_PORT_STM32H7_H

#include <stdint.h>

#include "remnant/port.h"

/* 1: this node drives its amplifiers and reads its sensors itself (DriveSegments applied
 * locally, measurements fed back to the glue); 0: amplifiers and sensors are on the bus. */
#ifndef PORT_HAS_AMPLIFIERS
#define PORT_HAS_AMPLIFIERS 1
#endif

/* Clocks, pins, the microsecond timer; before anything else. */
void port_init(void);

/* The node's A_max (Q20.11), for the DAC scaling of rm_port_amp_ramp. */
void port_amp_set_range(int32_t a_max_q11);

/* Local amplifiers: apply a DriveSegments frame the glue handed out (rm_port_amp_ramp per
 * segment, in order) and note its measured segments, due when their ramp has ended. */
void port_local_drive(const rm_can_frame_t *frame, uint32_t now_us);

/* Local sensors: 1 and a Measurements frame (for rm_can_handle_frame) of the measured
 * segments whose ramps have ended, 0 if none is due. */
int port_local_measurements(uint32_t now_us, rm_can_frame_t *out);

#endif
