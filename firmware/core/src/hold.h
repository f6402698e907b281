/* remnant core: holding a shape, the core's side (src/hold.c; the law's side is
 * rm_law_hold_reading in law.h). Not part of the API. */
#ifndef REMNANT_HOLD_H
#define REMNANT_HOLD_H

#include "core_internal.h"

/* A measurement y of channel i in HOLD: reported; after CONVERGED it goes to the hold logic,
 * which may re-engage the channel from its held amplitude (state RESET) or fault it. */
void rm_ch_hold_reading(rm_core_t *c, uint16_t i, int32_t y);

#endif
