/*
 * strongarm_rt - common definitions: sizes, error codes, fault codes, modes.
 *
 * Everything public in this library is ctypes-friendly: plain structs of
 * double / int32_t / uint32_t / int64_t and fixed-size arrays; no bitfields,
 * no unions, no function pointers.  Each public struct has a
 * size_t sa_sizeof_<name>(void) function so a mirror can assert the layout.
 */
#ifndef STRONGARM_RT_SA_DEFS_H
#define STRONGARM_RT_SA_DEFS_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#if defined(_WIN32) && defined(SA_BUILD_SHARED)
#define SA_API __declspec(dllexport)
#elif defined(__GNUC__)
#define SA_API __attribute__((visibility("default")))
#else
#define SA_API
#endif

#define SA_VERSION_MAJOR 0
#define SA_VERSION_MINOR 1
#define SA_VERSION_PATCH 0
/* bumped whenever a public struct layout changes */
#define SA_ABI_VERSION 1

/* ---- fixed maximum sizes (no heap anywhere in the core) ---- */
#define SA_MAX_STATES 16   /* state-space block */
#define SA_MAX_INPUTS 8
#define SA_MAX_OUTPUTS 4
#define SA_MAX_SOS 8       /* second-order sections per cascade */
#ifndef SA_BLACKBOX_LEN
#define SA_BLACKBOX_LEN 256 /* samples kept by the black box (0.256 s at 1 kHz) */
#endif

/* the controller's law always sees this input vector: [f_eh, f_en, y, v] */
#define SA_LAW_INPUTS 4
#define SA_U_FEH 0
#define SA_U_FEN 1
#define SA_U_Y 2
#define SA_U_V 3

/* ---- error codes (return values; 0 = success) ----
 * X(name, value, message).  Configuration errors (100..) name the parameter. */
#define SA_ERROR_LIST(X) \
    X(SA_OK, 0, "ok") \
    X(SA_ERR_NULL, 1, "null pointer argument") \
    X(SA_ERR_NOT_CONFIGURED, 2, "controller not configured") \
    X(SA_ERR_NOT_ACTIVE, 3, "controller not active: the safe command was output") \
    X(SA_ERR_ALREADY_ACTIVE, 4, "controller is active: deactivate first") \
    X(SA_ERR_BAD_MODE, 5, "operation not allowed in the current mode") \
    X(SA_ERR_FAULT_PERSISTS, 6, "a fault condition is still present: reset refused") \
    X(SA_ERR_BAD_ARG, 7, "invalid argument") \
    X(SA_ERR_SOS_SECTIONS, 20, "SOS: number of sections outside 1..SA_MAX_SOS") \
    X(SA_ERR_SOS_NONFINITE, 21, "SOS: non-finite coefficient") \
    X(SA_ERR_SOS_A0, 22, "SOS: a0 of every section must be exactly 1") \
    X(SA_ERR_SOS_UNSTABLE, 23, "SOS: a section has a pole outside the unit circle") \
    X(SA_ERR_SS_DIMS, 24, "state space: dimension outside its range (states 0..16, inputs 1..8, outputs 1..4)") \
    X(SA_ERR_SS_NONFINITE, 25, "state space: non-finite matrix entry") \
    X(SA_ERR_LP_ORDER, 26, "low-pass design: order must be 1 or 2") \
    X(SA_ERR_LP_DT, 27, "low-pass design: sample time must be finite and > 0") \
    X(SA_ERR_LP_CUTOFF, 28, "low-pass design: cutoff must be finite, > 0 and below Nyquist (0.5/dt)") \
    X(SA_ERR_CFG_DT, 100, "config dt_s: must be finite, in [1e-5, 1] s") \
    X(SA_ERR_CFG_F_LP_ORDER, 101, "config f_lp_order: must be 0 (off), 1 or 2") \
    X(SA_ERR_CFG_F_LP_CUTOFF, 102, "config f_lp_cutoff_hz: must be finite (also with the filter off) and, with the filter on, > 0 and below Nyquist") \
    X(SA_ERR_CFG_V_SOURCE, 103, "config v_source: must be SA_VSRC_MEASURED or SA_VSRC_ESTIMATED") \
    X(SA_ERR_CFG_V_EST_CUTOFF, 104, "config v_est_cutoff_hz: must be finite, > 0 and below Nyquist") \
    X(SA_ERR_CFG_F_EN_SENSOR, 105, "config f_en_sensor: must be SA_SENSOR_ABSENT or SA_SENSOR_PRESENT") \
    X(SA_ERR_CFG_TARE_SAMPLES, 106, "config tare_samples: must be in [1, 1000000]") \
    X(SA_ERR_CFG_TARE_V_MAX, 107, "config tare_v_max: must be finite and > 0") \
    X(SA_ERR_CFG_TARE_ON_ACTIVATE, 108, "config tare_on_activate: must be 0 or a tare mask (SA_TARE_FEH|SA_TARE_FEN) valid for the sensors") \
    X(SA_ERR_CFG_F_EH_BIAS, 109, "config f_eh_bias: must be finite") \
    X(SA_ERR_CFG_F_EN_BIAS, 110, "config f_en_bias: must be finite") \
    X(SA_ERR_CFG_GRAV_C0, 111, "config grav_c0: must be finite") \
    X(SA_ERR_CFG_GRAV_CCOS, 112, "config grav_ccos: must be finite") \
    X(SA_ERR_CFG_LAW, 120, "config law: unknown control law") \
    X(SA_ERR_CFG_CMD_KIND, 121, "config cmd_kind: must be SA_CMD_VELOCITY, SA_CMD_POSITION or SA_CMD_FORCE") \
    X(SA_ERR_CFG_H1, 122, "config h1: invalid SOS cascade (see sa_sos_validate; every entry finite, also unused ones)") \
    X(SA_ERR_CFG_H2, 123, "config h2: invalid SOS cascade (0 sections = no H2; every entry finite, also unused ones)") \
    X(SA_ERR_CFG_H2_WITHOUT_FEN, 124, "config h2: H2 needs f_en but f_en_sensor is absent") \
    X(SA_ERR_CFG_K_A, 125, "config k_a: must be finite (also with another law), in [1, 1000] for the force augmenting law") \
    X(SA_ERR_CFG_K_D, 126, "config k_d: must be finite (also with another law), >= 0 for the force augmenting law") \
    X(SA_ERR_CFG_K_P, 127, "config k_p: must be finite (also with another law), >= 0 for the force augmenting law") \
    X(SA_ERR_CFG_F_FF, 128, "config f_ff: must be finite (also with another law)") \
    X(SA_ERR_CFG_SS, 129, "config ss: invalid state-space block (see sa_ss_validate; every entry finite, also unused ones and with another law)") \
    X(SA_ERR_CFG_SS_INPUTS, 130, "config ss: n_inputs must be SA_LAW_INPUTS (4: f_eh, f_en, y, v)") \
    X(SA_ERR_CFG_SS_FEN_WITHOUT_SENSOR, 131, "config ss: B or D use f_en (column 1) but f_en_sensor is absent") \
    X(SA_ERR_CFG_LAW_STATE_MAX, 132, "config law_state_max: must be finite and > 0") \
    X(SA_ERR_CFG_U_MIN, 140, "config u_min: must be finite") \
    X(SA_ERR_CFG_U_MAX, 141, "config u_max: must be finite and > u_min") \
    X(SA_ERR_CFG_U_RATE_MAX, 142, "config u_rate_max: must be finite and > 0") \
    X(SA_ERR_CFG_SAT_TIME, 143, "config sat_time_s: must be finite, >= dt and <= 3600 s") \
    X(SA_ERR_CFG_SAFE_C0, 150, "config safe_c0: must be finite and within [u_min, u_max]") \
    X(SA_ERR_CFG_SAFE_CY, 151, "config safe_cy: must be finite") \
    X(SA_ERR_CFG_SAFE_CV, 152, "config safe_cv: must be finite") \
    X(SA_ERR_CFG_SAFE_CEN, 153, "config safe_cen: must be finite (and 0 without an f_en sensor)") \
    X(SA_ERR_CFG_SAFE_LAW_KIND, 154, "config safe law: velocity command needs c0=cy=cv=cen=0; position command needs cy=1, c0=cv=cen=0") \
    X(SA_ERR_CFG_SAFE_DAMPING, 155, "config safe_cv: a force command needs explicit damping, safe_cv < 0") \
    X(SA_ERR_CFG_SAFE_RAMP, 156, "config safe_ramp_s: must be finite, >= dt and <= 10 s") \
    X(SA_ERR_CFG_ENGAGE_RAMP, 157, "config engage_ramp_s: must be finite, >= dt and <= 10 s") \
    X(SA_ERR_CFG_RELEASE_FORCE, 160, "config release_force: must be finite and > 0") \
    X(SA_ERR_CFG_RELEASE_TIME, 161, "config release_time_s: must be finite, >= dt and <= 10 s") \
    X(SA_ERR_CFG_ENGAGE_FORCE, 162, "config engage_force: must be finite and > release_force (hysteresis)") \
    X(SA_ERR_CFG_ENGAGE_TIME, 163, "config engage_time_s: must be finite, >= dt and <= 10 s") \
    X(SA_ERR_CFG_LOAD_CHECK, 170, "config load_check: must be 0 or 1, and 1 needs an f_en sensor") \
    X(SA_ERR_CFG_LOAD_ON_FORCE, 171, "config load_on_force: must be finite (also with load_check 0), > load_lost_force and < f_en_limit") \
    X(SA_ERR_CFG_LOAD_ON_TIME, 172, "config load_on_time_s: must be finite (also with load_check 0), >= dt and <= 10 s") \
    X(SA_ERR_CFG_LOAD_LOST_FORCE, 173, "config load_lost_force: must be finite (also with load_check 0) and > 0") \
    X(SA_ERR_CFG_LOAD_DROP_TIME, 174, "config load_drop_time_s: must be finite (also with load_check 0), >= dt and <= 10 s") \
    X(SA_ERR_CFG_F_EH_LIMIT, 180, "config f_eh_limit: must be finite and > engage_force") \
    X(SA_ERR_CFG_F_EN_LIMIT, 181, "config f_en_limit: must be finite (also without an f_en sensor) and > 0") \
    X(SA_ERR_CFG_Y_LIMITS, 182, "config y_min/y_max: must be finite with y_min < y_max") \
    X(SA_ERR_CFG_V_LIMIT, 183, "config v_limit: must be finite and > 0") \
    X(SA_ERR_CFG_F_EH_RANGE, 184, "config f_eh_raw_min/max: must be finite, ordered, and contain +-f_eh_limit") \
    X(SA_ERR_CFG_F_EN_RANGE, 185, "config f_en_raw_min/max: must be finite (also without an f_en sensor), ordered, and contain +-f_en_limit") \
    X(SA_ERR_CFG_Y_RANGE, 186, "config y_raw_min/max: must be finite, ordered, and contain [y_min, y_max]") \
    X(SA_ERR_CFG_V_RANGE, 187, "config v_raw_min/max: must be finite (also with estimated velocity), ordered, and contain +-v_limit") \
    X(SA_ERR_CFG_F_EH_SPIKE, 188, "config f_eh_spike: must be finite and > 0") \
    X(SA_ERR_CFG_F_EN_SPIKE, 189, "config f_en_spike: must be finite (also without an f_en sensor) and > 0") \
    X(SA_ERR_CFG_Y_SPIKE, 190, "config y_spike: must be finite and > 0") \
    X(SA_ERR_CFG_V_SPIKE, 191, "config v_spike: must be finite (also with estimated velocity) and > 0") \
    X(SA_ERR_CFG_STUCK_SAMPLES, 192, "config stuck_samples: must be in [2, 1000000]") \
    X(SA_ERR_CFG_STUCK_V_MIN, 193, "config stuck_v_min: must be finite and > 0") \
    X(SA_ERR_CFG_ENC_FROZEN_SAMPLES, 194, "config enc_frozen_samples: must be in [2, 1000000] when observable") \
    X(SA_ERR_CFG_ENC_V_MIN, 195, "config enc_v_min: must be finite (also when unobservable) and > 0") \
    X(SA_ERR_CFG_ENC_FROZEN_UNOBSERVABLE, 196, "config enc_frozen_samples: a frozen encoder is unobservable (estimated velocity and no velocity command): set 0") \
    X(SA_ERR_CFG_DEADLINE_TOL, 200, "config deadline_tol_s: must be finite, > 0 and < watchdog_timeout_s - dt") \
    X(SA_ERR_CFG_STALE_MAX, 201, "config stale_max: must be in [0, 1000]") \
    X(SA_ERR_CFG_COUNTER_JUMP_MAX, 202, "config counter_jump_max: must be in [1, 1000000]") \
    X(SA_ERR_CFG_WATCHDOG_TIMEOUT, 203, "config watchdog_timeout_s: must be finite, >= 2 dt and <= 10 s") \
    X(SA_ERR_CFG_U_INITIAL, 210, "activate u_initial: must be finite and within [u_min, u_max]") \
    X(SA_ERR_CFG_TARE_MASK, 211, "tare mask: must be non-zero, only SA_TARE_FEH|SA_TARE_FEN, FEN only with an f_en sensor")

#define SA_X_ENUM(name, value, msg) name = value,
enum sa_error_code { SA_ERROR_LIST(SA_X_ENUM) SA_ERR_LAST_PLUS_ONE_ };
#undef SA_X_ENUM

/* ---- fault bits (uint32_t mask); they latch until sa_reset_faults() ---- */
#define SA_FAULT_LIST(X) \
    X(SA_FAULT_NONFINITE, 0, "NONFINITE", "a sensor value is NaN or infinite") \
    X(SA_FAULT_RANGE, 1, "RANGE", "a raw sensor value is outside its physical range") \
    X(SA_FAULT_SPIKE, 2, "SPIKE", "a raw sensor value jumped more than its spike threshold between consecutive samples") \
    X(SA_FAULT_STUCK_FORCE, 3, "STUCK_FORCE", "a force sensor repeated the identical value for stuck_samples new samples while moving") \
    X(SA_FAULT_ENCODER_FROZEN, 4, "ENCODER_FROZEN", "the position repeated the identical value for enc_frozen_samples new samples while motion was measured or commanded") \
    X(SA_FAULT_SENSOR_MISSING, 5, "SENSOR_MISSING", "a configured sensor (f_en, measured v) was flagged absent for more than stale_max ticks") \
    X(SA_FAULT_STALE_SAMPLE, 6, "STALE_SAMPLE", "the sample counter did not advance for more than stale_max ticks") \
    X(SA_FAULT_SAMPLES_LOST, 7, "SAMPLES_LOST", "the sample counter jumped by more than counter_jump_max") \
    X(SA_FAULT_DEADLINE, 8, "DEADLINE", "the time since the previous step exceeded dt + deadline_tol_s") \
    X(SA_FAULT_CLOCK, 9, "CLOCK", "the timestamp did not increase") \
    X(SA_FAULT_WATCHDOG, 10, "WATCHDOG", "sa_step did not run within watchdog_timeout_s") \
    X(SA_FAULT_FORCE_LIMIT, 11, "FORCE_LIMIT", "a conditioned force exceeded its limit") \
    X(SA_FAULT_POS_LIMIT, 12, "POS_LIMIT", "the position left [y_min, y_max]") \
    X(SA_FAULT_VEL_LIMIT, 13, "VEL_LIMIT", "the velocity exceeded v_limit") \
    X(SA_FAULT_CMD_SATURATED, 14, "CMD_SATURATED", "the command was value- or rate-limited for sat_time_s consecutively") \
    X(SA_FAULT_LAW, 15, "LAW", "the control law output or a state was non-finite or beyond law_state_max") \
    X(SA_FAULT_LOAD_LOST, 16, "LOAD_LOST", "the environment force dropped from carrying load to ~0 within load_drop_time_s")

/* SA_FAULT_ALL_: every bit of the list (0x1FFFF); SA_FAULT_COUNT: its length (17) */
#define SA_X_FAULT(name, bit, short_name, desc) name = (1u << (bit)),
#define SA_X_FAULT_OR(name, bit, short_name, desc) | name
#define SA_X_FAULT_ONE(name, bit, short_name, desc) + 1
enum sa_fault_bit { SA_FAULT_NONE = 0, SA_FAULT_LIST(SA_X_FAULT) SA_FAULT_ALL_ = 0u SA_FAULT_LIST(SA_X_FAULT_OR) };
enum { SA_FAULT_COUNT = 0 SA_FAULT_LIST(SA_X_FAULT_ONE) };
#undef SA_X_FAULT
#undef SA_X_FAULT_OR
#undef SA_X_FAULT_ONE

/* ---- modes ---- */
enum sa_mode {
    SA_MODE_UNCONFIGURED = 0, /* never configured (or configure failed) */
    SA_MODE_INACTIVE = 1,     /* configured, not stepping: step outputs the safe command */
    SA_MODE_TARE = 2,         /* averaging force bias, device held at rest by the rest law */
    SA_MODE_RELEASED = 3,     /* nobody in contact: rest law (device still) */
    SA_MODE_ACTIVE = 4,       /* control law drives the device */
    SA_MODE_FAULT = 5         /* fault latched: ramp to the safe law, wait for reset */
};

/* ---- status bits of one step (not latched) ---- */
#define SA_ST_CMD_CLAMPED 0x01u   /* value limit active this tick */
#define SA_ST_RATE_LIMITED 0x02u  /* rate limit active this tick */
#define SA_ST_STALE 0x04u         /* sample counter did not advance: sample held */
#define SA_ST_LOADED 0x08u        /* load-carrying state (f_en) */
#define SA_ST_TARE_DONE 0x10u     /* a tare completed this tick */
#define SA_ST_TARE_ABORTED 0x20u  /* the tare average restarted this tick (device moved) */
#define SA_ST_RAMPING 0x40u       /* a mode transition ramp is in progress */
#define SA_ST_HELD 0x80u          /* a channel value was invalid/absent and the last good one used */

/* ---- enumerations of configuration fields ---- */
enum sa_law_kind { SA_LAW_EXTENDER_SOS = 1, SA_LAW_FORCE_AUGMENT = 2, SA_LAW_STATESPACE = 3 };
enum sa_cmd_kind { SA_CMD_VELOCITY = 1, SA_CMD_POSITION = 2, SA_CMD_FORCE = 3 };
enum sa_vsrc { SA_VSRC_MEASURED = 1, SA_VSRC_ESTIMATED = 2 };
enum sa_sensor { SA_SENSOR_ABSENT = 0, SA_SENSOR_PRESENT = 1 };

/* input validity flags (sa_input_t.valid) */
#define SA_IN_FEN_VALID 0x1u
#define SA_IN_V_VALID 0x2u

/* tare channel mask */
#define SA_TARE_FEH 0x1u
#define SA_TARE_FEN 0x2u

/* black-box selector */
#define SA_BB_LIVE 0
#define SA_BB_SNAPSHOT 1

/* Message of an error code (never NULL; "unknown error code" if unknown). */
SA_API const char *sa_error_message(int code);
/* Symbolic name of an error code, e.g. "SA_ERR_CFG_DT" (never NULL). */
SA_API const char *sa_error_name(int code);
/* Short name of ONE fault bit ("NONFINITE"...); "NONE" for 0, "MULTIPLE" if
 * more than one bit is set, "UNKNOWN" for a bit that is not a fault. */
SA_API const char *sa_fault_name(uint32_t fault);
/* One-sentence description of one fault bit (same conventions). */
SA_API const char *sa_fault_description(uint32_t fault);
/* Writes "NAME|NAME|..." (or "NONE") into buf, always NUL-terminated when
 * size > 0; returns the length that the full text needs (like snprintf). */
SA_API size_t sa_fault_format(uint32_t faults, char *buf, size_t size);
/* Name of a mode ("ACTIVE"...), "UNKNOWN" otherwise. */
SA_API const char *sa_mode_name(int32_t mode);
SA_API int32_t sa_abi_version(void);

#ifdef __cplusplus
}
#endif
#endif
