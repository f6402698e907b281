/* The toy plant (see toy_plant.h). */
#include "toy_plant.h"

#include <string.h>

int toy_plant_frame(toy_plant_t *p, const rm_can_frame_t *f, uint8_t out[RM_WIRE_MEASUREMENTS_LENGTH])
{
    rm_wire_drive_segments_t d;
    rm_wire_measurements_t m;
    if (rm_wire_drive_segments_unpack(&d, f->data, f->len) != 0) {
        return -1;
    }
    memset(&m, 0, sizeof m);
    m.seq = d.seq;
    for (unsigned k = 0; k < d.count; k++) {
        const uint16_t c = d.slot[k].channel;
        p->segments++;
        if (c >= p->channels) {
            p->faults++;
            continue;
        }
        if (rm_model_apply(&p->model[c], rm_volt_from_afrac(d.slot[k].voltage, p->a_max)) != 0) {
            p->faults++;
        }
        if (d.slot[k].measure) {
            m.slot[m.count].channel = c;
            m.slot[m.count].remnant = rm_model_output(&p->model[c]);
            m.count++;
            p->measured++;
        }
    }
    if (m.count == 0U) {
        return 0;
    }
    return rm_wire_measurements_pack(out, RM_WIRE_MEASUREMENTS_LENGTH, &m) == RM_WIRE_MEASUREMENTS_LENGTH ? 1 : -1;
}
