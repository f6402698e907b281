/* C API of the sim plant: one double-precision Preisach channel, for C programs (the
 * firmware's CMocka tests and benchmarks use it as their oracle). Opaque handle, no globals.
 * Units: volts for inputs and amplitudes, normalized output units for outputs.
 * Weight matrices are row-major n x n, w[i*n + j] for the relay with alpha index i and
 * beta index j; only j <= i is used (alpha >= beta); entries must be >= 0.
 * Thresholds: thresholds_at_nodes = 0 puts them at cell centres,
 * t_k = -a_max + (k + 0.5) * 2 a_max / n; = 1 puts them on the nodes,
 * t_k = -a_max + k * 2 a_max / (n - 1). Functions returning int give 0 or a negative error. */
#ifndef REMNANT_SIM_C_H
#define REMNANT_SIM_C_H
#include <stdint.h>
#ifdef __cplusplus
extern "C" {
#endif

typedef struct rs_plant rs_plant;

/* Constructors return NULL on bad arguments (n < 2, a_max <= 0, negative weights). */
rs_plant *rs_plant_new_uniform(int n, double a_max, int thresholds_at_nodes);
/* Gaussian concentrated near the diagonal: w ~ exp(-((alpha-beta)/2 - mu)^2 / (2 s_w^2))
 * * exp(-((alpha+beta)/2)^2 / (2 s_c^2)), normalized so the weights sum to 1. */
rs_plant *rs_plant_new_gaussian(int n, double a_max, double mu, double s_w, double s_c,
                                int thresholds_at_nodes);
rs_plant *rs_plant_new_weights(int n, double a_max, const double *w, int thresholds_at_nodes);
void rs_plant_free(rs_plant *p);

int rs_plant_n(const rs_plant *p);
double rs_plant_a_max(const rs_plant *p);
/* Copy the n*n weights (row-major) into out (cap entries); returns n*n or a negative error. */
int rs_plant_weights(const rs_plant *p, double *out, int cap);

/* Output gain (a multiplier of the output, e.g. 1.2 for +20 %) and Gaussian sensor noise
 * added by rs_plant_measure (sigma = 0 turns it off; seeded, reproducible). */
void rs_plant_set_gain(rs_plant *p, double gain);
void rs_plant_set_noise(rs_plant *p, double sigma, uint64_t seed);

/* Interfaces: negative saturation (all relays -1), or a random one from a seeded random
 * history of `depth` decreasing alternating extrema. */
void rs_plant_set_negative_saturation(rs_plant *p);
void rs_plant_set_positive_saturation(rs_plant *p);
int rs_plant_set_random_interface(rs_plant *p, uint64_t seed, int depth);

/* Apply one input value (a monotone ramp to u is the same, the operator being rate
 * independent); returns the output after it, without noise. */
double rs_plant_apply(rs_plant *p, double u);
double rs_plant_output(const rs_plant *p);
/* Output plus sensor noise (the measurement the controller sees). */
double rs_plant_measure(rs_plant *p);
/* Remnant curve for the current interface: reset to reset_sign * a_max, pulse to A, back
 * to 0; the state is not changed. */
double rs_plant_remnant(const rs_plant *p, double A, int reset_sign);
/* Its upper-right slope d rho / dA in 1/V, from the weights (sim/README.md; at A = 0 on the side
 * the pulse of reset_sign moves into), gain included. NaN on bad arguments. */
double rs_plant_slope(const rs_plant *p, double A, int reset_sign);
/* The amplitude (V) whose remnant reaches y: the smallest |A| on the reachable side
 * ([0, a_max] for reset_sign = -1, [-a_max, 0] for +1), clamped to it. NaN on bad arguments. */
double rs_plant_rho_inv(const rs_plant *p, double y, int reset_sign);
/* The distinct remnant levels reachable after the reset (ascending): writes min(count, cap) of
 * them to out and returns count (call with cap = 0 to size out), or a negative error. */
int rs_plant_reachable_levels(const rs_plant *p, int reset_sign, double *out, int cap);

#ifdef __cplusplus
}
#endif
#endif
