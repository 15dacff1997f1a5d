/*
 * strongarm_rt - the 1 kHz controller step with its safety supervisor.
 *
 * Lifecycle:  sa_config_init -> (fill) -> sa_configure -> sa_activate ->
 *             sa_step ... (sa_watchdog_tick from a timer/ISR) ... ->
 *             sa_deactivate.   Faults latch; sa_reset_faults clears them
 *             only when no fault condition is present.
 *
 * One step (sa_step), in this order:
 *   1. watchdog acknowledgement, timestamp (deadline, clock), sample counter
 *      (stale, lost samples);
 *   2. raw checks per channel: presence, finite, range, spike;
 *   3. conditioning: f_eh_c = LP((f_eh - f_eh_bias) - (grav_c0 + grav_ccos*cos(y)))
 *                    f_en_c = LP(f_en - f_en_bias)      (0 without a sensor)
 *                    y_c = y;  v_est = LPv((y - y_prev)/dt_s)
 *                    v_c = v (SA_VSRC_MEASURED) or v_est (SA_VSRC_ESTIMATED)
 *      (a value that failed step 2 is replaced by the last good raw value);
 *   4. limits on the conditioned values, stuck/frozen checks;
 *   5. tare accumulation, human release/engage, load tracking;
 *   6. the control law on u = [f_eh_c, f_en_c, y_c, v_c] (not in FAULT mode);
 *   7. mode transitions, command = blend(from, target) -> value clamp ->
 *      rate clamp -> saturation check;  black box record; heartbeat.
 * The supervisor is the same code in every build; nothing disables it.
 * See runtime/README.md for the exact semantics of every fault.
 */
#ifndef STRONGARM_RT_SA_CONTROLLER_H
#define STRONGARM_RT_SA_CONTROLLER_H

#include "sa_defs.h"
#include "sa_filter.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Configuration.  sa_config_init fills generic defaults and sets every
 * device-specific field to NaN, so sa_configure refuses until it is set.
 * Times are in seconds and are converted to whole ticks by rounding UP
 * (n = ceil(t/dt - 1e-9)).
 * FINITENESS: every double field, and every entry of h1, h2 and ss (also the
 * entries beyond n_sections or the used dimensions), must be finite, also in
 * a field the configuration at hand does not use (f_lp_cutoff_hz with
 * f_lp_order 0; load_* with load_check 0; f_en_limit, f_en_raw_*, f_en_spike
 * without an f_en sensor; v_raw_*, v_spike with estimated velocity; enc_v_min
 * when a frozen encoder is unobservable; k_a, k_d, k_p, f_ff with another law):
 * set such a field to any finite value (0 is fine where unused).  NaN is never
 * a valid setting, and no field takes infinity as "no limit": every limit,
 * range and time is a finite number.  The first non-finite field is refused
 * with its own SA_ERR_CFG_* code before any other check. */
typedef struct {
    /* timing */
    double dt_s;               /* sample period (1e-3 at 1 kHz) */
    double deadline_tol_s;     /* DEADLINE when t - t_prev > dt + tol */
    double watchdog_timeout_s; /* WATCHDOG when sa_step does not run for this long */
    /* conditioning */
    double f_lp_cutoff_hz;     /* Butterworth low-pass of f_eh and f_en */
    double v_est_cutoff_hz;    /* first-order low-pass of the position difference */
    double tare_v_max;         /* |v_c| allowed during a tare */
    double f_eh_bias;          /* bias before any tare (raw units) */
    double f_en_bias;
    double grav_c0;            /* handle gravity offset on f_eh: c0 + ccos*cos(y) */
    double grav_ccos;
    /* force augmenting law F_A = (k_a - 1) f_eh - k_d v - k_p y + f_ff */
    double k_a;
    double k_d;
    double k_p;
    double f_ff;               /* constant (gravity) feedforward */
    double law_state_max;      /* |state| of H1/H2/ss above this -> LAW fault */
    /* command */
    double u_min;
    double u_max;
    double u_rate_max;         /* units per second */
    double sat_time_s;         /* clamped (value or rate) this long -> CMD_SATURATED */
    /* safe / rest law  u = c0 + cy*y_latched + cv*v + cen*f_en_rest */
    double safe_c0;
    double safe_cy;
    double safe_cv;            /* explicit damping: never derived from a stiffness */
    double safe_cen;           /* sensed-load compensation (force devices), 0 otherwise */
    double safe_ramp_s;        /* blend time toward the safe/rest law */
    double engage_ramp_s;      /* blend time from the rest law to the control law */
    /* human contact (mode, not fault) */
    double release_force;      /* |f_eh_c| < this for release_time_s -> RELEASED */
    double release_time_s;
    double engage_force;       /* |f_eh_c| >= this for engage_time_s -> ACTIVE */
    double engage_time_s;
    /* load carried (f_en) */
    double load_on_force;      /* |f_en_c| >= this for load_on_time_s -> loaded */
    double load_on_time_s;
    double load_lost_force;    /* loaded and |f_en_c| <= this within load_drop_time_s */
    double load_drop_time_s;   /*   of leaving load_on_force -> LOAD_LOST          */
    /* limits on conditioned values */
    double f_eh_limit;         /* |f_eh_c| */
    double f_en_limit;         /* |f_en_c| */
    double y_min;
    double y_max;
    double v_limit;            /* |v_c| */
    /* raw sensor ranges */
    double f_eh_raw_min, f_eh_raw_max;
    double f_en_raw_min, f_en_raw_max;
    double y_raw_min, y_raw_max;
    double v_raw_min, v_raw_max;
    /* spike thresholds: |raw[k] - raw[k-1]| over consecutive new samples */
    double f_eh_spike;
    double f_en_spike;
    double y_spike;
    double v_spike;
    /* stuck / frozen motion evidence */
    double stuck_v_min;        /* |v_c| >= this counts as moving for the force sensors */
    double enc_v_min;          /* |v measured| (or |velocity command|) for the encoder */
    /* integers */
    int32_t law;               /* enum sa_law_kind */
    int32_t cmd_kind;          /* enum sa_cmd_kind */
    int32_t v_source;          /* enum sa_vsrc */
    int32_t f_en_sensor;       /* enum sa_sensor */
    int32_t f_lp_order;        /* 0 = off, 1, 2 */
    int32_t tare_samples;      /* N averaged by a tare */
    uint32_t tare_on_activate; /* 0 or SA_TARE_* mask: tare first after sa_activate */
    int32_t load_check;        /* 0/1 (1 needs an f_en sensor) */
    int32_t stuck_samples;     /* N identical new samples while moving -> STUCK_FORCE */
    int32_t enc_frozen_samples;/* N identical positions with motion -> ENCODER_FROZEN; 0 only if unobservable */
    int32_t stale_max;         /* consecutive stale/absent ticks tolerated (value held) */
    uint32_t counter_jump_max; /* counter advance above this -> SAMPLES_LOST */
    /* dynamic blocks */
    sa_sos_t h1;               /* extender: u = H1(f_eh_c) + H2(f_en_c) */
    sa_sos_t h2;               /* n_sections = 0: no H2 */
    sa_ss_t ss;                /* SA_LAW_STATESPACE: inputs [f_eh, f_en, y, v], command = y[0] */
} sa_config_t;

/* One tick of sensor data. */
typedef struct {
    double f_eh;       /* raw measured human contact force */
    double f_en;       /* raw environment force (read only with SA_IN_FEN_VALID) */
    double y;          /* position (rad or m) */
    double v;          /* measured velocity (read only with SA_IN_V_VALID) */
    int64_t t_ns;      /* monotonic timestamp of this step */
    uint32_t counter;  /* sensor sample counter (wraps) */
    uint32_t valid;    /* SA_IN_FEN_VALID | SA_IN_V_VALID */
} sa_input_t;

typedef struct {
    double command;    /* the value to send to the actuator */
    double u_law;      /* control-law output (before blending and limits) */
    double u_rest;     /* safe/rest law value this tick */
    double f_eh;       /* conditioned values */
    double f_en;
    double y;
    double v;
    double v_est;      /* velocity estimate from the position */
    double blend;      /* progress 0..1 of the current transition ramp */
    uint32_t faults;        /* latched fault mask */
    uint32_t faults_new;    /* bits newly latched this tick */
    uint32_t faults_active; /* fault conditions present this tick */
    uint32_t status;        /* SA_ST_* */
    int32_t mode;           /* enum sa_mode */
    uint32_t tick;          /* steps since activation */
} sa_output_t;

typedef struct {
    int64_t t_ns;
    uint32_t tick;
    uint32_t counter;
    double raw_f_eh, raw_f_en, raw_y, raw_v;
    double f_eh, f_en, y, v;
    double u_law;
    double command;
    uint32_t faults;
    uint32_t faults_active;
    uint32_t status;
    int32_t mode;
    uint32_t valid;
    uint32_t reserved_;
} sa_bb_record_t;

typedef struct {
    uint32_t faults_latched;
    uint32_t faults_active;   /* conditions present at the last step */
    uint32_t first_fault;     /* bits latched at the step that entered FAULT */
    uint32_t snapshot_faults; /* faults of the frozen black box (0: none taken) */
    uint32_t tick;
    uint32_t snapshot_tick;
    int32_t mode;
    int32_t snapshot_count;   /* records in the snapshot */
    uint32_t stale_total;     /* stale ticks since activation */
    uint32_t deadline_total;  /* deadline misses since activation */
    uint32_t watchdog_trips;  /* watchdog trips since configure */
    uint32_t reserved_;
    double f_eh_bias;
    double f_en_bias;
} sa_status_t;

/* The controller instance.  The caller owns the memory (static, stack or a
 * ctypes buffer of sa_sizeof_controller() bytes, 8-byte aligned).  All fields
 * are private: use the functions.  The fields marked "shared" are the only
 * ones touched by sa_watchdog_tick (see README: concurrency). */
typedef struct {
    uint32_t magic;
    int32_t mode;
    sa_config_t cfg;
    /* derived at configure */
    sa_sos_t lp;            /* force low-pass (0 sections = off) */
    sa_sos_t vlp;           /* velocity-estimator low-pass */
    double gain_fe;         /* k_a - 1 */
    double du_max;          /* u_rate_max * dt */
    int64_t period_ns, deadline_ns, watchdog_ns, safe_ramp_ns;
    int32_t n_release, n_engage, n_load_on, n_load_drop, n_sat, n_safe_ramp, n_engage_ramp, n_tare;
    /* runtime state */
    sa_sos_state_t lp_eh, lp_en, vlp_st, h1_st, h2_st;
    sa_ss_state_t ss_st;
    double last_good[4];    /* last good raw value per channel (f_eh, f_en, y, v) */
    double prev_raw[4];     /* last finite in-range raw value (spike/stuck reference) */
    int32_t have_prev[4];
    int32_t miss_run[4];
    int32_t stuck_run[4];
    int32_t first_step;     /* 1 until the first step after activation (no previous timestamp/counter) */
    int32_t reserved1_;
    int64_t prev_t_ns;
    uint32_t prev_counter;
    int32_t stale_run;
    double y_prev_est;
    int32_t est_init;
    int32_t lp_init;        /* 1: start the force low-passes in steady state */
    int32_t rel_run, eng_run;
    int32_t load_on_run, load_below_run, loaded;
    int32_t sat_run;
    double u_prev;          /* last command output */
    double u_law_last;
    double blend_from;
    int32_t ramp_k, ramp_n;
    double y_latched, fen_latched;
    double y_hold, fen_hold;   /* last good conditioned values */
    double reserved3_;         /* keeps the layout (sa_sizeof_controller) */
    uint32_t faults_latched, faults_active, first_fault;
    uint32_t tick;
    uint32_t tare_mask;
    int32_t tare_n;
    double tare_sum_eh, tare_sum_en;
    double bias_eh, bias_en;
    uint32_t stale_total, deadline_total;
    /* shared: written by sa_step (main context) */
    volatile uint32_t hb_seq;       /* heartbeat, +1 per step */
    volatile uint32_t pub_seq;      /* seqlock of pub (odd while writing) */
    volatile double pub[3];         /* last command, y, f_en */
    volatile uint32_t wd_armed;     /* written by activate/deactivate */
    volatile uint32_t wd_generation;/* +1 per activation: resets the watchdog's view */
    /* shared: written by sa_watchdog_tick only */
    volatile uint32_t wd_trip_count;
    volatile uint32_t wd_cmd_seq;   /* seqlock of wd_cmd */
    volatile double wd_cmd;
    uint32_t wd_seen_generation;
    uint32_t wd_last_seq;
    int32_t wd_tripped;
    int32_t wd_reserved_;
    int64_t wd_progress_ns;
    int64_t wd_trip_ns;
    double wd_from, wd_y, wd_fen;
    double wd_prev_cmd;
    int64_t wd_prev_ns;
    /* read only by sa_step */
    uint32_t wd_trip_seen;
    uint32_t wd_trips_total;
    /* black box */
    int32_t bb_head, bb_count;
    int32_t snap_count;
    uint32_t snap_faults, snap_tick;
    int32_t reserved2_;
    sa_bb_record_t bb[SA_BLACKBOX_LEN];
    sa_bb_record_t snap[SA_BLACKBOX_LEN];
} sa_controller_t;

/* Generic defaults (1 kHz, 2nd-order 20 Hz force low-pass, 0.5 ms deadline
 * tolerance, 10 ms watchdog, ...); device-specific fields are NaN and must be
 * set.  Returns SA_OK or SA_ERR_NULL. */
SA_API int sa_config_init(sa_config_t *cfg);
/* Validates every field (returns the code of the first problem). */
SA_API int sa_config_validate(const sa_config_t *cfg);

/* Validates and copies cfg, initialises everything (a cold start: faults are
 * cleared).  Refused with SA_ERR_ALREADY_ACTIVE while active.  On error the
 * controller is left UNCONFIGURED. */
SA_API int sa_configure(sa_controller_t *c, const sa_config_t *cfg);
/* INACTIVE -> TARE (tare_on_activate) or RELEASED, or FAULT if faults are
 * still latched.  u_initial: the command the actuator holds now; the first
 * ticks ramp from it to the rest law.  The watchdog is armed by the first
 * sa_step that follows (so a slow start-up does not trip it). */
SA_API int sa_activate(sa_controller_t *c, double u_initial);
/* -> INACTIVE, disarms the watchdog; latched faults stay latched. */
SA_API int sa_deactivate(sa_controller_t *c);
/* One control tick.  Always writes out (out->command is always safe to
 * apply).  Returns SA_OK while active (also in FAULT mode; see out->faults),
 * SA_ERR_NOT_ACTIVE / SA_ERR_NOT_CONFIGURED with the safe command otherwise. */
SA_API int sa_step(sa_controller_t *c, const sa_input_t *in, sa_output_t *out);
/* To be called periodically from a separate timer/ISR with its own monotonic
 * clock.  Trips when the heartbeat of sa_step has not advanced for
 * watchdog_timeout_s; while tripped, *cmd is a bounded ramp from the last
 * command to the safe law (c0 + cy*y_last + cen*f_en_last: no fresh velocity,
 * so no damping term) that the caller applies to the actuator.  *tripped is 0
 * or 1; *cmd is written only when tripped.  The next sa_step latches
 * SA_FAULT_WATCHDOG and continues the ramp from the watchdog's command. */
SA_API int sa_watchdog_tick(sa_controller_t *c, int64_t now_ns, int32_t *tripped, double *cmd);
/* Clears latched faults if no fault condition was present at the last step
 * (else SA_ERR_FAULT_PERSISTS).  Filters, law and detectors restart; the mode
 * becomes RELEASED (contact must be re-detected; the command ramps in). */
SA_API int sa_reset_faults(sa_controller_t *c);
/* RELEASED -> TARE: average tare_samples raw samples (device at rest). */
SA_API int sa_request_tare(sa_controller_t *c, uint32_t mask);
SA_API int sa_get_status(const sa_controller_t *c, sa_status_t *st);
/* Copies records oldest first.  which = SA_BB_LIVE or SA_BB_SNAPSHOT. */
SA_API int sa_blackbox_read(const sa_controller_t *c, int32_t which, sa_bb_record_t *out, int32_t max, int32_t *n_out);
SA_API int32_t sa_blackbox_capacity(void);

SA_API size_t sa_sizeof_config(void);
SA_API size_t sa_sizeof_input(void);
SA_API size_t sa_sizeof_output(void);
SA_API size_t sa_sizeof_bb_record(void);
SA_API size_t sa_sizeof_status(void);
SA_API size_t sa_sizeof_controller(void);

#ifdef __cplusplus
}
#endif
#endif
