/* remnant core: per-channel Preisach model, fixed point. See model.h for the mathematics. */
#include "remnant/model.h"

#define POS_ONE ((int32_t)1 << RM_POS_FRAC_BITS)
#define LAST_POS ((int32_t)(RM_MODEL_LEVELS - 1) << RM_POS_FRAC_BITS)

/* Grid position of a voltage, Q16.16 cells, clamped to [0, n-1]; exact at +-A_max. */
static int32_t pos_of(const rm_table_t *t, int32_t v)
{
    if (v <= -t->a_max) {
        return 0;
    }
    if (v >= t->a_max) {
        return LAST_POS;
    }
    /* (v + A_max) < 2^24 (4000 V), pos_mul * 2 A_max = (n - 1) 2^40: the product < 2^50 */
    const int64_t p = ((int64_t)(v + t->a_max) * t->pos_mul + ((int64_t)1 << 23)) >> 24;
    return p > LAST_POS ? LAST_POS : (int32_t)p;
}

/* Split a position into cell index (0..n-2) and fraction (0..POS_ONE). */
static void split(int32_t p, unsigned *cell, int32_t *frac)
{
    int32_t c = p >> RM_POS_FRAC_BITS;
    int32_t f = p & (POS_ONE - 1);
    if (c >= RM_MODEL_LEVELS - 1) {
        c = RM_MODEL_LEVELS - 2;
        f = POS_ONE;
    }
    *cell = (unsigned)c;
    *frac = f;
}

/* E at grid positions pa >= pb, Q1.30. */
static int32_t everett_pos(const rm_table_t *t, int32_t pa, int32_t pb)
{
    if (pa <= pb) {
        return 0;
    }
    unsigned I, J;
    int32_t fa, fb;
    split(pa, &I, &fa);
    split(pb, &J, &fb);
    if (fb == POS_ONE) { /* pb at the last node: pa == pb handled above */
        return 0;
    }
    if (I == J) {
        const int64_t d = rm_table_at(t, I + 1U, I);
        const int64_t dp = (int64_t)fa - fb; /* 0 < dp <= POS_ONE */
        const int64_t sq = (dp * dp) >> 2;   /* Q30 */
        return (int32_t)rm_shr_round64(d * sq, 30);
    }
    const int64_t f00 = rm_table_at(t, I, J);
    const int64_t f10 = rm_table_at(t, I + 1U, J);
    const int64_t f01 = rm_table_at(t, I, J + 1U);
    const int64_t f11 = rm_table_at(t, I + 1U, J + 1U);
    const int64_t g0 = (f00 << 16) + (f10 - f00) * fa; /* Q46 at beta node J */
    const int64_t g1 = (f01 << 16) + (f11 - f01) * fa; /* Q46 at beta node J+1 */
    const int64_t g0r = rm_shr_round64(g0, 16), g1r = rm_shr_round64(g1, 16);
    int64_t acc = (g0r << 16) + (g1r - g0r) * fb; /* Q46 */
    const int64_t dI = rm_table_at(t, I + 1U, I);
    const int64_t dJ = rm_table_at(t, J + 1U, J);
    const int64_t qa = ((int64_t)fa * (POS_ONE - fa)) >> 2; /* Q30 */
    const int64_t qb = ((int64_t)fb * (POS_ONE - fb)) >> 2;
    acc -= rm_shr_round64(dI * qa + dJ * qb, 14); /* Q60 -> Q46 */
    return rm_sat32(rm_shr_round64(acc, 16));
}

int32_t rm_everett(const rm_table_t *t, int32_t alpha, int32_t beta)
{
    return everett_pos(t, pos_of(t, alpha), pos_of(t, beta));
}

/* dE/dalpha (sel 0) or dE/dbeta (sel 1) at positions, Q1.30 per cell, upper-right sided. */
static int64_t everett_dpos(const rm_table_t *t, int32_t pa, int32_t pb, int sel)
{
    unsigned I, J;
    int32_t fa, fb;
    if (pa < pb || pb == LAST_POS) {
        return 0; /* outside the triangle / beta at the last node: nothing above it */
    }
    /* split() puts a node k < n-1 at the start of cell k (fraction 0): the right-sided
     * derivative; the last node gets the last cell (fraction 1): the left-sided one. */
    split(pa, &I, &fa);
    split(pb, &J, &fb);
    if (I == J) {
        const int64_t d = rm_table_at(t, I + 1U, I);
        const int64_t dp = (int64_t)fa - fb; /* Q16 */
        const int64_t v = rm_shr_round64(2 * d * dp, 16);
        return sel == 0 ? v : -v;
    }
    const int64_t f00 = rm_table_at(t, I, J);
    const int64_t f10 = rm_table_at(t, I + 1U, J);
    const int64_t f01 = rm_table_at(t, I, J + 1U);
    const int64_t f11 = rm_table_at(t, I + 1U, J + 1U);
    if (sel == 0) {
        const int64_t dI = rm_table_at(t, I + 1U, I);
        const int64_t v = (f10 - f00) * (POS_ONE - fb) + (f11 - f01) * fb - dI * (POS_ONE - 2 * (int64_t)fa);
        return rm_shr_round64(v, 16);
    }
    const int64_t dJ = rm_table_at(t, J + 1U, J);
    const int64_t v = (f01 - f00) * (POS_ONE - fa) + (f11 - f10) * fa - dJ * (POS_ONE - 2 * (int64_t)fb);
    return rm_shr_round64(v, 16);
}

static int32_t total(const rm_table_t *t) { return rm_table_at(t, RM_MODEL_LEVELS - 1U, 0U); }

/* The learned gain (learn.h) on a value about the offset. */
static int64_t learned(const rm_model_t *m, int64_t v)
{
    return m->learn.gain == RM_GAIN_ONE ? v : rm_shr_round64(v * m->learn.gain, RM_GAIN_FRAC_BITS);
}

/* A normalized output (Q1.30) times the model's calibration gain, Q11.20 about the offset. */
static int64_t calibrated(const rm_model_t *m, int32_t yn)
{
    return rm_shr_round64((int64_t)yn * m->gain, RM_EV_FRAC_BITS + RM_GAIN_FRAC_BITS - RM_Y_FRAC_BITS);
}

static int32_t norm_to_y(const rm_model_t *m, int32_t yn)
{
    return rm_sat32(learned(m, calibrated(m, yn)) + m->offset);
}

int rm_model_calibration(const rm_table_t *table, int32_t channel_gain, int32_t channel_offset, int32_t *gain,
                         int32_t *offset)
{
    if (table == NULL || gain == NULL || offset == NULL || channel_gain <= 0) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    const int64_t g = rm_shr_round64((int64_t)table->gain * channel_gain, RM_GAIN_FRAC_BITS);
    if (g <= 0 || g > INT32_MAX) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    *gain = (int32_t)g;
    *offset = rm_sat32((int64_t)table->offset + channel_offset);
    return 0;
}

int rm_model_init(rm_model_t *m, const rm_table_t *table, int32_t channel_gain, int32_t channel_offset)
{
    if (m == NULL || table == NULL || table->everett == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    int32_t gain = 0, offset = 0;
    const int rc = rm_model_calibration(table, channel_gain, channel_offset, &gain, &offset);
    if (rc < 0) {
        return rc;
    }
    m->table = table;
    m->gain = gain;
    m->offset = offset;
    m->pts[0] = -table->a_max;
    m->n = 1;
    m->y = -total(table);
    m->y_prev = m->y;
    m->merges = 0;
    rm_learn_reset(&m->learn);
    for (unsigned i = 1; i < RM_MODEL_DEPTH; i++) {
        m->pts[i] = 0;
    }
    return 0;
}

/* Signed contribution of the segment a -> b (twice E, sign of the direction), Q1.30. */
static int64_t seg_contrib(const rm_table_t *t, int32_t a, int32_t b)
{
    if (b > a) {
        return 2 * (int64_t)rm_everett(t, b, a);
    }
    return -2 * (int64_t)rm_everett(t, a, b);
}

static int32_t d32(int32_t a, int32_t b) { return a > b ? a - b : b - a; }

int rm_model_apply(rm_model_t *m, int32_t u)
{
    if (m == NULL || m->table == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    const rm_table_t *t = m->table;
    if (u > t->a_max || u < -t->a_max) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    unsigned n = m->n;
    const int32_t last = m->pts[n - 1U];
    if (u == last) {
        return 0;
    }
    if (n == 1U) {
        if (u == t->a_max || u == -t->a_max) { /* straight to the other saturation */
            m->pts[0] = u;
            m->y = u > 0 ? total(t) : -total(t);
            m->y_prev = m->y;
            return 0;
        }
        m->pts[1] = u;
        m->n = 2;
        m->y_prev = m->y;
        m->y = rm_sat32(m->y_prev + seg_contrib(t, m->pts[0], u));
        return 0;
    }
    const int rising = m->pts[n - 1U] > m->pts[n - 2U];
    const int continuing = rising ? (u > last) : (u < last);
    int64_t yp = m->y_prev;
    if (continuing) {
        m->pts[n - 1U] = u;
    } else {
        if (n == RM_MODEL_DEPTH) {
            /* Merge the innermost stored pair (pts[n-3], pts[n-2]); pts[n-1] stays. */
            yp -= seg_contrib(t, m->pts[n - 3U], m->pts[n - 2U]);
            yp -= seg_contrib(t, m->pts[n - 4U], m->pts[n - 3U]);
            m->pts[n - 3U] = m->pts[n - 1U];
            n -= 2U;
            yp += seg_contrib(t, m->pts[n - 2U], m->pts[n - 1U]);
            if (m->merges < 255U) {
                m->merges++;
            }
        } else {
            yp = m->y; /* output at the new extremum = output now */
        }
        m->pts[n] = u;
        n++;
    }
    /* Wipe out: while the last segment is at least as long as the one before it. */
    while (n >= 3U && d32(m->pts[n - 1U], m->pts[n - 2U]) >= d32(m->pts[n - 2U], m->pts[n - 3U])) {
        if (n == 3U) {
            /* back to saturation at pts[0] (= u = +-A_max) */
            m->pts[0] = m->pts[2];
            n = 1U;
            m->n = 1;
            m->y = m->pts[0] > 0 ? total(t) : -total(t);
            m->y_prev = m->y;
            return 0;
        }
        yp -= seg_contrib(t, m->pts[n - 3U], m->pts[n - 2U]);
        yp -= seg_contrib(t, m->pts[n - 4U], m->pts[n - 3U]);
        m->pts[n - 3U] = m->pts[n - 1U];
        n -= 2U;
    }
    if (n == 2U && (m->pts[1] == t->a_max || m->pts[1] == -t->a_max)) {
        /* the input reached saturation: all memory is wiped */
        m->pts[0] = m->pts[1];
        m->n = 1;
        m->y = m->pts[0] > 0 ? total(t) : -total(t);
        m->y_prev = m->y;
        return 0;
    }
    m->n = (uint8_t)n;
    m->y_prev = rm_sat32(yp);
    m->y = rm_sat32(yp + seg_contrib(t, m->pts[n - 2U], m->pts[n - 1U]));
    return 0;
}

int32_t rm_model_output(const rm_model_t *m)
{
    if (m == NULL || m->table == NULL) {
        return 0;
    }
    return norm_to_y(m, m->y);
}

static int side_ok(const rm_model_t *m, int32_t A, int reset_sign)
{
    if (m == NULL || m->table == NULL) {
        return 0;
    }
    if (reset_sign == -1) {
        return A >= 0 && A <= m->table->a_max;
    }
    if (reset_sign == 1) {
        return A <= 0 && A >= -m->table->a_max;
    }
    return 0;
}

/* Normalized remnant after the reset and the pulse to A, Q1.30 (as int64, unsaturated). */
static int64_t rho_norm(const rm_table_t *t, int32_t A, int reset_sign)
{
    const int32_t pa = pos_of(t, A), pz = pos_of(t, 0);
    if (reset_sign < 0) {
        return -(int64_t)total(t) + 2 * (int64_t)everett_pos(t, pa, 0) - 2 * (int64_t)everett_pos(t, pa, pz);
    }
    return (int64_t)total(t) - 2 * (int64_t)everett_pos(t, LAST_POS, pa) + 2 * (int64_t)everett_pos(t, pz, pa);
}

/* rho(A) in Q11.20, the learned gain (learn.h) applied. */
static int32_t rho_y(const rm_model_t *m, int32_t A, int reset_sign)
{
    return norm_to_y(m, rm_sat32(rho_norm(m->table, A, reset_sign)));
}

/* 1 when the state is the drive's own (reset_sign * A_max, A, 0), A inside the side, with no merge
 * since init: then m->y is rho_norm(A) to the bit. Without a merge the output is the integer sum
 * -+E_tot + sum of seg_contrib over the stack whatever the history (wiped pairs are subtracted
 * exactly), and rho_norm is that sum for this stack; no partial sum saturates while E_tot <= 1.5
 * (each is within a few LSB of a mass in [-E_tot, E_tot]; tables are normalized to about 1). */
static int holds_rho_of(const rm_model_t *m, int32_t A, int reset_sign)
{
    const rm_table_t *t = m->table;
    return m->n == 3U && m->merges == 0U && m->pts[1] == A && m->pts[2] == 0 &&
           m->pts[0] == (reset_sign < 0 ? -t->a_max : t->a_max) && total(t) <= RM_EV_ONE + RM_EV_ONE / 2;
}

int rm_model_rho_unlearned(const rm_model_t *m, int32_t A, int reset_sign, int32_t *x)
{
    if (x == NULL || !side_ok(m, A, reset_sign)) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    const int32_t yn = holds_rho_of(m, A, reset_sign) ? m->y : rm_sat32(rho_norm(m->table, A, reset_sign));
    *x = rm_sat32(calibrated(m, yn) + m->offset);
    return 0;
}

int rm_model_rho(const rm_model_t *m, int32_t A, int reset_sign, int32_t *y)
{
    if (y == NULL || !side_ok(m, A, reset_sign)) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    *y = rho_y(m, A, reset_sign);
    return 0;
}

int rm_model_drho(const rm_model_t *m, int32_t A, int reset_sign, int32_t *slope)
{
    if (slope == NULL || !side_ok(m, A, reset_sign)) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    const rm_table_t *t = m->table;
    const int32_t pa = pos_of(t, A), pz = pos_of(t, 0);
    unsigned I, Z;
    int32_t fa, fz;
    split(pa, &I, &fa);
    split(pz, &Z, &fz);
    int64_t d; /* Q1.30 per cell */
    if (reset_sign < 0 && I > Z) {
        /* fast path: 2 * (dE/dalpha(A, -A_max) - dE/dalpha(A, 0)); the diagonal terms cancel */
        const int64_t c0 = (int64_t)rm_table_at(t, I + 1U, 0U) - rm_table_at(t, I, 0U);
        const int64_t cz = ((int64_t)rm_table_at(t, I + 1U, Z) - rm_table_at(t, I, Z)) * (POS_ONE - fz) +
                           ((int64_t)rm_table_at(t, I + 1U, Z + 1U) - rm_table_at(t, I, Z + 1U)) * fz;
        d = 2 * rm_shr_round64(c0 * POS_ONE - cz, 16);
    } else if (reset_sign > 0 && Z > I && fa != POS_ONE) {
        /* fast path: 2 * (dE/dbeta(0, A) - dE/dbeta(A_max, A)) */
        const unsigned L = RM_MODEL_LEVELS - 1U;
        const int64_t cz = ((int64_t)rm_table_at(t, Z, I + 1U) - rm_table_at(t, Z, I)) * (POS_ONE - fz) +
                           ((int64_t)rm_table_at(t, Z + 1U, I + 1U) - rm_table_at(t, Z + 1U, I)) * fz;
        const int64_t cl = (int64_t)rm_table_at(t, L, I + 1U) - rm_table_at(t, L, I);
        d = 2 * rm_shr_round64(cz - cl * POS_ONE, 16);
    } else if (reset_sign < 0) {
        d = 2 * (everett_dpos(t, pa, 0, 0) - everett_dpos(t, pa, pz, 0));
    } else {
        d = 2 * (everett_dpos(t, pz, pa, 1) - everett_dpos(t, LAST_POS, pa, 1));
    }
    const int64_t s = rm_shr_round64(d * rm_shr_round64(t->pos_mul, 8), 27);   /* Q8.24 per volt */
    *slope = rm_sat32(learned(m, rm_shr_round64(s * m->gain, RM_GAIN_FRAC_BITS)));
    return 0;
}

/* rho^-1 works on u = |A| >= 0 with g(u) = rho(A) on side -1 and -rho(A) on side +1, so g is
 * non-decreasing on both and the answer is the smallest u with g(u) >= T (T = y, resp. -y). */
static int64_t g_of(const rm_model_t *m, int32_t u, int reset_sign)
{
    const int32_t y = rho_y(m, reset_sign < 0 ? u : -u, reset_sign);
    return reset_sign < 0 ? y : -(int64_t)y;
}

/* g at grid node j (u_j = -A_max + j 2 A_max / (n - 1) >= pos of 0), from four table entries, no
 * position rounding: only the search's guide (every answer is checked with g_of). The node's
 * Everett values are exact there: E(node, -A_max) = F[j][0], E(node j, 0) and E(0, node k) are
 * bilinear along the 0 position (Z, fz) minus the diagonal term of cell Z. */
static int64_t node_g(const rm_model_t *m, unsigned j, int reset_sign, unsigned Z, int32_t fz)
{
    const rm_table_t *t = m->table;
    const int64_t dq = (rm_table_at(t, Z + 1U, Z) * (((int64_t)fz * (POS_ONE - fz)) >> 2)) >> 30;
    int64_t rn;
    if (reset_sign < 0) { /* -E_tot + 2 E(A, -A_max) - 2 E(A, 0) */
        const int64_t e0 = rm_table_at(t, j, Z) + ((((int64_t)rm_table_at(t, j, Z + 1U) - rm_table_at(t, j, Z)) * fz) >> 16) - dq;
        rn = -(int64_t)total(t) + 2 * (int64_t)rm_table_at(t, j, 0U) - 2 * e0;
    } else { /* node k = n-1-j: E_tot - 2 E(A_max, A) + 2 E(0, A) */
        const unsigned k = RM_MODEL_LEVELS - 1U - j;
        const int64_t e0 = rm_table_at(t, Z, k) + ((((int64_t)rm_table_at(t, Z + 1U, k) - rm_table_at(t, Z, k)) * fz) >> 16) - dq;
        rn = (int64_t)total(t) - 2 * (int64_t)rm_table_at(t, RM_MODEL_LEVELS - 1U, k) + 2 * e0;
    }
    const int32_t y = norm_to_y(m, rm_sat32(rn));
    return reset_sign < 0 ? y : -(int64_t)y;
}

/* u of grid node j, rounded, within [0, A_max]. */
static int32_t node_u(const rm_table_t *t, unsigned j)
{
    const int64_t v = ((int64_t)j * 2 * t->a_max + (RM_MODEL_LEVELS - 1) / 2) / (RM_MODEL_LEVELS - 1) - t->a_max;
    return (int32_t)(v < 0 ? 0 : (v > t->a_max ? t->a_max : v));
}

/* The first guess: the grid cell holding T from the nodes' g (a bisection on node_g), then
 * linear inside it (exact for a cell beyond the one of 0, where rho is linear in A: the
 * diagonal terms of E(A, -A_max) and E(A, 0) cancel). g0 = g(0). */
static int32_t first_guess(const rm_model_t *m, int64_t T, int reset_sign, int64_t g0)
{
    const rm_table_t *t = m->table;
    unsigned Z;
    int32_t fz;
    split(pos_of(t, 0), &Z, &fz);
    const unsigned jmin = reset_sign < 0 ? Z + 1U : RM_MODEL_LEVELS - 1U - Z; /* first node with u > 0 */
    unsigned lo = jmin - 1U, hi = RM_MODEL_LEVELS - 1U; /* gl = g(lo) < T <= gh = g(hi) */
    int64_t gl = g0, gh = node_g(m, hi, reset_sign, Z, fz);
    if (gh < T) {
        return t->a_max;
    }
    while (hi - lo > 1U) {
        const unsigned mid = lo + (hi - lo) / 2U;
        const int64_t gm = node_g(m, mid, reset_sign, Z, fz); /* mid > lo >= jmin - 1 */
        if (gm < T) {
            lo = mid;
            gl = gm;
        } else {
            hi = mid;
            gh = gm;
        }
    }
    const int32_t u0 = lo < jmin ? 0 : node_u(t, lo), u1 = node_u(t, hi);
    if (gh <= gl || u1 <= u0) {
        return u1;
    }
    /* (T - gl) < 2^23, u1 - u0 < 2^23: the product < 2^46 */
    const int64_t c = u0 + ((T - gl) * (u1 - u0) + (gh - gl) - 1) / (gh - gl);
    return (int32_t)(c < 0 ? 0 : (c > t->a_max ? t->a_max : c));
}

int rm_model_rho_inv(const rm_model_t *m, int32_t y, int reset_sign, int32_t *A)
{
    if (A == NULL || !side_ok(m, 0, reset_sign)) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    const int32_t a_max = m->table->a_max;
    const int64_t T = reset_sign < 0 ? y : -(int64_t)y;
    const int64_t g0 = g_of(m, 0, reset_sign);
    if (g0 >= T) {
        *A = 0;
        return 0;
    }
    /* Bracket g(lo) < T <= g(hi) from the guess: its value, a model-slope step if it is not at
     * the crossing, then outwards in doubling steps (bounded by 0, where g < T, and A_max). */
    int32_t c = first_guess(m, T, reset_sign, g0);
    int32_t lo = 0, hi = a_max;
    int64_t gc = g_of(m, c, reset_sign);
    for (int newton = 0; newton < 2; newton++) {
        const int32_t nb = gc >= T ? c - 1 : c + 1; /* the neighbour towards the crossing */
        if (c == (gc >= T ? 0 : a_max)) {
            break;
        }
        const int64_t gn = g_of(m, nb, reset_sign);
        if ((gc >= T) != (gn >= T)) { /* found: c and nb straddle T */
            lo = gc >= T ? nb : c;
            hi = gc >= T ? c : nb;
            *A = reset_sign < 0 ? hi : -hi;
            return 0;
        }
        int32_t sl = 0, da = 0;
        if (rm_model_drho(m, reset_sign < 0 ? nb : -nb, reset_sign, &sl) < 0 || sl <= 0 ||
            rm_div_round((T - gn) * ((int64_t)1 << (RM_SLOPE_FRAC_BITS - RM_Y_FRAC_BITS + RM_VOLT_FRAC_BITS)), sl, 1,
                         &da) < 0) {
            c = nb;
            gc = gn;
            break;
        }
        const int64_t next = (int64_t)nb + da;
        c = (int32_t)(next < 0 ? 0 : (next > a_max ? a_max : next));
        gc = c == nb ? gn : g_of(m, c, reset_sign);
    }
    int64_t step = 1;
    if (gc >= T) {
        hi = c;
        for (;;) { /* down: g(0) < T ends it */
            const int32_t p = hi - step <= 0 ? 0 : (int32_t)(hi - step);
            if (p == 0 || g_of(m, p, reset_sign) < T) {
                lo = p;
                break;
            }
            hi = p;
            step *= 2;
        }
    } else {
        lo = c;
        for (;;) { /* up: to A_max at most */
            const int32_t p = lo + step >= a_max ? a_max : (int32_t)(lo + step);
            if (g_of(m, p, reset_sign) >= T) {
                hi = p;
                break;
            }
            if (p == a_max) { /* out of the reachable range: the end of the side */
                *A = reset_sign < 0 ? a_max : -a_max;
                return 0;
            }
            lo = p;
            step *= 2;
        }
    }
    while (hi - lo > 1) { /* g(lo) < T <= g(hi) */
        const int32_t mid = lo + (hi - lo) / 2;
        if (g_of(m, mid, reset_sign) >= T) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    *A = reset_sign < 0 ? hi : -hi;
    return 0;
}
