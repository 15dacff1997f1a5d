"""ctypes mirror of the public structs of strongarm_rt: the layout asserted
against sa_sizeof_*, then a few calls through the shared library.
Usage: python3 test_ctypes.py path/to/libstrongarm_rt.so"""
import ctypes as C
import math
import sys

MAX_SOS, MAX_STATES, MAX_INPUTS, MAX_OUTPUTS = 8, 16, 8, 4


class Sos(C.Structure):
    _fields_ = [("n_sections", C.c_int32), ("reserved_", C.c_int32), ("sos", (C.c_double * 6) * MAX_SOS)]


class SosState(C.Structure):
    _fields_ = [("zi", (C.c_double * 2) * MAX_SOS)]


class Ss(C.Structure):
    _fields_ = [("n_states", C.c_int32), ("n_inputs", C.c_int32), ("n_outputs", C.c_int32),
                ("reserved_", C.c_int32),
                ("a", (C.c_double * MAX_STATES) * MAX_STATES), ("b", (C.c_double * MAX_INPUTS) * MAX_STATES),
                ("c", (C.c_double * MAX_STATES) * MAX_OUTPUTS), ("d", (C.c_double * MAX_INPUTS) * MAX_OUTPUTS)]


class SsState(C.Structure):
    _fields_ = [("x", C.c_double * MAX_STATES)]


class Input(C.Structure):
    _fields_ = [("f_eh", C.c_double), ("f_en", C.c_double), ("y", C.c_double), ("v", C.c_double),
                ("t_ns", C.c_int64), ("counter", C.c_uint32), ("valid", C.c_uint32)]


class Output(C.Structure):
    _fields_ = [(n, C.c_double) for n in ("command", "u_law", "u_rest", "f_eh", "f_en", "y", "v", "v_est", "blend")] + \
               [(n, C.c_uint32) for n in ("faults", "faults_new", "faults_active", "status")] + \
               [("mode", C.c_int32), ("tick", C.c_uint32)]


class BbRecord(C.Structure):
    _fields_ = [("t_ns", C.c_int64), ("tick", C.c_uint32), ("counter", C.c_uint32)] + \
               [(n, C.c_double) for n in ("raw_f_eh", "raw_f_en", "raw_y", "raw_v", "f_eh", "f_en", "y", "v",
                                          "u_law", "command")] + \
               [(n, C.c_uint32) for n in ("faults", "faults_active", "status")] + \
               [("mode", C.c_int32), ("valid", C.c_uint32), ("reserved_", C.c_uint32)]


class Status(C.Structure):
    _fields_ = [(n, C.c_uint32) for n in ("faults_latched", "faults_active", "first_fault", "snapshot_faults",
                                          "tick", "snapshot_tick")] + \
               [("mode", C.c_int32), ("snapshot_count", C.c_int32)] + \
               [(n, C.c_uint32) for n in ("stale_total", "deadline_total", "watchdog_trips", "reserved_")] + \
               [("f_eh_bias", C.c_double), ("f_en_bias", C.c_double)]


CONFIG_DOUBLES = """dt_s deadline_tol_s watchdog_timeout_s f_lp_cutoff_hz v_est_cutoff_hz tare_v_max f_eh_bias f_en_bias
grav_c0 grav_ccos k_a k_d k_p f_ff law_state_max u_min u_max u_rate_max sat_time_s safe_c0 safe_cy safe_cv safe_cen
safe_ramp_s engage_ramp_s release_force release_time_s engage_force engage_time_s load_on_force load_on_time_s
load_lost_force load_drop_time_s f_eh_limit f_en_limit y_min y_max v_limit f_eh_raw_min f_eh_raw_max f_en_raw_min
f_en_raw_max y_raw_min y_raw_max v_raw_min v_raw_max f_eh_spike f_en_spike y_spike v_spike stuck_v_min enc_v_min""".split()
CONFIG_INTS = [("law", C.c_int32), ("cmd_kind", C.c_int32), ("v_source", C.c_int32), ("f_en_sensor", C.c_int32),
               ("f_lp_order", C.c_int32), ("tare_samples", C.c_int32), ("tare_on_activate", C.c_uint32),
               ("load_check", C.c_int32), ("stuck_samples", C.c_int32), ("enc_frozen_samples", C.c_int32),
               ("stale_max", C.c_int32), ("counter_jump_max", C.c_uint32)]


class Config(C.Structure):
    _fields_ = [(n, C.c_double) for n in CONFIG_DOUBLES] + CONFIG_INTS + [("h1", Sos), ("h2", Sos), ("ss", Ss)]


def main(path):
    lib = C.CDLL(path)
    fails = 0
    for name, cls in [("sos", Sos), ("sos_state", SosState), ("ss", Ss), ("ss_state", SsState),
                      ("input", Input), ("output", Output), ("bb_record", BbRecord), ("status", Status),
                      ("config", Config)]:
        f = getattr(lib, "sa_sizeof_" + name)
        f.restype = C.c_size_t
        if f() != C.sizeof(cls):
            print("layout mismatch: %s C %d, ctypes %d" % (name, f(), C.sizeof(cls)))
            fails += 1
    lib.sa_error_message.restype = C.c_char_p
    lib.sa_fault_name.restype = C.c_char_p
    lib.sa_fault_name.argtypes = [C.c_uint32]
    if lib.sa_error_message(102) != (b"config f_lp_cutoff_hz: must be finite (also with the filter off) and, with the "
                                     b"filter on, > 0 and below Nyquist"):
        print("unexpected message of code 102:", lib.sa_error_message(102))
        fails += 1
    if lib.sa_fault_name(1) != b"NONFINITE":
        fails += 1
    # the low-pass designer, through ctypes, equals the documented formula in Python floats
    sos = Sos()
    lib.sa_lowpass_design.argtypes = [C.c_int32, C.c_double, C.c_double, C.POINTER(Sos)]
    if lib.sa_lowpass_design(2, 20.0, 1e-3, C.byref(sos)) != 0:
        fails += 1
    K = math.tan((3.14159265358979323846 * 20.0) * 1e-3)
    K2 = K * K
    n = 1.0 / ((1.0 + 1.41421356237309504880 * K) + K2)
    want = [K2 * n, 2.0 * (K2 * n), K2 * n, 1.0, (2.0 * (K2 - 1.0)) * n, ((1.0 - 1.41421356237309504880 * K) + K2) * n]
    got = list(sos.sos[0])
    if got != want:
        print("lowpass via ctypes differs from the Python mirror:", got, want)
        fails += 1
    if lib.sa_lowpass_design(2, 500.0, 1e-3, C.byref(sos)) != 28:
        fails += 1
    # a filter run through ctypes equals the Python mirror of the documented DF2T order, bit for bit
    st = SosState()
    lib.sa_sos_step.restype = C.c_double
    lib.sa_sos_step.argtypes = [C.POINTER(Sos), C.POINTER(SosState), C.c_double]
    lib.sa_lowpass_design(2, 20.0, 1e-3, C.byref(sos))
    z = [0.0, 0.0]
    q = list(sos.sos[0])
    for k in range(500):
        x = math.sin(0.01 * k) + (1.0 if k % 97 == 0 else 0.0)
        y = q[0] * x + z[0]
        z[0] = (q[1] * x - q[4] * y) + z[1]
        z[1] = q[2] * x - q[5] * y
        if lib.sa_sos_step(C.byref(sos), C.byref(st), x) != y:
            print("sa_sos_step differs from the Python mirror at", k)
            fails += 1
            break
    # a controller in a ctypes buffer: configure refuses sa_config_init's NaNs
    cfg = Config()
    lib.sa_config_init(C.byref(cfg))
    lib.sa_sizeof_controller.restype = C.c_size_t
    ctrl = (C.c_double * (lib.sa_sizeof_controller() // 8 + 1))()
    if lib.sa_configure(ctrl, C.byref(cfg)) == 0:
        fails += 1
    print("ctypes_layout: %s" % ("ok" if fails == 0 else "%d failure(s)" % fails))
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
