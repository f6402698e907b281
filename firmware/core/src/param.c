/* remnant core: the parameter table (SET_PARAM / GET_PARAM).
 *
 * One const row per parameter of the schema, made from the generated X-macro RM_WIRE_PARAMS,
 * so id, scope, raw range and read-only flag are the schema's; the firmware adds only where
 * each one is stored (STORE_<NAME> below: a field of rm_law_params_t / rm_core_config_t, or a
 * special case). A schema parameter without a STORE_<NAME> line is a compile error.
 * Cross-checks that depend on the node (a0, a1 <= A_max; n_amp <= channels; the combined model
 * gain) stay in code: rm_law_params_check, rm_param_check_config, rm_model_calibration. */
#include <stddef.h>
#include <string.h>
#include "core_internal.h"
#include "remnant_wire.h"

enum {
    IN_LAW,    /* a field of the channel's rm_law_params_t */
    IN_CFG,    /* a field of the node's rm_core_config_t */
    IN_GAIN,   /* the channel's model gain (times the table's) */
    IN_OFFSET, /* the channel's model offset (plus the table's) */
    IN_A_MAX,  /* the node's A_max (its table's, read-only) */
    IN_V_NOW,  /* read-only channel state: voltage applied now */
    IN_TARGET, /* read-only channel state: target */
    IN_CAUSE,  /* read-only channel state: fault cause */
    IN_REMNANT, /* read-only channel state: last measurement */
    IN_MIRROR_ITER,   /* read-only node state: mirror iterations of the MIRROR run */
    IN_MIRROR_CLAMPED /* read-only node state: its clamped amplitudes */
};

typedef struct param_desc {
    int32_t min, max; /* raw */
    uint16_t offset;  /* offsetof the field (IN_LAW, IN_CFG) */
    uint8_t id;
    uint8_t scope;    /* RM_WIRE_PARAM_SCOPE_* */
    uint8_t readonly;
    uint8_t where;    /* IN_* */
    uint8_t width;    /* bytes of the field: 1, 2 (unsigned) or 4 */
} param_desc_t;

/* Where each parameter lives: STORE_<NAME>(F, S) is F(where, struct type, field) for a struct
 * field, S(where) for a special case. */
#define STORE_TOL(F, S) F(IN_LAW, rm_law_params_t, tol)
#define STORE_REENGAGE(F, S) F(IN_LAW, rm_law_params_t, reengage)
#define STORE_NOISE_FLOOR(F, S) F(IN_LAW, rm_law_params_t, noise_floor)
#define STORE_LAMBDA(F, S) F(IN_LAW, rm_law_params_t, lambda)
#define STORE_A0(F, S) F(IN_LAW, rm_law_params_t, a0)
#define STORE_A1(F, S) F(IN_LAW, rm_law_params_t, a1)
#define STORE_MAX_ITER(F, S) F(IN_LAW, rm_law_params_t, max_iter)
#define STORE_FALLBACK(F, S) F(IN_LAW, rm_law_params_t, fallback)
#define STORE_GAIN(F, S) S(IN_GAIN)
#define STORE_OFFSET(F, S) S(IN_OFFSET)
#define STORE_SLEW(F, S) F(IN_CFG, rm_core_config_t, slew)
#define STORE_TIMEOUT_US(F, S) F(IN_CFG, rm_core_config_t, timeout_us)
#define STORE_N_AMP(F, S) F(IN_CFG, rm_core_config_t, n_amp)
#define STORE_SETTLE_US(F, S) F(IN_CFG, rm_core_config_t, settle_us)
#define STORE_A_MAX(F, S) S(IN_A_MAX)
#define STORE_STATUS_EACH_ITERATION(F, S) F(IN_CFG, rm_core_config_t, status_each_iteration)
#define STORE_V_NOW(F, S) S(IN_V_NOW)
#define STORE_TARGET(F, S) S(IN_TARGET)
#define STORE_FAULT_CAUSE(F, S) S(IN_CAUSE)
#define STORE_REMNANT(F, S) S(IN_REMNANT)
#define STORE_HOLD_NEEDS_START(F, S) F(IN_CFG, rm_core_config_t, hold_needs_start)
#define STORE_STALL_US(F, S) F(IN_CFG, rm_core_config_t, stall_us)
#define STORE_DRIVE_MODE(F, S) F(IN_CFG, rm_core_config_t, drive_mode)
#define STORE_LAYOUT_ROWS(F, S) F(IN_CFG, rm_core_config_t, layout_rows)
#define STORE_LAYOUT_COLS(F, S) F(IN_CFG, rm_core_config_t, layout_cols)
#define STORE_COUPLING(F, S) F(IN_CFG, rm_core_config_t, coupling)
#define STORE_MIRROR_ITERATIONS(F, S) S(IN_MIRROR_ITER)
#define STORE_MIRROR_CLAMPED(F, S) S(IN_MIRROR_CLAMPED)

#define FIELD_SIZE(type, f) sizeof(((type *)0)->f)
#define FIELD_INIT(w, type, f) .where = (w), .offset = offsetof(type, f), .width = FIELD_SIZE(type, f)
#define SPECIAL_INIT(w) .where = (w), .offset = 0, .width = 4
#define ROW(NAME, id_, scope_, min_, max_, dflt_, ro_)                                                         \
    {.min = (min_), .max = (max_), .id = (id_), .scope = (scope_), .readonly = (ro_), STORE_##NAME(FIELD_INIT, SPECIAL_INIT)},

static const param_desc_t params[] = {RM_WIRE_PARAMS(ROW)};

/* Every schema range fits its field (1- and 2-byte fields are unsigned, 4-byte ones int32). */
#define FIELD_MINV(w, type, f) (FIELD_SIZE(type, f) == 4U ? (int64_t)INT32_MIN : 0)
#define FIELD_MAXV(w, type, f) (FIELD_SIZE(type, f) == 4U ? (int64_t)INT32_MAX : ((int64_t)1 << (8U * FIELD_SIZE(type, f))) - 1)
#define SPECIAL_MINV(w) ((int64_t)INT32_MIN)
#define SPECIAL_MAXV(w) ((int64_t)INT32_MAX)
#define CHECK_FITS(NAME, id_, scope_, min_, max_, dflt_, ro_)                                                 \
    _Static_assert((min_) >= STORE_##NAME(FIELD_MINV, SPECIAL_MINV) && (max_) <= STORE_##NAME(FIELD_MAXV, SPECIAL_MAXV) && \
                       (dflt_) >= (min_) && (dflt_) <= (max_),                                                  \
                   "parameter " #NAME ": range does not fit its field");
RM_WIRE_PARAMS(CHECK_FITS)

static const param_desc_t *find(uint8_t id)
{
    for (size_t k = 0; k < sizeof params / sizeof params[0]; k++) {
        if (params[k].id == id) {
            return &params[k];
        }
    }
    return NULL;
}

/* Field access by width (memcpy: no aliasing assumptions about the field's type). */
static int32_t load(const void *base, const param_desc_t *d)
{
    const uint8_t *p = (const uint8_t *)base + d->offset;
    if (d->width == 1U) {
        return *p;
    }
    if (d->width == 2U) {
        uint16_t v;
        memcpy(&v, p, sizeof v);
        return v;
    }
    int32_t v;
    memcpy(&v, p, sizeof v);
    return v;
}

/* v is within the row's range, which fits the field (CHECK_FITS). */
static void store(void *base, const param_desc_t *d, int32_t v)
{
    uint8_t *p = (uint8_t *)base + d->offset;
    if (d->width == 1U) {
        *p = (uint8_t)v;
    } else if (d->width == 2U) {
        const uint16_t u = (uint16_t)v;
        memcpy(p, &u, sizeof u);
    } else {
        memcpy(p, &v, sizeof v);
    }
}

int rm_param_check_config(const rm_core_config_t *cfg)
{
    for (size_t k = 0; k < sizeof params / sizeof params[0]; k++) {
        const param_desc_t *d = &params[k];
        if (d->where == IN_CFG) {
            const int32_t v = load(cfg, d);
            if (v < d->min || v > d->max) {
                return -RM_ERR_BAD_PARAM;
            }
        }
    }
    if (cfg->slew > RM_SLEW_LIMIT || cfg->n_amp > RM_N_AMP_LIMIT) {
        return -RM_ERR_HARD_LIMIT;
    }
    return cfg->n_amp <= cfg->channels ? 0 : -RM_ERR_BAD_PARAM; /* max_is = "channels" */
}

/* One channel's new law parameters and calibration. */
typedef struct chan_update {
    rm_law_params_t lp;
    int32_t gain, offset;             /* channel calibration */
    int32_t model_gain, model_offset; /* combined with the table's */
} chan_update_t;

/* Channel i with parameter d = v, validated (nothing is changed). */
static int prepare(const rm_core_t *c, uint16_t i, const param_desc_t *d, int32_t v, chan_update_t *u)
{
    const rm_channel_t *ch = &c->ch[i];
    u->lp = ch->lp;
    u->gain = ch->gain;
    u->offset = ch->offset;
    if (d->where == IN_LAW) {
        store(&u->lp, d, v);
        if (rm_law_params_check(&u->lp, c->a_max) < 0) { /* a0, a1 <= A_max */
            return -RM_ERR_BAD_PARAM;
        }
    } else if (d->where == IN_GAIN) {
        u->gain = v;
    } else if (d->where == IN_OFFSET) {
        u->offset = v;
    } else {
        return -RM_ERR_BAD_PARAM;
    }
    if (rm_model_calibration(ch->model.table, u->gain, u->offset, &u->model_gain, &u->model_offset) < 0) {
        return -RM_ERR_BAD_PARAM; /* the combined gain does not fit */
    }
    return 0;
}

static int set_node(rm_core_t *c, const param_desc_t *d, int32_t v)
{
    if (d->where != IN_CFG) {
        return -RM_ERR_BAD_PARAM;
    }
    rm_core_config_t cfg = c->cfg;
    store(&cfg, d, v);
    const int rc = rm_param_check_config(&cfg);
    if (rc < 0) {
        return rc;
    }
    if (cfg.n_amp > c->n_amp_hw) {
        return -RM_ERR_HARD_LIMIT; /* more amplifiers than the node has */
    }
    c->cfg = cfg;
    return 0;
}

int rm_param_set(rm_core_t *c, const rm_command_t *cmd)
{
    const param_desc_t *d = find(cmd->param_id);
    const int32_t v = cmd->value;
    if (d == NULL || d->readonly || v < d->min || v > d->max) {
        return -RM_ERR_BAD_PARAM;
    }
    if (d->scope == RM_WIRE_PARAM_SCOPE_NODE) {
        return set_node(c, d, v);
    }
    uint16_t first = 0, end = 0;
    int rc = rm_cmd_range(c, cmd, &first, &end);
    if (rc < 0) {
        return rc;
    }
    chan_update_t u;
    for (uint16_t i = first; i < end; i++) { /* every addressed channel first: all or nothing */
        rc = prepare(c, i, d, v, &u);
        if (rc < 0) {
            return rc;
        }
    }
    for (uint16_t i = first; i < end; i++) {
        rc = prepare(c, i, d, v, &u); /* the same inputs as above: cannot fail now */
        if (rc < 0) {
            return rc;
        }
        rm_channel_t *ch = &c->ch[i];
        ch->lp = u.lp;
        ch->gain = u.gain;
        ch->offset = u.offset;
        ch->model.gain = u.model_gain;
        ch->model.offset = u.model_offset;
    }
    return 0;
}

int rm_core_get_param(const rm_core_t *core, uint8_t param_id, uint16_t channel, int32_t *value)
{
    if (core == NULL || value == NULL) {
        return -RM_ERR_INVALID_ARGUMENT;
    }
    const param_desc_t *d = find(param_id);
    if (d == NULL) {
        return -RM_ERR_BAD_PARAM;
    }
    if (d->scope == RM_WIRE_PARAM_SCOPE_CHANNEL && channel >= core->cfg.channels) {
        return -RM_ERR_BAD_CHANNEL;
    }
    const rm_channel_t *ch = &core->ch[d->scope == RM_WIRE_PARAM_SCOPE_CHANNEL ? channel : 0U];
    switch (d->where) {
    case IN_LAW: *value = load(&ch->lp, d); break;
    case IN_CFG: *value = load(&core->cfg, d); break;
    case IN_GAIN: *value = ch->gain; break;
    case IN_OFFSET: *value = ch->offset; break;
    case IN_V_NOW: *value = ch->v_now; break;
    case IN_TARGET: *value = ch->target; break;
    case IN_CAUSE: *value = ch->fault_cause; break;
    case IN_REMNANT: *value = ch->y_meas; break;
    case IN_MIRROR_ITER: *value = (int32_t)(core->mirror.iterations & 0x7FFFFFFFU); break;
    case IN_MIRROR_CLAMPED: *value = (int32_t)(core->mirror.clamped & 0x7FFFFFFFU); break;
    default: *value = core->a_max; break; /* IN_A_MAX */
    }
    return 0;
}
