/* Negative control of tests/mcu/check_nofp: an image that uses floating point on purpose
 * (soft-float helpers on Cortex-M0+/M3, FPU instructions on Cortex-M7). check_nofp must
 * reject it, or the check itself is broken. Never run. */
#include <stdint.h>

#include "vec_out.h"

volatile int32_t g_probe_in = 3;

int main(void)
{
    const double v = (double)g_probe_in * 1.5;
    vec_int("probe", (int64_t)(v / 0.7));
    return 0;
}
