/* The node core: every state-machine transition (incl. measurement timeout, abort, stop, sensor
 * lost, hold / re-engage), rejected commands leave the state byte-identical, the amplifier
 * scheduler is fair and never drives more than n_amp channels, status dirty bitmap, summary. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "support.h"

static _Alignas(8) uint8_t blob[RM_TABLE_BLOB_BYTES];
static ts_cells_t cells;
static rm_table_t tab;
static rm_core_t core, snap;
static rs_plant *plants[RM_MAX_CHANNELS];

static int setup(void **st)
{
    (void)st;
    ts_cells_uniform(&cells, 400.0);
    ts_write_blob(&cells, 0, 0, blob);
    if (rm_table_from_blob(blob, sizeof(blob), &tab) != 0) return -1;
    for (int i = 0; i < 32; i++) plants[i] = rs_plant_new_uniform(200, 400.0, 0);
    return 0;
}

static int teardown(void **st)
{
    (void)st;
    for (int i = 0; i < 32; i++) rs_plant_free(plants[i]);
    return 0;
}

static void init_core(uint16_t channels, uint16_t n_amp)
{
    rm_core_config_t cfg;
    rm_core_config_default(&cfg);
    cfg.table = &tab;
    cfg.channels = channels;
    cfg.n_amp = n_amp;
    cfg.slew = 100;
    cfg.timeout_us = 5000;
    assert_int_equal(rm_core_init(&core, &cfg), 0);
}

static int cmd(uint8_t op, uint16_t first, uint16_t count, uint8_t law, uint8_t pid, int32_t v)
{
    rm_command_t c = {op, 0, first, count, law, pid, v};
    return rm_core_command(&core, &c);
}

static uint8_t state(uint16_t ch) { return core.ch[ch].state; }

static int tick(uint32_t now, rm_segment_t *segs, size_t cap)
{
    const int n = rm_core_tick(&core, now, segs, cap);
    assert_true(n >= 0);
    for (int k = 0; k < n; k++) {
        assert_true(segs[k].voltage >= -tab.a_max && segs[k].voltage <= tab.a_max);
        assert_int_equal(segs[k].slew, core.cfg.slew);
    }
    return n;
}

static uint32_t drive_until_state(uint16_t ch, uint8_t st, uint32_t now, int deliver);

static void test_init_validation(void **st)
{
    (void)st;
    rm_core_config_t cfg;
    rm_core_config_default(&cfg);
    assert_int_equal(rm_core_init(&core, &cfg), -RM_ERR_INVALID_ARGUMENT); /* no table */
    cfg.table = &tab;
    cfg.channels = 0;
    assert_int_equal(rm_core_init(&core, &cfg), -RM_ERR_INVALID_ARGUMENT);
    cfg.channels = RM_MAX_CHANNELS + 1;
    assert_int_equal(rm_core_init(&core, &cfg), -RM_ERR_INVALID_ARGUMENT);
    cfg.channels = 4;
    cfg.n_amp = 5;
    assert_int_equal(rm_core_init(&core, &cfg), -RM_ERR_INVALID_ARGUMENT);
    cfg.n_amp = 2;
    cfg.slew = 0;
    assert_int_equal(rm_core_init(&core, &cfg), -RM_ERR_INVALID_ARGUMENT);
    cfg.slew = 100;
    rm_table_t bad = tab;
    bad.a_max = RM_A_MAX_LIMIT + 1;
    cfg.table = &bad;
    assert_int_equal(rm_core_init(&core, &cfg), -RM_ERR_INVALID_ARGUMENT);
    cfg.table = &tab;
    assert_int_equal(rm_core_init(&core, &cfg), 0);
    for (uint16_t i = 0; i < 4; i++) assert_int_equal(state(i), RM_STATE_IDLE);
}

/* one full iteration by hand: IDLE -> RESET -> PULSE -> AWAIT -> UPDATE -> HOLD */
static void test_transitions_single(void **st)
{
    (void)st;
    init_core(2, 1);
    rm_segment_t s[8];
    rm_target_t t = {0, ts_qy(0.1)};
    assert_int_equal(rm_core_set_targets(&core, &t, 1), 0);
    assert_int_equal(state(0), RM_STATE_IDLE);
    assert_int_equal(tick(0, s, 8), 0); /* nothing to do */
    assert_int_equal(cmd(RM_OP_START, 0, 1, 0, 0, 0), 0);
    assert_int_equal(state(0), RM_STATE_RESET);
    assert_int_equal(state(1), RM_STATE_IDLE);
    /* reset segment to -A_max */
    assert_int_equal(tick(0, s, 8), 1);
    assert_int_equal(s[0].channel, 0);
    assert_int_equal(s[0].voltage, -tab.a_max);
    assert_int_equal(s[0].measure, 0);
    assert_int_equal(state(0), RM_STATE_RESET);
    /* 400 V at 100 V/ms = 4 ms: nothing before */
    assert_int_equal(tick(3999, s, 8), 0);
    assert_int_equal(tick(4000, s, 8), 1);
    assert_int_equal(s[0].voltage, 0);
    assert_int_equal(state(0), RM_STATE_RESET);
    assert_int_equal(tick(8000, s, 8), 1);
    const int32_t a1 = s[0].voltage;
    assert_true(a1 > 0);
    assert_int_equal(a1, core.ch[0].ls.a);
    assert_int_equal(state(0), RM_STATE_PULSE);
    const uint32_t t3 = 8000 + (uint32_t)((int64_t)a1 * 1000 / (RM_VOLT_ONE * 100)) + 1;
    assert_int_equal(tick(t3, s, 8), 1);
    assert_int_equal(s[0].voltage, 0);
    assert_int_equal(s[0].measure, 1);
    assert_int_equal(state(0), RM_STATE_AWAIT_MEASUREMENT);
    /* measurement of the other channel (idle): refused, nothing changes */
    assert_int_equal(rm_core_on_measurement(&core, t3, 1, 0), -RM_ERR_STATE);
    /* the exact model remnant: converges on the first pulse */
    int32_t y;
    rm_model_rho(&core.ch[0].model, a1, -1, &y);
    assert_int_equal(rm_core_on_measurement(&core, t3 + 100, 0, y), 0);
    assert_int_equal(state(0), RM_STATE_UPDATE);
    tick(t3 + 200, s, 8);
    assert_int_equal(state(0), RM_STATE_HOLD);
    assert_int_equal(core.ch[0].stop_reason, RM_STOP_CONVERGED);
    rm_channel_status_t cs;
    assert_int_equal(rm_core_channel_status(&core, 0, &cs), 0);
    assert_int_equal(cs.state, RM_STATE_HOLD);
    assert_int_equal(cs.stop_reason, RM_STOP_CONVERGED);
    assert_int_equal(cs.iteration, 1);
    assert_int_equal(cs.amplitude, a1);
    assert_true(abs(cs.error) <= ts_qy(1e-3));
    assert_int_equal(cs.law, RM_LAW_SAFE_SECANT);
    /* amplifier released after the return to 0 V */
    tick(t3 + 100000, s, 8);
    assert_int_equal(core.amps_in_use, 0);
    /* HOLD: an unsolicited measurement is refused and changes nothing, even far off */
    memcpy(&snap, &core, sizeof(core));
    assert_int_equal(rm_core_on_measurement(&core, 0, 0, y + ts_qy(0.5)), -RM_ERR_STATE);
    assert_memory_equal(&snap, &core, sizeof(core));
    /* a verify asks one reading: a 0 V segment with measure = 1 (no motion) */
    assert_int_equal(rm_core_verify(&core, 0, 0), 2); /* both channels at rest at 0 V */
    assert_int_equal(tick(t3 + 100001, s, 8), 2);
    for (int k = 0; k < 2; k++) {
        assert_int_equal(s[k].voltage, 0);
        assert_int_equal(s[k].measure, 1);
    }
    /* its reading inside the band keeps holding */
    assert_int_equal(rm_core_on_measurement(&core, t3 + 100002, 0, y + ts_qy(0.5e-3)), 0);
    assert_int_equal(state(0), RM_STATE_HOLD);
    /* answered: a second reading is unsolicited again */
    assert_int_equal(rm_core_on_measurement(&core, t3 + 100003, 0, y + ts_qy(3e-3)), -RM_ERR_STATE);
    assert_int_equal(state(0), RM_STATE_HOLD);
    /* an IDLE channel's verify reading is reported, not acted on */
    assert_int_equal(rm_core_on_measurement(&core, t3 + 100004, 1, ts_qy(0.2)), 0);
    assert_int_equal(state(1), RM_STATE_IDLE);
    int32_t r1 = 0;
    assert_int_equal(rm_core_get_param(&core, RM_PARAM_REMNANT, 1, &r1), 0);
    assert_int_equal(r1, ts_qy(0.2));
    /* outside the band: re-engages */
    assert_int_equal(rm_core_verify(&core, 0, 1), 1);
    assert_int_equal(tick(t3 + 100005, s, 8), 1);
    assert_int_equal(rm_core_on_measurement(&core, t3 + 100006, 0, y + ts_qy(3e-3)), 0);
    assert_int_equal(state(0), RM_STATE_RESET);
    const uint8_t k0 = core.ch[0].ls.k;
    /* a second iteration (not converged): UPDATE -> RESET */
    uint32_t now = 200000;
    int got_measure = 0;
    for (int k = 0; k < 20 && !got_measure; k++, now += 5000) {
        const int n = tick(now, s, 8);
        for (int j = 0; j < n; j++) got_measure |= s[j].measure;
    }
    assert_true(got_measure);
    assert_int_equal(rm_core_on_measurement(&core, now, 0, y + ts_qy(0.05)), 0); /* far off */
    tick(now, s, 8);
    assert_int_equal(state(0), RM_STATE_RESET);
    assert_int_equal(core.ch[0].ls.k, k0 + 1);
    /* IDLE: a target is just stored */
    assert_int_equal(cmd(RM_OP_SET_TARGET_ALL, 1, 1, 0, 0, ts_qy(0.2)), 0);
    assert_int_equal(state(1), RM_STATE_IDLE);
    int32_t tg = 0;
    assert_int_equal(rm_core_get_param(&core, RM_PARAM_TARGET, 1, &tg), 0);
    assert_int_equal(tg, ts_qy(0.2));
}

/* hold_needs_start (default 1): a target written to a HOLD channel waits for START; 0 moves it */
static void test_target_on_hold_waits_for_start(void **st)
{
    (void)st;
    init_core(1, 1);
    int32_t v = -1;
    assert_int_equal(rm_core_get_param(&core, RM_PARAM_HOLD_NEEDS_START, 0, &v), 0);
    assert_int_equal(v, 1);
    cmd(RM_OP_SET_TARGET_ALL, 0, 0, 0, 0, ts_qy(0.1));
    cmd(RM_OP_START, 0, 0, 0, 0, 0);
    uint32_t now = drive_until_state(0, RM_STATE_HOLD, 0, 1);
    assert_int_equal(cmd(RM_OP_SET_TARGET_ALL, 0, 0, 0, 0, ts_qy(0.3)), 0);
    rm_segment_t s[4];
    assert_int_equal(tick(now + 100000, s, 4), 0); /* nothing moves */
    assert_int_equal(state(0), RM_STATE_HOLD);
    assert_int_equal(cmd(RM_OP_START, 0, 0, 0, 0, 0), 0);
    assert_int_equal(rm_core_command_affected(&core), 1);
    assert_int_equal(state(0), RM_STATE_RESET);
    now = drive_until_state(0, RM_STATE_HOLD, now + 100000, 1);
    /* the old behaviour on request */
    assert_int_equal(cmd(RM_OP_SET_PARAM, 0, 0, 0, RM_PARAM_HOLD_NEEDS_START, 0), 0);
    assert_int_equal(cmd(RM_OP_SET_TARGET_ALL, 0, 0, 0, 0, ts_qy(0.15)), 0);
    assert_int_equal(state(0), RM_STATE_RESET);
    /* START of channels already iterating starts none: the ack says 0, not the range */
    assert_int_equal(cmd(RM_OP_START, 0, 0, 0, 0, 0), 0);
    assert_int_equal(rm_core_command_affected(&core), 0);
    (void)now;
}

/* after a restart: verify each engaged channel with a reading only; hold those within tol,
 * start the others */
static void test_restore_verifies_then_holds_or_starts(void **st)
{
    (void)st;
    init_core(3, 2);
    cmd(RM_OP_SET_TARGET_ALL, 0, 0, 0, 0, ts_qy(0.1));
    assert_int_equal(rm_core_restore(&core, 0), 0);
    assert_int_equal(rm_core_restore(&core, 1), 0);
    rm_segment_t s[8];
    assert_int_equal(tick(0, s, 8), 2);
    for (int k = 0; k < 2; k++) {
        assert_int_equal(s[k].voltage, 0); /* no pulse */
        assert_int_equal(s[k].measure, 1);
    }
    assert_int_equal(rm_core_on_measurement(&core, 10, 0, ts_qy(0.1 + 0.5e-3)), 0);
    assert_int_equal(state(0), RM_STATE_HOLD);
    assert_int_equal(core.ch[0].stop_reason, RM_STOP_CONVERGED);
    assert_int_equal(rm_core_on_measurement(&core, 10, 1, ts_qy(0.3)), 0);
    assert_int_equal(state(1), RM_STATE_RESET); /* outside tol: starts afresh */
    assert_int_equal(state(2), RM_STATE_IDLE);  /* not engaged before: untouched */
    assert_int_equal(rm_core_restore(&core, 1), -RM_ERR_STATE);
    assert_int_equal(rm_core_restore(&core, 3), -RM_ERR_BAD_CHANNEL);
}

/* measurements stop (plant gone): no new pulse after stall_us, every active channel faults with
 * the cause after timeout_us, nothing faults while the others still answer */
static void test_measurements_stop(void **st)
{
    (void)st;
    init_core(6, 2);
    cmd(RM_OP_SET_PARAM, 0, 0, 0, RM_PARAM_STALL_US, 2000);
    cmd(RM_OP_SET_TARGET_ALL, 0, 0, 0, 0, ts_qy(0.1));
    cmd(RM_OP_SET_PARAM, 0, 0, 0, RM_PARAM_TOL, ts_qy(1e-6)); /* keeps iterating */
    cmd(RM_OP_START, 0, 0, 0, 0, 0);
    rm_segment_t s[16];
    uint32_t now = 0;
    int resets_after_stall = 0;
    uint32_t first_await = 0;
    for (; now < 40000; now += 100) {
        const int n = tick(now, s, 16);
        for (int j = 0; j < n; j++) {
            if (s[j].measure && first_await == 0U) first_await = now;
            if (first_await != 0U && now > first_await + 2100U && s[j].voltage == -tab.a_max) resets_after_stall++;
        }
    }
    assert_true(first_await > 0U);
    assert_int_equal(resets_after_stall, 0); /* no new pulse once stalled */
    rm_node_summary_t sum;
    rm_core_summary(&core, &sum);
    assert_int_equal(sum.active, 0);
    assert_int_equal(sum.faulted, 6);
    assert_true(rm_core_faults(&core)->stops >= 1U);
    int32_t cause = 0, v = 0;
    int stopped = 0, timed_out = 0;
    for (uint16_t i = 0; i < 6; i++) {
        rm_core_get_param(&core, RM_PARAM_FAULT_CAUSE, i, &cause);
        stopped += cause == -RM_ERR_MEASUREMENTS_STOPPED;
        timed_out += cause == -RM_ERR_MEASUREMENT_TIMEOUT;
        rm_core_get_param(&core, RM_PARAM_V_NOW, i, &v);
        assert_int_equal(v, 0); /* ramped to 0 V */
    }
    assert_int_equal(timed_out, 1);
    assert_int_equal(stopped, 5);
    /* clear + start resumes; with measurements answered nothing faults */
    assert_int_equal(cmd(RM_OP_START, 0, 0, 0, 0, 0), -RM_ERR_CHANNELS_FAULTED);
    assert_int_equal(cmd(RM_OP_CLEAR_FAULT, 0, 0, 0, 0, 0), 0);
    assert_int_equal(rm_core_get_param(&core, RM_PARAM_FAULT_CAUSE, 0, &cause), 0);
    assert_int_equal(cause, 0);
    assert_int_equal(cmd(RM_OP_START, 0, 0, 0, 0, 0), 0);
    assert_int_equal(rm_core_command_affected(&core), 6);
    const uint32_t faults = rm_core_faults(&core)->count;
    for (uint32_t end = now + 60000; now < end; now += 100) {
        const int n = tick(now, s, 16);
        for (int j = 0; j < n; j++)
            if (s[j].measure) rm_core_on_measurement(&core, now, s[j].channel, ts_qy(0.05));
    }
    assert_int_equal(rm_core_faults(&core)->count, faults);
}

static uint32_t drive_until_state(uint16_t ch, uint8_t st, uint32_t now, int deliver)
{
    rm_segment_t s[16];
    for (int k = 0; k < 2000; k++, now += 500) {
        const int n = tick(now, s, 16);
        for (int j = 0; j < n; j++) {
            rs_plant_apply(plants[s[j].channel], ts_v(s[j].voltage));
            if (s[j].measure && deliver)
                rm_core_on_measurement(&core, now, s[j].channel, ts_qy(rs_plant_output(plants[s[j].channel])));
        }
        if (state(ch) == st) return now;
    }
    fail_msg("state %u not reached", st);
    return now;
}

static void test_timeout_fault_clear(void **st)
{
    (void)st;
    init_core(2, 1);
    cmd(RM_OP_SET_TARGET_ALL, 0, 0, 0, 0, ts_qy(0.1));
    cmd(RM_OP_START, 0, 1, 0, 0, 0);
    uint32_t now = drive_until_state(0, RM_STATE_AWAIT_MEASUREMENT, 0, 0);
    rm_segment_t s[4];
    tick(now + 3000, s, 4);
    assert_int_equal(state(0), RM_STATE_AWAIT_MEASUREMENT); /* within the 5 ms timeout */
    now = drive_until_state(0, RM_STATE_FAULT, now, 0);
    assert_int_equal(core.ch[0].stop_reason, RM_STOP_FAULT);
    assert_int_equal(core.ch[0].v_now, 0);
    rm_node_summary_t sum;
    rm_core_summary(&core, &sum);
    assert_int_equal(sum.faulted, 1);
    assert_int_equal(sum.idle, 1);
    /* START does not restart a faulted channel; CLEAR_FAULT -> IDLE */
    cmd(RM_OP_START, 0, 1, 0, 0, 0);
    assert_int_equal(state(0), RM_STATE_FAULT);
    assert_int_equal(cmd(RM_OP_CLEAR_FAULT, 0, 0, 0, 0, 0), 0);
    assert_int_equal(state(0), RM_STATE_IDLE);
    assert_int_equal(core.ch[0].stop_reason, RM_STOP_NONE);
    /* a late measurement after the fault is refused */
    assert_int_equal(rm_core_on_measurement(&core, now, 0, 0), -RM_ERR_STATE);
}

static void test_abort_and_sensor_lost(void **st)
{
    (void)st;
    init_core(3, 3);
    cmd(RM_OP_SET_TARGET_ALL, 0, 0, 0, 0, ts_qy(0.1));
    cmd(RM_OP_SET_PARAM, 0, 0, 0, RM_PARAM_TIMEOUT_US, 1000000); /* no timeout in this test */
    cmd(RM_OP_START, 0, 0, 0, 0, 0);
    rm_segment_t s[16];
    assert_int_equal(tick(0, s, 16), 3); /* three resets to -A_max, one amplifier each */
    assert_int_equal(core.amps_in_use, 3);
    /* ABORT of channel 0 in the middle of its reset ramp: a segment to 0 V at once */
    assert_int_equal(cmd(RM_OP_ABORT, 0, 1, 0, 0, 0), 0);
    assert_int_equal(state(0), RM_STATE_IDLE);
    assert_int_equal(core.ch[0].stop_reason, RM_STOP_STOPPED);
    int n = tick(100, s, 16);
    assert_int_equal(n, 1);
    assert_int_equal(s[0].channel, 0);
    assert_int_equal(s[0].voltage, 0);
    /* sensor lost on channel 1 while driving, not asked for: refused, nothing changes */
    assert_int_equal(rm_core_on_measurement(&core, 200, 1, RM_SENSOR_LOST), -RM_ERR_STATE);
    assert_int_equal(state(1), RM_STATE_RESET);
    /* asked for (its measured segment sent): FAULT, cause SENSOR_LOST */
    const uint32_t t1 = drive_until_state(1, RM_STATE_AWAIT_MEASUREMENT, 200, 0);
    assert_int_equal(rm_core_on_measurement(&core, t1, 1, RM_SENSOR_LOST), 0);
    assert_int_equal(state(1), RM_STATE_FAULT);
    int32_t cause = 0;
    assert_int_equal(rm_core_get_param(&core, RM_PARAM_FAULT_CAUSE, 1, &cause), 0);
    assert_int_equal(cause, -RM_ERR_SENSOR_LOST);
    assert_int_equal(rm_core_faults(&core)->count, 1);
    assert_int_equal(rm_core_faults(&core)->last_channel, 1);
    /* START with a FAULT channel in the range: refused, nothing starts, the count says why */
    memcpy(&snap, &core, sizeof(core));
    assert_int_equal(cmd(RM_OP_START, 0, 2, 0, 0, 0), -RM_ERR_CHANNELS_FAULTED);
    assert_int_equal(rm_core_command_affected(&core), 1);
    assert_int_equal(state(0), RM_STATE_IDLE);
    /* both release their amplifiers once at 0 V; channel 2 carries on */
    tick(t1 + 20000, s, 16);
    assert_int_equal(core.ch[0].flags & 1, 0);
    assert_int_equal(core.ch[1].flags & 1, 0);
    assert_int_equal(core.ch[0].v_now, 0);
    assert_int_equal(core.ch[1].v_now, 0);
    assert_true(state(2) >= RM_STATE_RESET && state(2) <= RM_STATE_AWAIT_MEASUREMENT); /* carries on */
    /* abort everything: channel 2 ends at 0 V, IDLE */
    assert_int_equal(cmd(RM_OP_ABORT, 0, 0, 0, 0, 0), 0);
    tick(t1 + 20100, s, 16);
    assert_int_equal(state(2), RM_STATE_IDLE);
    assert_int_equal(core.ch[2].v_now, 0);
    assert_int_equal(state(1), RM_STATE_FAULT); /* abort does not clear a fault */
}

static void test_stop(void **st)
{
    (void)st;
    init_core(2, 1);
    cmd(RM_OP_SET_TARGET_ALL, 0, 0, 0, 0, ts_qy(0.1));
    cmd(RM_OP_SET_PARAM, 0, 0, 0, RM_PARAM_TOL, ts_qy(1e-6)); /* never converges */
    cmd(RM_OP_START, 0, 0, 0, 0, 0);
    rm_segment_t s[4];
    tick(0, s, 4); /* channel 0 gets the amplifier, channel 1 waits */
    assert_int_equal(core.ch[1].flags & 1, 0);
    assert_int_equal(cmd(RM_OP_STOP, 0, 0, 0, 0, 0), 0);
    assert_int_equal(state(1), RM_STATE_HOLD); /* not driven yet: holds at once */
    assert_int_equal(core.ch[1].stop_reason, RM_STOP_STOPPED);
    assert_int_equal(state(0), RM_STATE_RESET); /* finishes its pulse */
    const uint32_t now = drive_until_state(0, RM_STATE_HOLD, 1, 1);
    assert_int_equal(core.ch[0].stop_reason, RM_STOP_STOPPED);
    assert_int_equal(core.ch[0].v_now, 0);
    (void)now;
}

/* rejected commands change nothing (byte-identical core) */
static void expect_rejected(const rm_command_t *c, int err)
{
    memcpy(&snap, &core, sizeof(core));
    assert_int_equal(rm_core_command(&core, c), -err);
    assert_memory_equal(&snap, &core, sizeof(core));
}

static void test_bad_commands(void **st)
{
    (void)st;
    init_core(8, 2);
    cmd(RM_OP_SET_TARGET_ALL, 0, 0, 0, 0, ts_qy(0.1));
    cmd(RM_OP_START, 0, 4, 0, 0, 0);
    rm_segment_t s[8];
    tick(0, s, 8);
    const rm_command_t bad[] = {
        {0, 0, 0, 0, 0, 0, 0},                                     /* opcode 0 */
        {RM_OP_GET_PARAM, 0, 0, 0, 0, RM_PARAM_TOL, 0},            /* GET_PARAM: rm_core_get_param */
        {11, 0, 0, 0, 0, 0, 0},                                    /* opcode 11 */
        {RM_OP_START, 0, 8, 1, 0, 0, 0},                           /* channel 8 of 8 */
        {RM_OP_START, 0, 5, 4, 0, 0, 0},                           /* 5..8 */
        {RM_OP_SELECT_LAW, 0, 0, 0, 4, 0, 0},                      /* law 4 */
        {RM_OP_SET_PARAM, 0, 0, 0, 0, 99, 1},                      /* unknown param */
        {RM_OP_SET_PARAM, 0, 0, 0, 0, RM_PARAM_TOL, 0},            /* tol 0 */
        {RM_OP_SET_PARAM, 0, 0, 0, 0, RM_PARAM_MAX_ITER, 256},     /* max_iter */
        {RM_OP_SET_PARAM, 0, 0, 0, 0, RM_PARAM_A0, RM_VOLTS(401)}, /* a0 > A_max */
        {RM_OP_SET_PARAM, 0, 0, 0, 0, RM_PARAM_LAMBDA, -5},
        {RM_OP_SET_PARAM, 0, 0, 0, 0, RM_PARAM_GAIN, 0},
        {RM_OP_SET_PARAM, 0, 0, 0, 0, RM_PARAM_OFFSET, RM_Y_WIRE_MAX + 1},
        {RM_OP_SET_PARAM, 0, 0, 0, 0, RM_PARAM_SLEW, 0},
        {RM_OP_SET_PARAM, 0, 0, 0, 0, RM_PARAM_SLEW, 70000},
        {RM_OP_SET_PARAM, 0, 0, 0, 0, RM_PARAM_N_AMP, 9},
        {RM_OP_SET_PARAM, 0, 0, 0, 0, RM_PARAM_SLEW, RM_SLEW_LIMIT + 1},  /* hard limit */
        {RM_OP_SET_PARAM, 0, 0, 0, 0, RM_PARAM_N_AMP, 3},                 /* more than the node has */
        {RM_OP_SET_PARAM, 0, 0, 0, 0, RM_PARAM_V_NOW, 0},                 /* read-only */
        {RM_OP_SET_PARAM, 0, 0, 0, 0, RM_PARAM_FAULT_CAUSE, 0},           /* read-only */
        {RM_OP_SET_PARAM, 0, 0, 0, 0, RM_PARAM_HOLD_NEEDS_START, 2},
        {RM_OP_SET_PARAM, 0, 0, 0, 0, RM_PARAM_TIMEOUT_US, 0},
        {RM_OP_SET_TARGET_ALL, 0, 0, 0, 0, 0, RM_SENSOR_LOST},
        {RM_OP_SET_TARGET_ALL, 0, 0, 0, 0, 0, RM_Y_WIRE_MAX + 1},
        {RM_OP_SET_TARGET_ALL, 0, 9, 0, 0, 0, 0},
    };
    const int err[] = {RM_ERR_BAD_OPCODE, RM_ERR_BAD_OPCODE, RM_ERR_BAD_OPCODE, RM_ERR_BAD_CHANNEL, RM_ERR_BAD_CHANNEL, RM_ERR_BAD_LAW,
                       RM_ERR_BAD_PARAM,  RM_ERR_BAD_PARAM,  RM_ERR_BAD_PARAM,   RM_ERR_BAD_PARAM,   RM_ERR_BAD_PARAM,
                       RM_ERR_BAD_PARAM,  RM_ERR_BAD_PARAM,  RM_ERR_BAD_PARAM,   RM_ERR_BAD_PARAM,   RM_ERR_BAD_PARAM,
                       RM_ERR_HARD_LIMIT, RM_ERR_HARD_LIMIT, RM_ERR_BAD_PARAM, RM_ERR_BAD_PARAM, RM_ERR_BAD_PARAM,
                       RM_ERR_BAD_PARAM,  RM_ERR_INVALID_ARGUMENT, RM_ERR_INVALID_ARGUMENT, RM_ERR_BAD_CHANNEL};
    for (size_t k = 0; k < sizeof(bad) / sizeof(bad[0]); k++) expect_rejected(&bad[k], err[k]);
    assert_int_equal(rm_core_command(&core, NULL), -RM_ERR_INVALID_ARGUMENT);
    /* SetTargets: one bad entry among good ones -> nothing */
    rm_target_t t[3] = {{0, ts_qy(0.2)}, {1, ts_qy(0.3)}, {8, ts_qy(0.1)}};
    memcpy(&snap, &core, sizeof(core));
    assert_int_equal(rm_core_set_targets(&core, t, 3), -RM_ERR_BAD_CHANNEL);
    assert_memory_equal(&snap, &core, sizeof(core));
    t[2].channel = 2;
    t[2].target = RM_SENSOR_LOST;
    assert_int_equal(rm_core_set_targets(&core, t, 3), -RM_ERR_INVALID_ARGUMENT);
    assert_memory_equal(&snap, &core, sizeof(core));
    /* other refused inputs */
    assert_int_equal(rm_core_on_measurement(&core, 0, 8, 0), -RM_ERR_BAD_CHANNEL);
    assert_int_equal(rm_core_on_measurement(&core, 0, 0, RM_Y_WIRE_MAX + 1), -RM_ERR_STATE); /* not asked */
    assert_memory_equal(&snap, &core, sizeof(core));
    rm_channel_status_t cs;
    assert_int_equal(rm_core_channel_status(&core, 8, &cs), -RM_ERR_BAD_CHANNEL);
    assert_int_equal(rm_core_set_channel_model(&core, 0, &tab, RM_GAIN_ONE, 0), -RM_ERR_STATE); /* active */
    assert_memory_equal(&snap, &core, sizeof(core));
    /* valid ones do change things */
    assert_int_equal(cmd(RM_OP_SET_PARAM, 0, 0, 0, RM_PARAM_N_AMP, 1), 0);
    assert_int_equal(core.cfg.n_amp, 1);
    assert_int_equal(cmd(RM_OP_SELECT_LAW, 2, 2, RM_LAW_NEWTON, 0, 0), 0);
    assert_int_equal(core.ch[2].law, RM_LAW_NEWTON);
    assert_int_equal(core.ch[4].law, RM_LAW_SAFE_SECANT);
    assert_int_equal(cmd(RM_OP_SET_PARAM, 5, 1, 0, RM_PARAM_TOL, ts_qy(2e-3)), 0);
    assert_int_equal(core.ch[5].lp.tol, ts_qy(2e-3));
    assert_int_equal(core.ch[6].lp.tol, ts_qy(1e-3));
    assert_int_equal(rm_core_set_channel_model(&core, 6, &tab, RM_GAIN_ONE + 100, 5), 0); /* idle */
}

/* fairness and the amplifier bound on a 16-channel node with 3 amplifiers */
static void test_scheduler_fair(void **st)
{
    (void)st;
    const uint16_t C = 16, NA = 3;
    init_core(C, NA);
    /* a slow law (tiny baseline gain) keeps every channel iterating */
    cmd(RM_OP_SELECT_LAW, 0, 0, RM_LAW_BASELINE, 0, 0);
    cmd(RM_OP_SET_PARAM, 0, 0, 0, RM_PARAM_LAMBDA, RM_GAIN_ONE);
    cmd(RM_OP_SET_PARAM, 0, 0, 0, RM_PARAM_MAX_ITER, 255);
    cmd(RM_OP_SET_TARGET_ALL, 0, 0, 0, 0, ts_qy(0.3));
    cmd(RM_OP_START, 0, 0, 0, 0, 0);
    int resets[16] = {0};
    uint32_t last_grant[16] = {0}, max_gap = 0;
    rm_segment_t s[4];
    uint32_t now = 0;
    for (int k = 0; k < 20000; k++, now += 250) {
        /* cap 2 per tick: hand-out is rationed too */
        const int n = tick(now, s, 2);
        int driven = 0;
        for (uint16_t i = 0; i < C; i++) driven += core.ch[i].flags & 1;
        assert_true(driven <= NA);
        assert_true(core.amps_in_use <= NA);
        for (int j = 0; j < n; j++) {
            const uint16_t ch = s[j].channel;
            if (s[j].voltage == -tab.a_max) {
                if (resets[ch] > 0 && now - last_grant[ch] > max_gap) max_gap = now - last_grant[ch];
                resets[ch]++;
                last_grant[ch] = now;
            }
            if (s[j].measure) rm_core_on_measurement(&core, now, ch, ts_qy(0.0));
        }
    }
    int mn = 1 << 30, mx = 0;
    for (uint16_t i = 0; i < C; i++) {
        if (resets[i] < mn) mn = resets[i];
        if (resets[i] > mx) mx = resets[i];
    }
    printf("# 16 channels, 3 amplifiers: iterations per channel %d..%d, max gap between grants %u us\n", mn, mx, max_gap);
    assert_true(mn > 0);
    assert_true(mx - mn <= 1); /* round robin */
}

static void test_status_dirty(void **st)
{
    (void)st;
    init_core(40, 4);
    rm_channel_status_t out[16];
    while (rm_core_pop_status(&core, out, 16) > 0) {
    }
    assert_int_equal(rm_core_dirty_count(&core), 0);
    /* a new target (no stop, no iteration) is not reported by itself; QUERY marks */
    cmd(RM_OP_SET_TARGET_ALL, 0, 0, 0, 0, ts_qy(0.1));
    assert_int_equal(rm_core_dirty_count(&core), 0);
    cmd(RM_OP_QUERY, 0, 0, 0, 0, 0);
    assert_int_equal(rm_core_dirty_count(&core), 40);
    assert_int_equal(rm_core_pop_status(&core, out, 16), 16);
    assert_int_equal(rm_core_dirty_count(&core), 24);
    assert_int_equal(rm_core_pop_status(&core, out, 16), 16);
    assert_int_equal(out[0].channel, 16);
    assert_int_equal(rm_core_pop_status(&core, out, 16), 8);
    assert_int_equal(rm_core_pop_status(&core, out, 16), 0);
    cmd(RM_OP_QUERY, 3, 2, 0, 0, 0);
    assert_int_equal(rm_core_pop_status(&core, out, 16), 2);
    assert_int_equal(out[0].channel, 3);
    assert_int_equal(out[1].channel, 4);
    assert_int_equal(out[0].target, ts_qy(0.1));
    cmd(RM_OP_START, 10, 5, 0, 0, 0);
    rm_node_summary_t sum;
    rm_core_summary(&core, &sum);
    assert_int_equal(sum.channels, 40);
    assert_int_equal(sum.active, 5);
    assert_int_equal(sum.idle, 35);
    assert_int_equal(rm_core_dirty_count(&core), 0); /* RESET: intermediate, not reported */
    /* coalesced: marking twice before a pop gives one status with the latest state */
    cmd(RM_OP_STOP, 10, 5, 0, 0, 0); /* not driven yet: HOLD / STOPPED at once */
    cmd(RM_OP_QUERY, 10, 5, 0, 0, 0);
    assert_int_equal(rm_core_dirty_count(&core), 5);
    assert_int_equal(rm_core_pop_status(&core, out, 16), 5);
    assert_int_equal(out[0].state, RM_STATE_HOLD);
    assert_int_equal(out[0].stop_reason, RM_STOP_STOPPED);
}

/* Status policy: no status for RESET / PULSE / AWAIT (intermediate); one when an iteration
 * completes, one when the channel stops (HOLD with its reason), one on QUERY. */
static void test_status_policy(void **st)
{
    (void)st;
    init_core(2, 2);
    rm_channel_status_t out[4];
    rm_segment_t s[8];
    cmd(RM_OP_SET_TARGET_ALL, 0, 0, 0, 0, ts_qy(0.1));
    cmd(RM_OP_SET_PARAM, 0, 0, 0, RM_PARAM_MAX_ITER, 2);
    cmd(RM_OP_START, 0, 1, 0, 0, 0);
    assert_int_equal(rm_core_dirty_count(&core), 0); /* RESET */
    uint32_t now = 0;
    int32_t y = 0;
    for (int it = 0; it < 2; it++) {
        int measured = 0;
        for (int k = 0; k < 40 && !measured; k++, now += 5000) {
            const int n = tick(now, s, 8);
            for (int j = 0; j < n; j++) measured |= s[j].measure;
            /* RESET, PULSE, AWAIT: silent (the first iteration's status is still unsent) */
            assert_int_equal(rm_core_dirty_count(&core), it);
        }
        assert_true(measured);
        assert_int_equal(state(0), RM_STATE_AWAIT_MEASUREMENT);
        assert_int_equal(rm_core_status_urgent(&core), 0);
        assert_int_equal(rm_core_on_measurement(&core, now, 0, y), 0);
        /* the pending status would be replaced by this update: urgent (second round) */
        assert_int_equal(rm_core_status_urgent(&core), it == 1 ? 1 : 0);
        if (it == 1) {
            /* popped before the update: the state it is in now, the last iteration's result */
            assert_int_equal(rm_core_pop_status(&core, out, 4), 1);
            assert_int_equal(out[0].state, RM_STATE_UPDATE);
            assert_int_equal(out[0].iteration, 2);
        }
        tick(now, s, 8); /* the update */
        assert_int_equal(rm_core_dirty_count(&core), 1); /* iteration completed */
        y -= ts_qy(0.01); /* worse: the first pulse stays the best */
    }
    /* iteration cap 2 reached; the first pulse was the best: one parking pulse first */
    assert_int_equal(state(0), RM_STATE_RESET);
    assert_int_equal(core.ch[0].ls.k, 2); /* the parking pulse is not counted */
    int measured = 0;
    for (int k = 0; k < 40 && !measured; k++, now += 5000) {
        const int n = tick(now, s, 8);
        for (int j = 0; j < n; j++) measured |= s[j].measure;
    }
    assert_int_equal(rm_core_on_measurement(&core, now, 0, 0), 0);
    tick(now, s, 8);
    assert_int_equal(rm_core_pop_status(&core, out, 4), 1); /* the stop, coalesced with the last */
    assert_int_equal(out[0].channel, 0);
    assert_int_equal(out[0].state, RM_STATE_HOLD);
    assert_int_equal(out[0].stop_reason, RM_STOP_ITERATION_CAP);
    assert_int_equal(out[0].iteration, 2); /* never above the cap */
    assert_int_equal(rm_core_pop_status(&core, out, 4), 0);
    cmd(RM_OP_QUERY, 0, 0, 0, 0, 0);
    assert_int_equal(rm_core_pop_status(&core, out, 4), 2);
    /* defaults: measurement timeout 1 s */
    rm_core_config_t cfg;
    rm_core_config_default(&cfg);
    assert_int_equal(cfg.timeout_us, 1000000U);
}

/* START right after ABORT (the ramp to 0 V still to be emitted): the ramp first, then the
 * channel restarts its iteration normally. */
static void test_start_after_abort(void **st)
{
    (void)st;
    init_core(1, 1);
    rm_segment_t s[8];
    cmd(RM_OP_SET_TARGET_ALL, 0, 0, 0, 0, ts_qy(0.1));
    cmd(RM_OP_START, 0, 0, 0, 0, 0);
    assert_int_equal(tick(0, s, 8), 1); /* reset to -A_max */
    cmd(RM_OP_ABORT, 0, 0, 0, 0, 0);
    cmd(RM_OP_START, 0, 0, 0, 0, 0);
    assert_int_equal(state(0), RM_STATE_RESET);
    assert_int_equal(tick(100, s, 8), 1);
    assert_int_equal(s[0].voltage, 0); /* the abort's ramp */
    uint32_t now = drive_until_state(0, RM_STATE_AWAIT_MEASUREMENT, 200, 0);
    assert_true(now > 200);
}

/* the whole node on sim plants: 24 channels, 4 amplifiers, all converge, voltages in range */
static void test_node_on_plants(void **st)
{
    (void)st;
    init_core(24, 4);
    rm_target_t t[24];
    double tg[24];
    ts_gauss_targets(tg, 24, 0.1, 0.0878, 3);
    for (uint16_t i = 0; i < 24; i++) {
        t[i].channel = i;
        t[i].target = ts_qy(tg[i]);
        rs_plant_set_negative_saturation(plants[i]);
    }
    rm_core_set_targets(&core, t, 24);
    cmd(RM_OP_SET_PARAM, 0, 0, 0, RM_PARAM_TOL, ts_qy(5e-3)); /* n = 200 plant: levels 1e-2 apart */
    cmd(RM_OP_START, 0, 0, 0, 0, 0);
    ts_bench_t b;
    memset(&b, 0, sizeof(b));
    b.core = &core;
    b.plants = plants;
    b.dt = 500;
    b.meas_delay = 700;
    assert_int_equal(ts_bench_run(&b, 10000000U), 0);
    rm_node_summary_t sum;
    rm_core_summary(&core, &sum);
    int conv = 0, unr = 0;
    for (uint16_t i = 0; i < 24; i++) {
        conv += core.ch[i].stop_reason == RM_STOP_CONVERGED;
        unr += core.ch[i].stop_reason == RM_STOP_UNREACHABLE;
        if (core.ch[i].stop_reason == RM_STOP_CONVERGED)
            assert_true(fabs(rs_plant_output(plants[i]) - tg[i]) <= 5e-3 + 1e-9);
    }
    assert_int_equal(sum.holding, 24);
    assert_int_equal(conv + unr, 24);
    assert_true(conv >= 20);
    assert_true(b.max_abs_v <= tab.a_max);
    printf("# node: 24 channels converged %d, unreachable %d, %ld segments, %ld measurements\n", conv, unr, b.segments,
           b.measurements);
}

/* The running indexes (src/index.c) against a recount from the channels, after every step of a
 * random workload over all RM_MAX_CHANNELS channels (every bitmap word, the last one partial or
 * full): summary, dirty count, urgency, next due time, and no timeout left unhandled by a tick. */
static void check_indexes(uint32_t now, int after_tick)
{
    /* after_tick 2: the tick had room left, so nothing due may be left behind */
    rm_node_summary_t sum;
    assert_int_equal(rm_core_summary(&core, &sum), 0);
    int idle = 0, hold = 0, fault = 0, dirty = 0, urgent = 0, amps = 0;
    uint32_t due = UINT32_MAX;
    for (uint16_t i = 0; i < core.cfg.channels; i++) {
        const rm_channel_t *ch = &core.ch[i];
        idle += ch->state == RM_STATE_IDLE;
        hold += ch->state == RM_STATE_HOLD;
        fault += ch->state == RM_STATE_FAULT;
        const int d = (core.dirty[i >> 5] >> (i & 31U)) & 1U;
        dirty += d;
        urgent |= d && ch->state == RM_STATE_UPDATE;
        amps += (ch->flags & 0x01U) != 0U;
        if ((ch->flags & 0x01U) && (ch->state == RM_STATE_RESET || ch->state == RM_STATE_PULSE) && ch->seg > 0U &&
            ch->seg < 4U) {
            const uint32_t dd = (int32_t)(now - ch->t_due) >= 0 ? 0U : ch->t_due - now;
            due = dd < due ? dd : due;
        }
        if (after_tick && ch->state == RM_STATE_AWAIT_MEASUREMENT && (ch->flags & 0x01U) == 0U) {
            assert_false((uint32_t)(now - ch->t_due) > core.cfg.timeout_us && (int32_t)(now - ch->t_due) >= 0);
        }
        if (after_tick == 2) {
            assert_false(ch->state == RM_STATE_UPDATE);
            assert_false((ch->flags & 0x01U) && (int32_t)(now - ch->t_due) > 0); /* done: next segment or released */
        }
    }
    assert_int_equal(sum.idle, idle);
    assert_int_equal(sum.holding, hold);
    assert_int_equal(sum.faulted, fault);
    assert_int_equal(sum.active, core.cfg.channels - idle - hold - fault);
    assert_int_equal(sum.amps_in_use, amps);
    assert_int_equal(rm_core_dirty_count(&core), dirty);
    assert_int_equal(rm_core_status_urgent(&core), urgent);
    assert_int_equal(rm_core_next_due(&core, now), due);
    for (unsigned k = 0; k < 6; k++) { /* the summaries: a bit per non-zero word (5: dirty) */
        for (unsigned w = 0; w < (core.cfg.channels + 31U) / 32U; w++) {
            const uint32_t word = k < 5 ? core.ix_bm[k][w] : core.dirty[w];
            assert_int_equal((core.ix_sum[k] >> w) & 1U, word != 0U);
        }
    }
}

static void test_indexes_match_recount(void **st)
{
    (void)st;
    const uint16_t nch = RM_MAX_CHANNELS;
    init_core(nch, 8);
    srand(7);
    rm_segment_t segs[40];
    rm_channel_status_t sts[9];
    uint32_t now = 0;
    check_indexes(now, 0);
    for (int step = 0; step < 6000; step++) {
        const int r = rand() % 100;
        const uint16_t first = (uint16_t)(rand() % nch);
        const uint16_t count = (uint16_t)(rand() % 3 == 0 ? 0 : 1 + rand() % (nch - first));
        const uint16_t f = count == 0 ? 0 : first;
        if (r < 4) {
            cmd(RM_OP_START, f, count, 0, 0, 0);
        } else if (r < 5) {
            cmd(RM_OP_STOP, f, count, 0, 0, 0);
        } else if (r < 6) {
            cmd(RM_OP_ABORT, f, count, 0, 0, 0);
        } else if (r < 7) {
            cmd(RM_OP_QUERY, f, count, 0, 0, 0);
        } else if (r < 8) {
            cmd(RM_OP_CLEAR_FAULT, f, count, 0, 0, 0);
        } else if (r < 10) {
            cmd(RM_OP_SET_TARGET_ALL, f, count, 0, 0, (rand() % 2001 - 1000) * (RM_Y_ONE / 4000));
        } else if (r < 11) {
            cmd(RM_OP_SET_PARAM, 0, 0, 0, RM_PARAM_TIMEOUT_US, 1000 + rand() % 8000);
        } else if (r < 40) {
            now += (uint32_t)(rand() % 3000);
            const size_t cap = (size_t)(1 + rand() % 40);
            check_indexes(now, 0);
            check_indexes(now, tick(now, segs, cap) < (int)cap ? 2 : 1);
            continue;
        } else if (r < 80) {
            for (int k = 0; k < 8; k++) { /* measurements for channels awaiting one (some lost, some late) */
                const uint16_t c = (uint16_t)(rand() % nch);
                if (core.ch[c].state == RM_STATE_AWAIT_MEASUREMENT || core.ch[c].state == RM_STATE_HOLD) {
                    const int32_t y = rand() % 200 == 0 ? RM_SENSOR_LOST : (rand() % 2001 - 1000) * (RM_Y_ONE / 4000);
                    rm_core_on_measurement(&core, now, c, y);
                }
            }
        } else {
            rm_core_pop_status(&core, sts, (size_t)(rand() % 9));
        }
        check_indexes(now, 0);
    }
    rm_node_summary_t sum;
    rm_core_summary(&core, &sum);
    printf("# indexes: %u channels, end: idle %u active %u holding %u faulted %u\n", (unsigned)nch,
           (unsigned)sum.idle, (unsigned)sum.active, (unsigned)sum.holding, (unsigned)sum.faulted);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_init_validation),   cmocka_unit_test(test_transitions_single),
        cmocka_unit_test(test_timeout_fault_clear), cmocka_unit_test(test_abort_and_sensor_lost),
        cmocka_unit_test(test_stop),              cmocka_unit_test(test_bad_commands),
        cmocka_unit_test(test_scheduler_fair),    cmocka_unit_test(test_status_dirty),
        cmocka_unit_test(test_status_policy), cmocka_unit_test(test_start_after_abort),
        cmocka_unit_test(test_node_on_plants),    cmocka_unit_test(test_indexes_match_recount),
        cmocka_unit_test(test_target_on_hold_waits_for_start), cmocka_unit_test(test_measurements_stop),
        cmocka_unit_test(test_restore_verifies_then_holds_or_starts),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
