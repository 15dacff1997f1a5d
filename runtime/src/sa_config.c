/* Configuration defaults and validation of every parameter. */
#include "strongarm_rt/sa_controller.h"
#include "sa_internal.h"
#include <math.h>
#include <stddef.h>
#include <string.h>

int sa_config_init(sa_config_t *cfg)
{
    const double nan = sa_nan();
    if (!cfg) return SA_ERR_NULL;
    memset(cfg, 0, sizeof *cfg);
    /* generic defaults: a 1 kHz loop */
    cfg->dt_s = 1e-3;
    cfg->deadline_tol_s = 0.5e-3;
    cfg->watchdog_timeout_s = 10e-3;
    cfg->f_lp_order = 2;
    cfg->f_lp_cutoff_hz = 20.0;
    cfg->v_est_cutoff_hz = 30.0;
    cfg->tare_samples = 200;
    cfg->tare_on_activate = 0u;
    cfg->stale_max = 3;
    cfg->counter_jump_max = 3u;
    cfg->stuck_samples = 50;
    cfg->enc_frozen_samples = 50;
    cfg->safe_ramp_s = 0.05;
    cfg->engage_ramp_s = 0.1;
    cfg->release_time_s = 0.03;
    cfg->engage_time_s = 0.02;
    cfg->load_on_time_s = 0.05;
    cfg->load_drop_time_s = 0.1;
    cfg->sat_time_s = 0.2;
    cfg->f_eh_bias = 0.0;
    cfg->f_en_bias = 0.0;
    cfg->grav_c0 = 0.0;
    cfg->grav_ccos = 0.0;
    cfg->load_check = 0;
    cfg->f_en_sensor = SA_SENSOR_ABSENT;
    cfg->v_source = SA_VSRC_ESTIMATED;
    /* device-specific: NaN = must be set (configure refuses NaN) */
    cfg->law = 0;
    cfg->cmd_kind = 0;
    cfg->tare_v_max = nan;
    cfg->k_a = nan;
    cfg->k_d = nan;
    cfg->k_p = nan;
    cfg->f_ff = nan;
    cfg->law_state_max = nan;
    cfg->u_min = nan;
    cfg->u_max = nan;
    cfg->u_rate_max = nan;
    cfg->safe_c0 = nan;
    cfg->safe_cy = nan;
    cfg->safe_cv = nan;
    cfg->safe_cen = nan;
    cfg->release_force = nan;
    cfg->engage_force = nan;
    cfg->load_on_force = nan;
    cfg->load_lost_force = nan;
    cfg->f_eh_limit = nan;
    cfg->f_en_limit = nan;
    cfg->y_min = nan;
    cfg->y_max = nan;
    cfg->v_limit = nan;
    cfg->f_eh_raw_min = nan;
    cfg->f_eh_raw_max = nan;
    cfg->f_en_raw_min = nan;
    cfg->f_en_raw_max = nan;
    cfg->y_raw_min = nan;
    cfg->y_raw_max = nan;
    cfg->v_raw_min = nan;
    cfg->v_raw_max = nan;
    cfg->f_eh_spike = nan;
    cfg->f_en_spike = nan;
    cfg->y_spike = nan;
    cfg->v_spike = nan;
    cfg->stuck_v_min = nan;
    cfg->enc_v_min = nan;
    cfg->h1.n_sections = 0;
    cfg->h2.n_sections = 0;
    return SA_OK;
}

/* Every double field of sa_config_t with the code that names it.  Checked
 * for finiteness FIRST and unconditionally: a NaN or an infinity is refused in
 * a field the configuration at hand does not use too (f_lp_cutoff_hz with the
 * filter off, the load fields without load_check, the f_en fields without a
 * load cell, k_a..f_ff with another law, ...).  No field takes infinity as
 * "no limit".  The count is asserted against the struct layout below. */
typedef struct {
    size_t offset;
    int code;
} sa_double_field_t;

static const sa_double_field_t sa_double_fields[] = {
    {offsetof(sa_config_t, dt_s), SA_ERR_CFG_DT},
    {offsetof(sa_config_t, deadline_tol_s), SA_ERR_CFG_DEADLINE_TOL},
    {offsetof(sa_config_t, watchdog_timeout_s), SA_ERR_CFG_WATCHDOG_TIMEOUT},
    {offsetof(sa_config_t, f_lp_cutoff_hz), SA_ERR_CFG_F_LP_CUTOFF},
    {offsetof(sa_config_t, v_est_cutoff_hz), SA_ERR_CFG_V_EST_CUTOFF},
    {offsetof(sa_config_t, tare_v_max), SA_ERR_CFG_TARE_V_MAX},
    {offsetof(sa_config_t, f_eh_bias), SA_ERR_CFG_F_EH_BIAS},
    {offsetof(sa_config_t, f_en_bias), SA_ERR_CFG_F_EN_BIAS},
    {offsetof(sa_config_t, grav_c0), SA_ERR_CFG_GRAV_C0},
    {offsetof(sa_config_t, grav_ccos), SA_ERR_CFG_GRAV_CCOS},
    {offsetof(sa_config_t, k_a), SA_ERR_CFG_K_A},
    {offsetof(sa_config_t, k_d), SA_ERR_CFG_K_D},
    {offsetof(sa_config_t, k_p), SA_ERR_CFG_K_P},
    {offsetof(sa_config_t, f_ff), SA_ERR_CFG_F_FF},
    {offsetof(sa_config_t, law_state_max), SA_ERR_CFG_LAW_STATE_MAX},
    {offsetof(sa_config_t, u_min), SA_ERR_CFG_U_MIN},
    {offsetof(sa_config_t, u_max), SA_ERR_CFG_U_MAX},
    {offsetof(sa_config_t, u_rate_max), SA_ERR_CFG_U_RATE_MAX},
    {offsetof(sa_config_t, sat_time_s), SA_ERR_CFG_SAT_TIME},
    {offsetof(sa_config_t, safe_c0), SA_ERR_CFG_SAFE_C0},
    {offsetof(sa_config_t, safe_cy), SA_ERR_CFG_SAFE_CY},
    {offsetof(sa_config_t, safe_cv), SA_ERR_CFG_SAFE_CV},
    {offsetof(sa_config_t, safe_cen), SA_ERR_CFG_SAFE_CEN},
    {offsetof(sa_config_t, safe_ramp_s), SA_ERR_CFG_SAFE_RAMP},
    {offsetof(sa_config_t, engage_ramp_s), SA_ERR_CFG_ENGAGE_RAMP},
    {offsetof(sa_config_t, release_force), SA_ERR_CFG_RELEASE_FORCE},
    {offsetof(sa_config_t, release_time_s), SA_ERR_CFG_RELEASE_TIME},
    {offsetof(sa_config_t, engage_force), SA_ERR_CFG_ENGAGE_FORCE},
    {offsetof(sa_config_t, engage_time_s), SA_ERR_CFG_ENGAGE_TIME},
    {offsetof(sa_config_t, load_on_force), SA_ERR_CFG_LOAD_ON_FORCE},
    {offsetof(sa_config_t, load_on_time_s), SA_ERR_CFG_LOAD_ON_TIME},
    {offsetof(sa_config_t, load_lost_force), SA_ERR_CFG_LOAD_LOST_FORCE},
    {offsetof(sa_config_t, load_drop_time_s), SA_ERR_CFG_LOAD_DROP_TIME},
    {offsetof(sa_config_t, f_eh_limit), SA_ERR_CFG_F_EH_LIMIT},
    {offsetof(sa_config_t, f_en_limit), SA_ERR_CFG_F_EN_LIMIT},
    {offsetof(sa_config_t, y_min), SA_ERR_CFG_Y_LIMITS},
    {offsetof(sa_config_t, y_max), SA_ERR_CFG_Y_LIMITS},
    {offsetof(sa_config_t, v_limit), SA_ERR_CFG_V_LIMIT},
    {offsetof(sa_config_t, f_eh_raw_min), SA_ERR_CFG_F_EH_RANGE},
    {offsetof(sa_config_t, f_eh_raw_max), SA_ERR_CFG_F_EH_RANGE},
    {offsetof(sa_config_t, f_en_raw_min), SA_ERR_CFG_F_EN_RANGE},
    {offsetof(sa_config_t, f_en_raw_max), SA_ERR_CFG_F_EN_RANGE},
    {offsetof(sa_config_t, y_raw_min), SA_ERR_CFG_Y_RANGE},
    {offsetof(sa_config_t, y_raw_max), SA_ERR_CFG_Y_RANGE},
    {offsetof(sa_config_t, v_raw_min), SA_ERR_CFG_V_RANGE},
    {offsetof(sa_config_t, v_raw_max), SA_ERR_CFG_V_RANGE},
    {offsetof(sa_config_t, f_eh_spike), SA_ERR_CFG_F_EH_SPIKE},
    {offsetof(sa_config_t, f_en_spike), SA_ERR_CFG_F_EN_SPIKE},
    {offsetof(sa_config_t, y_spike), SA_ERR_CFG_Y_SPIKE},
    {offsetof(sa_config_t, v_spike), SA_ERR_CFG_V_SPIKE},
    {offsetof(sa_config_t, stuck_v_min), SA_ERR_CFG_STUCK_V_MIN},
    {offsetof(sa_config_t, enc_v_min), SA_ERR_CFG_ENC_V_MIN},
};
#define SA_N_DOUBLE_FIELDS (sizeof sa_double_fields / sizeof sa_double_fields[0])
/* the doubles are the leading block of sa_config_t, dt_s .. enc_v_min: a new
 * double field that is not in the table fails to compile */
SA_STATIC_ASSERT(offsetof(sa_config_t, law) == SA_N_DOUBLE_FIELDS * sizeof(double), every_double_field_listed);
SA_STATIC_ASSERT(offsetof(sa_config_t, dt_s) == 0, doubles_lead_the_config);

static int all_finite(const double *x, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i)
        if (!isfinite(x[i])) return 0;
    return 1;
}

/* The first non-finite field: its code, or SA_OK.  The law blocks are checked
 * whole (also the entries beyond n_sections / the used dimensions, which the
 * step ignores): SA_ERR_CFG_H1, SA_ERR_CFG_H2, SA_ERR_CFG_SS. */
static int first_nonfinite(const sa_config_t *c)
{
    size_t i;
    for (i = 0; i < SA_N_DOUBLE_FIELDS; ++i) {
        double x;
        memcpy(&x, (const char *)c + sa_double_fields[i].offset, sizeof x);
        if (!isfinite(x)) return sa_double_fields[i].code;
    }
    if (!all_finite(&c->h1.sos[0][0], sizeof c->h1.sos / sizeof(double))) return SA_ERR_CFG_H1;
    if (!all_finite(&c->h2.sos[0][0], sizeof c->h2.sos / sizeof(double))) return SA_ERR_CFG_H2;
    if (!all_finite(&c->ss.a[0][0], sizeof c->ss.a / sizeof(double)) ||
        !all_finite(&c->ss.b[0][0], sizeof c->ss.b / sizeof(double)) ||
        !all_finite(&c->ss.c[0][0], sizeof c->ss.c / sizeof(double)) ||
        !all_finite(&c->ss.d[0][0], sizeof c->ss.d / sizeof(double)))
        return SA_ERR_CFG_SS;
    return SA_OK;
}

static int fin(double x) { return isfinite(x) != 0; }
static int pos(double x) { return isfinite(x) && x > 0.0; }
/* a duration: finite, at least one tick, at most tmax */
static int dur(double t, double dt, double tmax) { return isfinite(t) && t >= dt * (1.0 - 1e-9) && t <= tmax; }
static int below_nyquist(double fc, double dt) { return isfinite(fc) && fc > 0.0 && fc * dt < 0.5; }
static int range_ok(double lo, double hi) { return fin(lo) && fin(hi) && lo < hi; }

int sa_config_validate(const sa_config_t *c)
{
    const double dt = c ? c->dt_s : 0.0;
    const int fen = c ? (c->f_en_sensor == SA_SENSOR_PRESENT) : 0;
    int observable, rc;
    if (!c) return SA_ERR_NULL;
    rc = first_nonfinite(c);
    if (rc != SA_OK) return rc;
    /* timing */
    if (!fin(dt) || dt < 1e-5 || dt > 1.0) return SA_ERR_CFG_DT;
    if (!dur(c->watchdog_timeout_s, 2.0 * dt, 10.0)) return SA_ERR_CFG_WATCHDOG_TIMEOUT;
    if (!pos(c->deadline_tol_s) || !(c->deadline_tol_s < c->watchdog_timeout_s - dt)) return SA_ERR_CFG_DEADLINE_TOL;
    if (c->stale_max < 0 || c->stale_max > 1000) return SA_ERR_CFG_STALE_MAX;
    if (c->counter_jump_max < 1u || c->counter_jump_max > 1000000u) return SA_ERR_CFG_COUNTER_JUMP_MAX;
    /* conditioning */
    if (c->f_lp_order < 0 || c->f_lp_order > 2) return SA_ERR_CFG_F_LP_ORDER;
    if (c->f_lp_order > 0 && !below_nyquist(c->f_lp_cutoff_hz, dt)) return SA_ERR_CFG_F_LP_CUTOFF;
    if (c->v_source != SA_VSRC_MEASURED && c->v_source != SA_VSRC_ESTIMATED) return SA_ERR_CFG_V_SOURCE;
    if (!below_nyquist(c->v_est_cutoff_hz, dt)) return SA_ERR_CFG_V_EST_CUTOFF;
    if (c->f_en_sensor != SA_SENSOR_ABSENT && c->f_en_sensor != SA_SENSOR_PRESENT) return SA_ERR_CFG_F_EN_SENSOR;
    if (c->tare_samples < 1 || c->tare_samples > 1000000) return SA_ERR_CFG_TARE_SAMPLES;
    if (!pos(c->tare_v_max)) return SA_ERR_CFG_TARE_V_MAX;
    if (c->tare_on_activate != 0u &&
        ((c->tare_on_activate & ~(SA_TARE_FEH | SA_TARE_FEN)) != 0u || ((c->tare_on_activate & SA_TARE_FEN) && !fen)))
        return SA_ERR_CFG_TARE_ON_ACTIVATE;
    if (!fin(c->f_eh_bias)) return SA_ERR_CFG_F_EH_BIAS;
    if (!fin(c->f_en_bias)) return SA_ERR_CFG_F_EN_BIAS;
    if (!fin(c->grav_c0)) return SA_ERR_CFG_GRAV_C0;
    if (!fin(c->grav_ccos)) return SA_ERR_CFG_GRAV_CCOS;
    /* law */
    if (c->cmd_kind != SA_CMD_VELOCITY && c->cmd_kind != SA_CMD_POSITION && c->cmd_kind != SA_CMD_FORCE)
        return SA_ERR_CFG_CMD_KIND;
    if (!pos(c->law_state_max)) return SA_ERR_CFG_LAW_STATE_MAX;
    switch (c->law) {
    case SA_LAW_EXTENDER_SOS:
        if (sa_sos_validate(&c->h1) != SA_OK) return SA_ERR_CFG_H1;
        if (c->h2.n_sections != 0) {
            if (sa_sos_validate(&c->h2) != SA_OK) return SA_ERR_CFG_H2;
            if (!fen) return SA_ERR_CFG_H2_WITHOUT_FEN;
        }
        break;
    case SA_LAW_FORCE_AUGMENT:
        if (!fin(c->k_a) || c->k_a < 1.0 || c->k_a > 1000.0) return SA_ERR_CFG_K_A;
        if (!fin(c->k_d) || c->k_d < 0.0) return SA_ERR_CFG_K_D;
        if (!fin(c->k_p) || c->k_p < 0.0) return SA_ERR_CFG_K_P;
        if (!fin(c->f_ff)) return SA_ERR_CFG_F_FF;
        break;
    case SA_LAW_STATESPACE: {
        int32_t i;
        if (sa_ss_validate(&c->ss) != SA_OK) return SA_ERR_CFG_SS;
        if (c->ss.n_inputs != SA_LAW_INPUTS) return SA_ERR_CFG_SS_INPUTS;
        if (!fen) {
            for (i = 0; i < c->ss.n_states; ++i)
                if (c->ss.b[i][SA_U_FEN] != 0.0) return SA_ERR_CFG_SS_FEN_WITHOUT_SENSOR;
            for (i = 0; i < c->ss.n_outputs; ++i)
                if (c->ss.d[i][SA_U_FEN] != 0.0) return SA_ERR_CFG_SS_FEN_WITHOUT_SENSOR;
        }
        break;
    }
    default: return SA_ERR_CFG_LAW;
    }
    /* command */
    if (!fin(c->u_min)) return SA_ERR_CFG_U_MIN;
    if (!fin(c->u_max) || !(c->u_max > c->u_min)) return SA_ERR_CFG_U_MAX;
    if (!pos(c->u_rate_max)) return SA_ERR_CFG_U_RATE_MAX;
    if (!dur(c->sat_time_s, dt, 3600.0)) return SA_ERR_CFG_SAT_TIME;
    /* safe / rest law */
    if (!fin(c->safe_c0) || c->safe_c0 < c->u_min || c->safe_c0 > c->u_max) return SA_ERR_CFG_SAFE_C0;
    if (!fin(c->safe_cy)) return SA_ERR_CFG_SAFE_CY;
    if (!fin(c->safe_cv)) return SA_ERR_CFG_SAFE_CV;
    if (!fin(c->safe_cen) || (!fen && c->safe_cen != 0.0)) return SA_ERR_CFG_SAFE_CEN;
    if (c->cmd_kind == SA_CMD_VELOCITY &&
        (c->safe_c0 != 0.0 || c->safe_cy != 0.0 || c->safe_cv != 0.0 || c->safe_cen != 0.0))
        return SA_ERR_CFG_SAFE_LAW_KIND;
    if (c->cmd_kind == SA_CMD_POSITION &&
        (c->safe_cy != 1.0 || c->safe_c0 != 0.0 || c->safe_cv != 0.0 || c->safe_cen != 0.0))
        return SA_ERR_CFG_SAFE_LAW_KIND;
    if (c->cmd_kind == SA_CMD_FORCE && !(c->safe_cv < 0.0)) return SA_ERR_CFG_SAFE_DAMPING;
    if (!dur(c->safe_ramp_s, dt, 10.0)) return SA_ERR_CFG_SAFE_RAMP;
    if (!dur(c->engage_ramp_s, dt, 10.0)) return SA_ERR_CFG_ENGAGE_RAMP;
    /* human contact */
    if (!pos(c->release_force)) return SA_ERR_CFG_RELEASE_FORCE;
    if (!dur(c->release_time_s, dt, 10.0)) return SA_ERR_CFG_RELEASE_TIME;
    if (!fin(c->engage_force) || !(c->engage_force > c->release_force)) return SA_ERR_CFG_ENGAGE_FORCE;
    if (!dur(c->engage_time_s, dt, 10.0)) return SA_ERR_CFG_ENGAGE_TIME;
    /* limits (before load: load_on_force is checked against f_en_limit) */
    if (!fin(c->f_eh_limit) || !(c->f_eh_limit > c->engage_force)) return SA_ERR_CFG_F_EH_LIMIT;
    if (fen && !pos(c->f_en_limit)) return SA_ERR_CFG_F_EN_LIMIT;
    if (!range_ok(c->y_min, c->y_max)) return SA_ERR_CFG_Y_LIMITS;
    if (!pos(c->v_limit)) return SA_ERR_CFG_V_LIMIT;
    /* load */
    if (c->load_check != 0 && c->load_check != 1) return SA_ERR_CFG_LOAD_CHECK;
    if (c->load_check == 1) {
        if (!fen) return SA_ERR_CFG_LOAD_CHECK;
        if (!pos(c->load_lost_force)) return SA_ERR_CFG_LOAD_LOST_FORCE;
        if (!fin(c->load_on_force) || !(c->load_on_force > c->load_lost_force) || !(c->load_on_force < c->f_en_limit))
            return SA_ERR_CFG_LOAD_ON_FORCE;
        if (!dur(c->load_on_time_s, dt, 10.0)) return SA_ERR_CFG_LOAD_ON_TIME;
        if (!dur(c->load_drop_time_s, dt, 10.0)) return SA_ERR_CFG_LOAD_DROP_TIME;
    }
    /* raw ranges: finite, ordered, and containing the limits */
    if (!range_ok(c->f_eh_raw_min, c->f_eh_raw_max) || c->f_eh_raw_min > -c->f_eh_limit ||
        c->f_eh_raw_max < c->f_eh_limit)
        return SA_ERR_CFG_F_EH_RANGE;
    if (fen && (!range_ok(c->f_en_raw_min, c->f_en_raw_max) || c->f_en_raw_min > -c->f_en_limit ||
                c->f_en_raw_max < c->f_en_limit))
        return SA_ERR_CFG_F_EN_RANGE;
    if (!range_ok(c->y_raw_min, c->y_raw_max) || c->y_raw_min > c->y_min || c->y_raw_max < c->y_max)
        return SA_ERR_CFG_Y_RANGE;
    if (c->v_source == SA_VSRC_MEASURED &&
        (!range_ok(c->v_raw_min, c->v_raw_max) || c->v_raw_min > -c->v_limit || c->v_raw_max < c->v_limit))
        return SA_ERR_CFG_V_RANGE;
    /* spikes */
    if (!pos(c->f_eh_spike)) return SA_ERR_CFG_F_EH_SPIKE;
    if (fen && !pos(c->f_en_spike)) return SA_ERR_CFG_F_EN_SPIKE;
    if (!pos(c->y_spike)) return SA_ERR_CFG_Y_SPIKE;
    if (c->v_source == SA_VSRC_MEASURED && !pos(c->v_spike)) return SA_ERR_CFG_V_SPIKE;
    /* stuck / frozen */
    if (c->stuck_samples < 2 || c->stuck_samples > 1000000) return SA_ERR_CFG_STUCK_SAMPLES;
    if (!pos(c->stuck_v_min)) return SA_ERR_CFG_STUCK_V_MIN;
    observable = (c->v_source == SA_VSRC_MEASURED) || (c->cmd_kind == SA_CMD_VELOCITY);
    if (observable) {
        if (c->enc_frozen_samples < 2 || c->enc_frozen_samples > 1000000) return SA_ERR_CFG_ENC_FROZEN_SAMPLES;
        if (!pos(c->enc_v_min)) return SA_ERR_CFG_ENC_V_MIN;
    } else if (c->enc_frozen_samples != 0) {
        return SA_ERR_CFG_ENC_FROZEN_UNOBSERVABLE;
    }
    return SA_OK;
}
