/* Test support: see support.h. */
#include "support.h"

#include <math.h>
#include <string.h>

static double node(const ts_cells_t *c, int k) { return -c->a_max + k * (2.0 * c->a_max / TS_CELLS); }

void ts_cells_uniform(ts_cells_t *c, double a_max)
{
    c->a_max = a_max;
    double tot = 0;
    for (int p = 0; p < TS_CELLS; p++) {
        for (int q = 0; q < TS_CELLS; q++) {
            c->m[p * TS_CELLS + q] = q < p ? 1.0 : (q == p ? 0.5 : 0.0);
            tot += c->m[p * TS_CELLS + q];
        }
    }
    for (int k = 0; k < TS_CELLS * TS_CELLS; k++) {
        c->m[k] /= tot;
    }
}

static int cell_of(const ts_cells_t *c, double t)
{
    int k = (int)floor((t + c->a_max) / (2.0 * c->a_max / TS_CELLS));
    return k < 0 ? 0 : (k >= TS_CELLS ? TS_CELLS - 1 : k);
}

void ts_cells_from_plant(ts_cells_t *c, const rs_plant *p)
{
    const int n = rs_plant_n(p);
    const double a = rs_plant_a_max(p);
    static double w[1100 * 1100];
    rs_plant_weights(p, w, n * n);
    memset(c, 0, sizeof(*c));
    c->a_max = a;
    const double hf = 2.0 * a / n;
    for (int i = 0; i < n; i++) {
        const int ci = cell_of(c, -a + (i + 0.5) * hf);
        for (int j = 0; j <= i; j++) {
            const int cj = cell_of(c, -a + (j + 0.5) * hf);
            c->m[ci * TS_CELLS + (cj <= ci ? cj : ci)] += w[i * n + j];
        }
    }
}

double ts_cells_total(const ts_cells_t *c)
{
    double t = 0;
    for (int k = 0; k < TS_CELLS * TS_CELLS; k++) {
        t += c->m[k];
    }
    return t;
}

void ts_fine_weights(const ts_cells_t *c, int m, double *out)
{
    const int nf = TS_CELLS * m;
    for (int i = 0; i < nf; i++) {
        for (int j = 0; j < nf; j++) {
            const int p = i / m, q = j / m;
            double v = 0;
            if (j <= i) {
                if (q < p) {
                    v = c->m[p * TS_CELLS + q] / (double)(m * m);
                } else {
                    v = c->m[p * TS_CELLS + p] / (double)(m * (m + 1) / 2);
                }
            }
            out[i * nf + j] = v;
        }
    }
}

void ts_everett_nodes(const ts_cells_t *c, double *F)
{
    for (int j = 0; j < TS_N; j++) {
        F[j * TS_N + j] = 0;
        for (int i = j + 1; i < TS_N; i++) {
            double s = F[(i - 1) * TS_N + j];
            for (int q = j; q <= i - 1; q++) {
                s += c->m[(i - 1) * TS_CELLS + q];
            }
            F[i * TS_N + j] = s;
        }
    }
}

void ts_fix_crc(uint8_t *buf, size_t len) { rm_table_put_crc(buf, len); }

void ts_write_blob(const ts_cells_t *c, double gain_override, double offset, uint8_t *buf)
{
    const double tot = ts_cells_total(c);
    /* integer cell masses (Q1.30 of the normalized total), then exact integer sums */
    static int64_t mq[TS_CELLS * TS_CELLS];
    /* cumulative rounding: every mass >= 0 and the total is exactly 1.0 */
    double acc = 0;
    int64_t prev = 0;
    for (int k = 0; k < TS_CELLS * TS_CELLS; k++) {
        acc += c->m[k] / tot * (double)RM_EV_ONE;
        const int64_t r = llround(acc);
        mq[k] = r - prev;
        prev = r;
    }
    memset(buf, 0, RM_TABLE_BLOB_BYTES);
    rm_table_put_header(buf, ts_qv(c->a_max), (int32_t)llround((gain_override > 0 ? gain_override : tot) * RM_GAIN_ONE),
                        ts_qy(offset));
    static int64_t F[TS_N * TS_N];
    for (int j = 0; j < TS_N; j++) {
        F[j * TS_N + j] = 0;
        for (int i = j + 1; i < TS_N; i++) {
            int64_t s = F[(i - 1) * TS_N + j];
            for (int q = j; q <= i - 1; q++) {
                s += mq[(i - 1) * TS_CELLS + q];
            }
            F[i * TS_N + j] = s;
        }
    }
    for (int i = 0; i < TS_N; i++) {
        for (int j = 0; j <= i; j++) {
            rm_table_put_value(buf, (unsigned)i, (unsigned)j, (int32_t)F[i * TS_N + j]);
        }
    }
    ts_fix_crc(buf, RM_TABLE_BLOB_BYTES);
}

int32_t ts_qv(double v) { return (int32_t)llround(v * RM_VOLT_ONE); }
int32_t ts_qy(double y) { return (int32_t)llround(y * RM_Y_ONE); }

static double ov(double lo1, double hi1, double lo2, double hi2)
{
    const double lo = lo1 > lo2 ? lo1 : lo2, hi = hi1 < hi2 ? hi1 : hi2;
    return hi > lo ? hi - lo : 0.0;
}

double ts_ref_everett(const ts_cells_t *c, double a, double b)
{
    if (a <= b) {
        return 0.0;
    }
    const double h = 2.0 * c->a_max / TS_CELLS;
    double s = 0;
    for (int p = 0; p < TS_CELLS; p++) {
        const double oa = ov(node(c, p), node(c, p + 1), b, a);
        if (oa <= 0) {
            continue;
        }
        for (int q = 0; q < p; q++) {
            const double m = c->m[p * TS_CELLS + q];
            if (m != 0.0) {
                s += m * oa * ov(node(c, q), node(c, q + 1), b, a) / (h * h);
            }
        }
        const double lo = b > node(c, p) ? b : node(c, p), hi = a < node(c, p + 1) ? a : node(c, p + 1);
        if (hi > lo) {
            s += c->m[p * TS_CELLS + p] * (hi - lo) * (hi - lo) / (h * h);
        }
    }
    return s;
}

void ts_ref_init(ts_ref_t *r, const ts_cells_t *c)
{
    r->c = c;
    r->pts[0] = -c->a_max;
    r->n = 1;
}

void ts_ref_apply(ts_ref_t *r, double u)
{
    if (u > r->c->a_max) u = r->c->a_max;
    if (u < -r->c->a_max) u = -r->c->a_max;
    double *p = r->pts;
    int n = r->n;
    if (u == p[n - 1]) return;
    if (n >= 2 && ((p[n - 1] > p[n - 2]) ? (u > p[n - 1]) : (u < p[n - 1]))) {
        p[n - 1] = u;
    } else {
        p[n++] = u;
    }
    while (n >= 3 && fabs(p[n - 1] - p[n - 2]) >= fabs(p[n - 2] - p[n - 3])) {
        if (n == 3) {
            p[0] = p[2];
            n = 1;
            break;
        }
        p[n - 3] = p[n - 1];
        n -= 2;
    }
    r->n = n;
}

double ts_ref_output(const ts_ref_t *r)
{
    const double tot = ts_cells_total(r->c);
    double y = r->pts[0] > 0 ? tot : -tot;
    for (int k = 1; k < r->n; k++) {
        const double a = r->pts[k - 1], b = r->pts[k];
        y += b > a ? 2 * ts_ref_everett(r->c, b, a) : -2 * ts_ref_everett(r->c, a, b);
    }
    return y;
}

double ts_ref_rho(const ts_cells_t *c, double A, int reset_sign)
{
    ts_ref_t r;
    ts_ref_init(&r, c);
    ts_ref_apply(&r, reset_sign * c->a_max);
    ts_ref_apply(&r, 0);
    ts_ref_apply(&r, A);
    ts_ref_apply(&r, 0);
    return ts_ref_output(&r);
}

static void deliver(ts_bench_t *b)
{
    int k = 0;
    while (k < b->pend_n) {
        if ((int32_t)(b->now - b->pend_t[k]) >= 0) {
            rm_core_on_measurement(b->core, b->now, b->pend_ch[k], b->pend_y[k]);
            b->measurements++;
            b->pend_n--;
            b->pend_ch[k] = b->pend_ch[b->pend_n];
            b->pend_t[k] = b->pend_t[b->pend_n];
            b->pend_y[k] = b->pend_y[b->pend_n];
        } else {
            k++;
        }
    }
}

int ts_bench_step(ts_bench_t *b)
{
    rm_segment_t segs[64];
    deliver(b);
    const int n = rm_core_tick(b->core, b->now, segs, 64);
    if (n < 0) {
        return n;
    }
    for (int k = 0; k < n; k++) {
        const rm_segment_t *s = &segs[k];
        const int32_t av = s->voltage < 0 ? -s->voltage : s->voltage;
        if (av > b->max_abs_v) b->max_abs_v = av;
        rs_plant_apply(b->plants[s->channel], ts_v(s->voltage));
        b->segments++;
        if (s->measure && !b->drop_measurements && b->pend_n < 1024) {
            double y = rs_plant_measure(b->plants[s->channel]);
            int32_t q = ts_qy(y);
            if (q <= RM_Y_WIRE_MIN) q = RM_Y_WIRE_MIN + 1;
            if (q > RM_Y_WIRE_MAX) q = RM_Y_WIRE_MAX;
            b->pend_ch[b->pend_n] = s->channel;
            b->pend_t[b->pend_n] = b->now + b->meas_delay;
            b->pend_y[b->pend_n] = q;
            b->pend_n++;
        }
    }
    b->now += b->dt;
    return n;
}

int ts_bench_run(ts_bench_t *b, uint32_t max_us)
{
    const uint32_t start = b->now;
    for (;;) {
        int rc = ts_bench_step(b);
        if (rc < 0) return rc;
        int busy = 0;
        for (uint16_t i = 0; i < b->core->cfg.channels; i++) {
            const uint8_t st = b->core->ch[i].state;
            if (st != RM_STATE_HOLD && st != RM_STATE_IDLE && st != RM_STATE_FAULT) busy = 1;
            if (b->core->ch[i].flags & 0x05U) busy = 1; /* amp held / ramp pending */
        }
        if (!busy && b->pend_n == 0) return 0;
        if (b->now - start > max_us) return 1;
    }
}

#include <stdlib.h>

static int cmp_int(const void *a, const void *b) { return *(const int *)a - *(const int *)b; }

void ts_gauss_targets(double *out, int n, double mean, double sd, uint64_t seed)
{
    uint64_t s = seed;
    for (int i = 0; i < n; i += 2) {
        double u[2];
        for (int k = 0; k < 2; k++) { /* splitmix64 */
            uint64_t z = (s += 0x9E3779B97F4A7C15ULL);
            z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
            z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
            z ^= z >> 31;
            u[k] = ((double)(z >> 11) + 0.5) / 9007199254740992.0;
        }
        const double rr = sqrt(-2 * log(u[0])), th = 6.283185307179586 * u[1];
        out[i] = mean + sd * rr * cos(th);
        if (i + 1 < n) out[i + 1] = mean + sd * rr * sin(th);
    }
}

static rs_plant *make_plant(const ts_campaign_t *c)
{
    return c->weights ? rs_plant_new_gaussian(c->n, c->a_max, 100.0, 80.0, 150.0, 0)
                      : rs_plant_new_uniform(c->n, c->a_max, 0);
}

double ts_model_max_slope(const rm_table_t *t)
{
    rm_model_t m;
    double mx = 0;
    rm_model_init(&m, t, RM_GAIN_ONE, 0);
    for (int32_t a = 0; a < t->a_max; a += RM_VOLT_ONE / 4) {
        int32_t s;
        rm_model_drho(&m, a, -1, &s);
        if ((double)s / (1 << RM_SLOPE_FRAC_BITS) > mx) mx = (double)s / (1 << RM_SLOPE_FRAC_BITS);
    }
    return mx;
}

int ts_campaign_run(const ts_campaign_t *c, ts_result_t *r)
{
    static _Alignas(8) uint8_t blob[RM_TABLE_BLOB_BYTES];
    static ts_cells_t cells;
    static rm_core_t core;
    static rm_table_t table;
    memset(r, 0, sizeof(*r));
    rs_plant *p0 = make_plant(c);
    if (p0 == NULL) return -1;
    ts_cells_from_plant(&cells, p0);
    rs_plant_free(p0);
    ts_write_blob(&cells, 0, 0, blob);
    if (rm_table_from_blob(blob, sizeof(blob), &table) != 0) return -2;
    rs_plant *plants[64];
    const int batch = c->batch < 1 ? 1 : (c->batch > 64 ? 64 : c->batch);
    for (int k = 0; k < batch; k++) {
        plants[k] = make_plant(c);
        rs_plant_set_gain(plants[k], c->plant_gain);
    }
    for (int t0 = 0; t0 < c->n_targets; t0 += batch) {
        const int nb = (c->n_targets - t0) < batch ? (c->n_targets - t0) : batch;
        rm_core_config_t cfg;
        rm_core_config_default(&cfg);
        cfg.table = &table;
        cfg.channels = (uint16_t)nb;
        cfg.n_amp = (uint16_t)(c->n_amp < 1 ? 1 : (c->n_amp > nb ? nb : c->n_amp));
        cfg.slew = 200;
        cfg.timeout_us = 100000;
        if (rm_core_init(&core, &cfg) != 0) return -3;
        rm_law_params_t lp = c->lp;
        if (c->lambda_frac > 0) lp.lambda = (int32_t)(c->lambda_frac * 2.0 / ts_model_max_slope(&table) * RM_GAIN_ONE + 0.5);
        for (int k = 0; k < nb; k++) {
            if (c->model_gain > 0 &&
                rm_core_set_channel_model(&core, (uint16_t)k, NULL, (int32_t)(c->model_gain * RM_GAIN_ONE + 0.5), 0) != 0)
                return -8;
            core.ch[k].lp = lp;
            rs_plant_set_noise(plants[k], c->sigma, c->seed * 1000003ULL + (uint64_t)(t0 + k));
            rs_plant_set_negative_saturation(plants[k]);
        }
        rm_command_t cmd = {RM_OP_SELECT_LAW, 0, 0, 0, c->law, 0, 0};
        if (rm_core_command(&core, &cmd) != 0) return -4;
        rm_target_t tg[64];
        for (int k = 0; k < nb; k++) {
            tg[k].channel = (uint16_t)k;
            tg[k].target = ts_qy(c->targets[t0 + k]);
        }
        if (rm_core_set_targets(&core, tg, (size_t)nb) != 0) return -5;
        cmd.opcode = RM_OP_START;
        if (rm_core_command(&core, &cmd) != 0) return -6;
        ts_bench_t b;
        memset(&b, 0, sizeof(b));
        b.core = &core;
        b.plants = plants;
        b.dt = 250;
        b.meas_delay = 300;
        if (ts_bench_run(&b, 60000000U) < 0) return -7;
        r->segments += b.segments;
        if (b.max_abs_v > r->max_abs_v) r->max_abs_v = b.max_abs_v;
        for (int k = 0; k < nb; k++) {
            const rm_channel_t *ch = &core.ch[k];
            const int i = t0 + k;
            r->stop[i] = ch->stop_reason;
            r->iterations[i] = -1;
            switch (ch->stop_reason) {
            case RM_STOP_CONVERGED: r->converged++; r->iterations[i] = ch->ls.k; break;
            case RM_STOP_ITERATION_CAP: r->cap++; break;
            case RM_STOP_UNREACHABLE: r->unreachable++; break;
            case RM_STOP_FAULT: r->fault++; break;
            default: r->other++; break;
            }
        }
    }
    const double tol = ts_y(c->lp.tol);
    for (int i = 0; i < c->n_targets; i++) {
        if (r->iterations[i] >= 0) continue;
        double best = 1e9, best_neg = 1e9;
        for (double A = -c->a_max; A <= c->a_max + 1e-9; A += 0.05) {
            const double y = rs_plant_remnant(plants[0], A, A >= 0 ? -1 : 1);
            const double d = fabs(y - c->targets[i]);
            if (d < best) best = d;
            if (A >= 0 && d < best_neg) best_neg = d;
        }
        if (best > tol) r->truly_unreachable++;
        if (best_neg > tol) r->side_unreachable++;
    }
    for (int k = 0; k < batch; k++) rs_plant_free(plants[k]);
    int us[1024], nu = 0;
    double sum = 0;
    for (int i = 0; i < c->n_targets; i++) {
        if (r->iterations[i] >= 0) { us[nu++] = r->iterations[i]; sum += r->iterations[i]; }
    }
    if (nu > 0) {
        qsort(us, (size_t)nu, sizeof(int), cmp_int);
        r->median = (nu % 2) ? us[nu / 2] : 0.5 * (us[nu / 2 - 1] + us[nu / 2]);
        r->mean = sum / nu;
        r->min = us[0];
        r->max = us[nu - 1];
    } else {
        r->median = r->mean = -1;
        r->min = r->max = -1;
    }
    return 0;
}
