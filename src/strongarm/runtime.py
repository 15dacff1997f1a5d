"""ctypes bridge to the C99 runtime (``runtime/``, the ``sa_`` API).

The runtime is compiled into the package's native library by ``pip install``
(``strongarm/_native*.so``, see ``setup.py``); this module mirrors its public
structs, checks every mirror against ``sa_sizeof_*`` when the library is first
used, and wraps the controller lifecycle in :class:`Controller`::

    from strongarm.runtime import Controller, config_defaults
    cfg = config_defaults()          # sa_config_init: device fields NaN (refused until set)
    ...                               # fill cfg (or strongarm.export.design_from_config(...).runtime_config())
    c = Controller(cfg)               # sa_configure (every field validated)
    c.activate(u_initial)             # sa_activate
    out = c.step(f_eh, y, v=v)        # sa_step: out.command is always safe to apply
    c.watchdog(now_ns)                # sa_watchdog_tick (own clock)
    c.reset()                         # sa_reset_faults
    c.blackbox(snapshot=True)         # sa_blackbox_read

Every error code the library returns becomes a :class:`ControllerError` (a
:class:`~strongarm.errors.StrongarmError`, hence a ``ValueError``) whose field
is the parameter the library names (``"config dt_s: ..."`` -> field ``dt_s``)
and which keeps the code and its symbolic name (``SA_ERR_CFG_DT``).

The structs are plain ``ctypes.Structure`` classes with the C field names
(``Config.dt_s``, ``Config.ss.a[i][j]`` ...).  Semantics, the exact
floating-point order and the supervisor are documented in ``runtime/README.md``.
"""

from __future__ import annotations

import ctypes as C
import functools
import math
import numbers
from typing import Iterable

from .errors import NotSupportedError, StrongarmError

__all__ = [
    "ControllerError", "Controller", "Config", "Input", "Output", "Status", "BbRecord", "Sos", "SosState", "Ss",
    "SsState", "library", "check_layout", "config_defaults", "config_to_dict", "config_from_dict",
    "validate_config", "sos_from_rows", "ss_from_matrices", "unset_fields", "error_name", "error_message", "fault_names", "fault_bit", "mode_name", "lowpass_design",
    "FAULTS", "MODES", "CONFIG_DOUBLES", "CONFIG_INTS",
    "MAX_SOS", "MAX_STATES", "MAX_INPUTS", "MAX_OUTPUTS", "LAW_INPUTS", "BLACKBOX_LEN",
    "LAW_EXTENDER_SOS", "LAW_FORCE_AUGMENT", "LAW_STATESPACE", "CMD_VELOCITY", "CMD_POSITION", "CMD_FORCE",
    "VSRC_MEASURED", "VSRC_ESTIMATED", "SENSOR_ABSENT", "SENSOR_PRESENT", "IN_FEN_VALID", "IN_V_VALID",
    "TARE_FEH", "TARE_FEN", "BB_LIVE", "BB_SNAPSHOT",
    "MODE_UNCONFIGURED", "MODE_INACTIVE", "MODE_TARE", "MODE_RELEASED", "MODE_ACTIVE", "MODE_FAULT",
    "ST_CMD_CLAMPED", "ST_RATE_LIMITED", "ST_STALE", "ST_LOADED", "ST_TARE_DONE", "ST_TARE_ABORTED",
    "ST_RAMPING", "ST_HELD",
]

# ------------------------------------------------------------ sa_defs.h constants
MAX_STATES, MAX_INPUTS, MAX_OUTPUTS, MAX_SOS = 16, 8, 4, 8
LAW_INPUTS = 4  # the law's input vector is always [f_eh, f_en, y, v]
BLACKBOX_LEN = 256
ABI_VERSION = 1

LAW_EXTENDER_SOS, LAW_FORCE_AUGMENT, LAW_STATESPACE = 1, 2, 3
CMD_VELOCITY, CMD_POSITION, CMD_FORCE = 1, 2, 3
VSRC_MEASURED, VSRC_ESTIMATED = 1, 2
SENSOR_ABSENT, SENSOR_PRESENT = 0, 1
IN_FEN_VALID, IN_V_VALID = 0x1, 0x2
TARE_FEH, TARE_FEN = 0x1, 0x2
BB_LIVE, BB_SNAPSHOT = 0, 1
MODE_UNCONFIGURED, MODE_INACTIVE, MODE_TARE, MODE_RELEASED, MODE_ACTIVE, MODE_FAULT = 0, 1, 2, 3, 4, 5
MODES = {0: "UNCONFIGURED", 1: "INACTIVE", 2: "TARE", 3: "RELEASED", 4: "ACTIVE", 5: "FAULT"}
ST_CMD_CLAMPED, ST_RATE_LIMITED, ST_STALE, ST_LOADED = 0x01, 0x02, 0x04, 0x08
ST_TARE_DONE, ST_TARE_ABORTED, ST_RAMPING, ST_HELD = 0x10, 0x20, 0x40, 0x80
SA_OK, SA_ERR_NOT_CONFIGURED, SA_ERR_NOT_ACTIVE = 0, 2, 3

# fault bits (sa_defs.h SA_FAULT_LIST); checked against sa_fault_name at load
FAULTS = {
    name: 1 << bit
    for bit, name in enumerate(
        "NONFINITE RANGE SPIKE STUCK_FORCE ENCODER_FROZEN SENSOR_MISSING STALE_SAMPLE SAMPLES_LOST DEADLINE "
        "CLOCK WATCHDOG FORCE_LIMIT POS_LIMIT VEL_LIMIT CMD_SATURATED LAW LOAD_LOST".split()
    )
}


# ------------------------------------------------------------------ struct mirrors
class Sos(C.Structure):
    """``sa_sos_t``: ``n_sections`` second-order sections ``sos[s] = b0 b1 b2 a0 a1 a2`` (a0 = 1)."""

    _fields_ = [("n_sections", C.c_int32), ("reserved_", C.c_int32), ("sos", (C.c_double * 6) * MAX_SOS)]


class SosState(C.Structure):
    """``sa_sos_state_t``: DF2-transposed state ``zi[s] = z0 z1``."""

    _fields_ = [("zi", (C.c_double * 2) * MAX_SOS)]


class Ss(C.Structure):
    """``sa_ss_t``: discrete state space with fixed strides (``a[16][16], b[16][8], c[4][16], d[4][8]``)."""

    _fields_ = [("n_states", C.c_int32), ("n_inputs", C.c_int32), ("n_outputs", C.c_int32),
                ("reserved_", C.c_int32),
                ("a", (C.c_double * MAX_STATES) * MAX_STATES), ("b", (C.c_double * MAX_INPUTS) * MAX_STATES),
                ("c", (C.c_double * MAX_STATES) * MAX_OUTPUTS), ("d", (C.c_double * MAX_INPUTS) * MAX_OUTPUTS)]


class SsState(C.Structure):
    """``sa_ss_state_t``."""

    _fields_ = [("x", C.c_double * MAX_STATES)]


class Input(C.Structure):
    """``sa_input_t``: one tick of raw sensor data."""

    _fields_ = [("f_eh", C.c_double), ("f_en", C.c_double), ("y", C.c_double), ("v", C.c_double),
                ("t_ns", C.c_int64), ("counter", C.c_uint32), ("valid", C.c_uint32)]


_OUTPUT_DOUBLES = ("command", "u_law", "u_rest", "f_eh", "f_en", "y", "v", "v_est", "blend")
_OUTPUT_U32 = ("faults", "faults_new", "faults_active", "status")


class Output(C.Structure):
    """``sa_output_t``: the command and what the step saw (conditioned values, faults, mode)."""

    _fields_ = [(n, C.c_double) for n in _OUTPUT_DOUBLES] + [(n, C.c_uint32) for n in _OUTPUT_U32] + \
               [("mode", C.c_int32), ("tick", C.c_uint32)]

    def as_dict(self) -> dict:
        return {n: getattr(self, n) for n, _ in self._fields_}

    def __repr__(self) -> str:
        return (f"Output(command={self.command!r}, u_law={self.u_law!r}, mode={mode_name(self.mode)}, "
                f"faults={'|'.join(fault_names(self.faults)) or 'NONE'}, tick={self.tick})")


class BbRecord(C.Structure):
    """``sa_bb_record_t``: one black-box sample."""

    _fields_ = [("t_ns", C.c_int64), ("tick", C.c_uint32), ("counter", C.c_uint32)] + \
               [(n, C.c_double) for n in ("raw_f_eh", "raw_f_en", "raw_y", "raw_v", "f_eh", "f_en", "y", "v",
                                          "u_law", "command")] + \
               [(n, C.c_uint32) for n in ("faults", "faults_active", "status")] + \
               [("mode", C.c_int32), ("valid", C.c_uint32), ("reserved_", C.c_uint32)]

    def as_dict(self) -> dict:
        return {n: getattr(self, n) for n, _ in self._fields_ if n != "reserved_"}


class Status(C.Structure):
    """``sa_status_t``."""

    _fields_ = [(n, C.c_uint32) for n in ("faults_latched", "faults_active", "first_fault", "snapshot_faults",
                                          "tick", "snapshot_tick")] + \
               [("mode", C.c_int32), ("snapshot_count", C.c_int32)] + \
               [(n, C.c_uint32) for n in ("stale_total", "deadline_total", "watchdog_trips", "reserved_")] + \
               [("f_eh_bias", C.c_double), ("f_en_bias", C.c_double)]

    def as_dict(self) -> dict:
        return {n: getattr(self, n) for n, _ in self._fields_ if n != "reserved_"}


CONFIG_DOUBLES = tuple("""dt_s deadline_tol_s watchdog_timeout_s f_lp_cutoff_hz v_est_cutoff_hz tare_v_max f_eh_bias
f_en_bias grav_c0 grav_ccos k_a k_d k_p f_ff law_state_max u_min u_max u_rate_max sat_time_s safe_c0 safe_cy safe_cv
safe_cen safe_ramp_s engage_ramp_s release_force release_time_s engage_force engage_time_s load_on_force
load_on_time_s load_lost_force load_drop_time_s f_eh_limit f_en_limit y_min y_max v_limit f_eh_raw_min f_eh_raw_max
f_en_raw_min f_en_raw_max y_raw_min y_raw_max v_raw_min v_raw_max f_eh_spike f_en_spike y_spike v_spike stuck_v_min
enc_v_min""".split())
CONFIG_INTS = (("law", C.c_int32), ("cmd_kind", C.c_int32), ("v_source", C.c_int32), ("f_en_sensor", C.c_int32),
               ("f_lp_order", C.c_int32), ("tare_samples", C.c_int32), ("tare_on_activate", C.c_uint32),
               ("load_check", C.c_int32), ("stuck_samples", C.c_int32), ("enc_frozen_samples", C.c_int32),
               ("stale_max", C.c_int32), ("counter_jump_max", C.c_uint32))


class Config(C.Structure):
    """``sa_config_t`` (see ``runtime/include/strongarm_rt/sa_controller.h`` for every field)."""

    _fields_ = [(n, C.c_double) for n in CONFIG_DOUBLES] + list(CONFIG_INTS) + [("h1", Sos), ("h2", Sos), ("ss", Ss)]


_MIRRORS = (("sos", Sos), ("sos_state", SosState), ("ss", Ss), ("ss_state", SsState), ("input", Input),
            ("output", Output), ("bb_record", BbRecord), ("status", Status), ("config", Config))


# ------------------------------------------------------------------------ library
class ControllerError(StrongarmError):
    """An error code returned by the runtime.

    Attributes
    ----------
    code : int
        The ``sa_error_code`` value.
    error_name : str
        Its symbolic name (``"SA_ERR_CFG_DT"``).
    output : Output or None
        For :meth:`Controller.step` refused while not active: the safe output
        the library wrote anyway (apply ``output.command``).
    """

    def __init__(self, message: str, field: str | None = None, code: int = 0, error_name: str = "",
                 output: "Output | None" = None):
        super().__init__(message, field)
        self.code = code
        self.error_name = error_name
        self.output = output


def _proto(lib, name, restype, argtypes):
    f = getattr(lib, name)
    f.restype = restype
    f.argtypes = argtypes
    return f


@functools.lru_cache(maxsize=1)
def library() -> C.CDLL:
    """The native library with the ``sa_`` prototypes declared and the struct layout checked.

    Raises :class:`~strongarm.errors.NotSupportedError` if the library is not
    built or a mirror does not match the compiled struct.
    """
    from .native import library as native_library

    lib = native_library()
    P, vp = C.POINTER, C.c_void_p
    for name, _ in _MIRRORS:
        _proto(lib, f"sa_sizeof_{name}", C.c_size_t, [])
    _proto(lib, "sa_sizeof_controller", C.c_size_t, [])
    _proto(lib, "sa_abi_version", C.c_int32, [])
    _proto(lib, "sa_error_message", C.c_char_p, [C.c_int])
    _proto(lib, "sa_error_name", C.c_char_p, [C.c_int])
    _proto(lib, "sa_fault_name", C.c_char_p, [C.c_uint32])
    _proto(lib, "sa_fault_description", C.c_char_p, [C.c_uint32])
    _proto(lib, "sa_mode_name", C.c_char_p, [C.c_int32])
    _proto(lib, "sa_config_init", C.c_int, [P(Config)])
    _proto(lib, "sa_config_validate", C.c_int, [P(Config)])
    _proto(lib, "sa_configure", C.c_int, [vp, P(Config)])
    _proto(lib, "sa_activate", C.c_int, [vp, C.c_double])
    _proto(lib, "sa_deactivate", C.c_int, [vp])
    _proto(lib, "sa_step", C.c_int, [vp, P(Input), P(Output)])
    _proto(lib, "sa_watchdog_tick", C.c_int, [vp, C.c_int64, P(C.c_int32), P(C.c_double)])
    _proto(lib, "sa_reset_faults", C.c_int, [vp])
    _proto(lib, "sa_request_tare", C.c_int, [vp, C.c_uint32])
    _proto(lib, "sa_get_status", C.c_int, [vp, P(Status)])
    _proto(lib, "sa_blackbox_read", C.c_int, [vp, C.c_int32, P(BbRecord), C.c_int32, P(C.c_int32)])
    _proto(lib, "sa_blackbox_capacity", C.c_int32, [])
    _proto(lib, "sa_lowpass_design", C.c_int, [C.c_int32, C.c_double, C.c_double, P(Sos)])
    _proto(lib, "sa_sos_validate", C.c_int, [P(Sos)])
    _proto(lib, "sa_sos_step", C.c_double, [P(Sos), P(SosState), C.c_double])
    _proto(lib, "sa_ss_validate", C.c_int, [P(Ss)])
    _proto(lib, "sa_ss_step", None, [P(Ss), P(SsState), P(C.c_double), P(C.c_double)])
    bad = {n: v for n, v in _layout(lib).items() if v[0] != v[1]}
    if bad:
        raise NotSupportedError(
            "the ctypes mirrors do not match the compiled runtime (C, ctypes bytes): "
            + ", ".join(f"{n} {c}/{p}" for n, (c, p) in bad.items()) + "; rebuild with pip install -e .",
            "runtime",
        )
    if lib.sa_abi_version() != ABI_VERSION:
        raise NotSupportedError(f"runtime ABI {lib.sa_abi_version()}, this bridge mirrors ABI {ABI_VERSION}", "runtime")
    if lib.sa_blackbox_capacity() != BLACKBOX_LEN:
        raise NotSupportedError(f"black box of {lib.sa_blackbox_capacity()} records, expected {BLACKBOX_LEN}", "runtime")
    for name, bit in FAULTS.items():
        if lib.sa_fault_name(bit).decode() != name:
            raise NotSupportedError(f"fault bit {bit:#x} is {lib.sa_fault_name(bit).decode()} in C, {name} here", "runtime")
    return lib


def _layout(lib) -> dict:
    return {name: (int(getattr(lib, f"sa_sizeof_{name}")()), C.sizeof(cls)) for name, cls in _MIRRORS}


def check_layout() -> dict:
    """``{struct: (C size, ctypes size)}`` for every public struct (equal when :func:`library` loads)."""
    return _layout(library())


def error_name(code: int) -> str:
    """``sa_error_name``: ``"SA_ERR_CFG_DT"``."""
    return library().sa_error_name(int(code)).decode()


def error_message(code: int) -> str:
    """``sa_error_message``: ``"config dt_s: must be finite, in [1e-5, 1] s"``."""
    return library().sa_error_message(int(code)).decode()


def mode_name(mode: int) -> str:
    return MODES.get(int(mode), "UNKNOWN")


def fault_names(mask: int) -> list[str]:
    """The names of the fault bits set in ``mask``, lowest bit first."""
    return [n for n, b in FAULTS.items() if int(mask) & b]


def fault_bit(name: str) -> int:
    """The bit of a fault name (``"NONFINITE"`` -> 1)."""
    try:
        return FAULTS[name.upper()]
    except KeyError:
        raise StrongarmError(f"unknown fault {name!r}; known: {', '.join(FAULTS)}", "fault") from None


def _raise(code: int, where: str, output: Output | None = None):
    """Map an ``sa_`` return code to :class:`ControllerError` naming the parameter."""
    if code == SA_OK:
        return
    msg = error_message(code)
    name = error_name(code)
    field = where
    head, sep, rest = msg.partition(":")
    if sep and (head.startswith("config ") or head.startswith("activate ") or head.startswith("tare ")):
        field = head.split(" ", 1)[1]
        msg = rest.strip()
    raise ControllerError(f"{msg} ({name})", field, code=code, error_name=name, output=output)


# --------------------------------------------------------------------- configs
def config_defaults() -> Config:
    """A :class:`Config` as ``sa_config_init`` leaves it (device-specific fields NaN)."""
    cfg = Config()
    _raise(library().sa_config_init(C.byref(cfg)), "sa_config_init")
    return cfg


def validate_config(cfg: Config) -> None:
    """``sa_config_validate``: raises :class:`ControllerError` naming the first bad field."""
    _raise(library().sa_config_validate(C.byref(cfg)), "config")


_SCALARS = set(CONFIG_DOUBLES) | {n for n, _ in CONFIG_INTS}


def config_to_dict(cfg: Config) -> dict:
    """Scalar fields by name, and the law blocks as nested lists (only the used entries)."""
    d = {n: getattr(cfg, n) for n in CONFIG_DOUBLES}
    d.update({n: int(getattr(cfg, n)) for n, _ in CONFIG_INTS})
    for blk in ("h1", "h2"):
        s = getattr(cfg, blk)
        d[blk] = [list(s.sos[i]) for i in range(max(0, min(s.n_sections, MAX_SOS)))]
    ss = cfg.ss
    n, m, p = ss.n_states, ss.n_inputs, ss.n_outputs
    d["ss"] = {
        "a": [[ss.a[i][j] for j in range(n)] for i in range(n)],
        "b": [[ss.b[i][j] for j in range(m)] for i in range(n)],
        "c": [[ss.c[i][j] for j in range(n)] for i in range(p)],
        "d": [[ss.d[i][j] for j in range(m)] for i in range(p)],
    }
    return d


def _rows(rows, field: str) -> list[list[float]]:
    """Nested sequences as lists of finite floats, or a :class:`StrongarmError` naming ``field``."""
    try:
        out = [[float(x) for x in r] for r in rows]
    except (TypeError, ValueError, OverflowError):
        raise StrongarmError("must be rows of numbers", field) from None
    if not all(math.isfinite(x) for r in out for x in r):
        raise StrongarmError("must be finite (NaN is never valid)", field)
    return out


def sos_from_rows(rows: Iterable[Iterable[float]], field: str = "sos") -> Sos:
    """An :class:`Sos` from rows ``b0 b1 b2 a0 a1 a2`` (refuses more than 8 sections)."""
    rows = _rows(rows, field)
    if len(rows) > MAX_SOS:
        raise NotSupportedError(f"{len(rows)} sections; the runtime holds at most {MAX_SOS}", field)
    s = Sos()
    s.n_sections = len(rows)
    for i, r in enumerate(rows):
        if len(r) != 6:
            raise StrongarmError(f"section {i} has {len(r)} coefficients, expected 6", field)
        for j, v in enumerate(r):
            s.sos[i][j] = v
    return s


def ss_from_matrices(A, B, Cm, D, field: str = "ss") -> Ss:
    """An :class:`Ss` from nested sequences / arrays (``B`` and ``D`` with 4 columns for a law)."""
    A, B, Cm, D = (_rows(M, f"{field}.{nm}") for M, nm in ((A, "a"), (B, "b"), (Cm, "c"), (D, "d")))
    if not A and not B and not Cm and not D:
        return Ss()  # the unused block of a law that is not state space
    n = len(A)
    m = len(D[0]) if D else 0
    p = len(D)
    if n > MAX_STATES:
        raise NotSupportedError(f"{n} states; the runtime holds at most {MAX_STATES}", field)
    if m > MAX_INPUTS or m < 1:
        raise NotSupportedError(f"{m} inputs; the runtime takes 1..{MAX_INPUTS}", field)
    if p > MAX_OUTPUTS or p < 1:
        raise NotSupportedError(f"{p} outputs; the runtime takes 1..{MAX_OUTPUTS}", field)
    if any(len(r) != n for r in A) or len(B) != n or any(len(r) != m for r in B) or len(Cm) != p \
            or any(len(r) != n for r in Cm) or any(len(r) != m for r in D):
        raise StrongarmError("inconsistent matrix shapes", field)
    ss = Ss()
    ss.n_states, ss.n_inputs, ss.n_outputs = n, m, p
    for i in range(n):
        for j in range(n):
            ss.a[i][j] = A[i][j]
        for j in range(m):
            ss.b[i][j] = B[i][j]
    for i in range(p):
        for j in range(n):
            ss.c[i][j] = Cm[i][j]
        for j in range(m):
            ss.d[i][j] = D[i][j]
    return ss


_INT_RANGE = {n: ((0, 2**32 - 1) if t is C.c_uint32 else (-2**31, 2**31 - 1)) for n, t in CONFIG_INTS}


def _scalar(name: str, v):
    """A scalar config value checked for its C type, or a :class:`StrongarmError` naming the field.

    Doubles: a finite real number (NaN is never a valid setting and no field
    takes infinity as "no limit", see ``sa_controller.h``).  Integers: a whole
    number within the C type's range (ctypes would wrap it silently).
    """
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise StrongarmError(f"must be a number, got {v!r}", name)
    if name in CONFIG_DOUBLES:
        try:
            x = float(v)
        except OverflowError:
            x = math.inf
        if not math.isfinite(x):
            raise StrongarmError(f"must be finite, got {v!r} (NaN is never valid and no field takes infinity "
                                 "as 'no limit', also when the configuration does not use it)", name)
        return x
    if isinstance(v, numbers.Integral):
        iv = int(v)
    else:
        x = float(v)
        if not math.isfinite(x) or not x.is_integer():
            raise StrongarmError(f"must be an integer, got {v!r}", name)
        iv = int(x)
    lo, hi = _INT_RANGE[name]
    if not lo <= iv <= hi:
        raise StrongarmError(f"must be an integer in [{lo}, {hi}] (the C field's range), got {v!r}", name)
    return iv


def config_from_dict(values: dict, base: Config | None = None) -> Config:
    """A copy of ``base`` (default :func:`config_defaults`) with ``values`` set.

    Scalars by field name; ``h1``/``h2`` as lists of section rows; ``ss`` as
    ``{"a", "b", "c", "d"}`` matrices.  An unknown field, a value that is not a
    number, a non-finite double and an integer that is not whole or does not
    fit its C type are refused as :class:`~strongarm.errors.StrongarmError`
    naming the field (the library validates the rest at configure).
    """
    cfg = Config()
    C.memmove(C.byref(cfg), C.byref(base if base is not None else config_defaults()), C.sizeof(Config))
    for k, v in values.items():
        if k in ("h1", "h2"):
            setattr(cfg, k, v if isinstance(v, Sos) else sos_from_rows(v, k))
        elif k == "ss":
            setattr(cfg, k, v if isinstance(v, Ss) else ss_from_matrices(v["a"], v["b"], v["c"], v["d"], k))
        elif k in _SCALARS:
            setattr(cfg, k, _scalar(k, v))
        else:
            raise StrongarmError(f"unknown runtime config field; known: {', '.join(sorted(_SCALARS | {'h1', 'h2', 'ss'}))}", k)
    return cfg


def lowpass_design(order: int, cutoff_hz: float, dt_s: float) -> Sos:
    """``sa_lowpass_design`` (Butterworth, order 1 or 2, prewarped bilinear)."""
    s = Sos()
    _raise(library().sa_lowpass_design(int(order), float(cutoff_hz), float(dt_s), C.byref(s)), "lowpass")
    return s


# ------------------------------------------------------------------ controller
class Controller:
    """One ``sa_controller_t`` in a caller-owned (Python) buffer.

    Parameters
    ----------
    config : Config, optional
        Configured immediately when given (:meth:`configure`).

    The automatic timestamp and sample counter of :meth:`step` follow the
    configured period exactly (``t_ns = t0_ns + k * round(dt * 1e9)``,
    ``counter = k + 1``), so a step without explicit timing is never late,
    stale or lost.  Pass ``t_ns``/``counter`` to inject timing faults.
    """

    T0_NS = 1_000_000_000

    def __init__(self, config: Config | None = None):
        lib = library()
        self._lib = lib
        n = int(lib.sa_sizeof_controller())
        self._buf = (C.c_uint64 * ((n + 7) // 8))()  # 8-byte aligned, zeroed
        self._ptr = C.cast(self._buf, C.c_void_p)
        self._in = Input()
        self._k = 0
        self._period_ns = 0
        self._config: Config | None = None
        if config is not None:
            self.configure(config)

    # lifecycle -----------------------------------------------------------
    def configure(self, config: Config) -> None:
        """``sa_configure``: validates every field (a cold start: faults cleared)."""
        _raise(self._lib.sa_configure(self._ptr, C.byref(config)), "sa_configure")
        cfg = Config()
        C.memmove(C.byref(cfg), C.byref(config), C.sizeof(Config))
        self._config = cfg
        self._period_ns = int(round(cfg.dt_s * 1e9))

    def activate(self, u_initial: float = 0.0) -> None:
        """``sa_activate``: starts in RELEASED (or TARE); the first ticks ramp from ``u_initial``."""
        _raise(self._lib.sa_activate(self._ptr, float(u_initial)), "sa_activate")
        self._k = 0

    def deactivate(self) -> None:
        _raise(self._lib.sa_deactivate(self._ptr), "sa_deactivate")

    def step(self, f_eh: float, y: float, f_en: float | None = None, v: float | None = None,
             t_ns: int | None = None, counter: int | None = None) -> Output:
        """``sa_step`` with one tick of raw data; ``f_en``/``v`` given means flagged valid.

        Returns the :class:`Output` (a new object per call).  While not active
        the library still writes the safe command; it is then raised as
        :class:`ControllerError` with ``.output`` set.
        """
        inp = self._in
        inp.f_eh = f_eh
        inp.y = y
        valid = 0
        if f_en is not None:
            inp.f_en = f_en
            valid |= IN_FEN_VALID
        else:
            inp.f_en = 0.0
        if v is not None:
            inp.v = v
            valid |= IN_V_VALID
        else:
            inp.v = 0.0
        inp.valid = valid
        inp.t_ns = self.T0_NS + self._k * self._period_ns if t_ns is None else int(t_ns)
        inp.counter = (self._k + 1) & 0xFFFFFFFF if counter is None else int(counter) & 0xFFFFFFFF
        return self.step_input(inp)

    def step_input(self, inp: Input) -> Output:
        """``sa_step`` with a filled :class:`Input`."""
        out = Output()
        rc = self._lib.sa_step(self._ptr, C.byref(inp), C.byref(out))
        self._k += 1
        if rc != SA_OK:
            _raise(rc, "sa_step", out)
        return out

    def skip(self, n: int = 1) -> None:
        """Advance the automatic timestamp and counter by ``n`` periods without stepping (a missed step)."""
        self._k += int(n)

    def watchdog(self, now_ns: int) -> float | None:
        """``sa_watchdog_tick``: the command to apply when tripped, else ``None``."""
        tripped = C.c_int32(0)
        cmd = C.c_double(0.0)
        _raise(self._lib.sa_watchdog_tick(self._ptr, int(now_ns), C.byref(tripped), C.byref(cmd)), "sa_watchdog_tick")
        return cmd.value if tripped.value else None

    def reset(self) -> None:
        """``sa_reset_faults`` (``SA_ERR_FAULT_PERSISTS`` while a fault condition is present)."""
        _raise(self._lib.sa_reset_faults(self._ptr), "sa_reset_faults")

    def request_tare(self, mask: int = TARE_FEH) -> None:
        _raise(self._lib.sa_request_tare(self._ptr, int(mask)), "sa_request_tare")

    # inspection ----------------------------------------------------------
    def status(self) -> Status:
        st = Status()
        _raise(self._lib.sa_get_status(self._ptr, C.byref(st)), "sa_get_status")
        return st

    def blackbox(self, snapshot: bool = False, max_records: int | None = None) -> list[BbRecord]:
        """``sa_blackbox_read``: the newest records, oldest first (``snapshot``: frozen at the fault)."""
        n_max = BLACKBOX_LEN if max_records is None else int(max_records)
        if n_max < 0:
            raise StrongarmError(f"must be >= 0, got {max_records}", "max_records")
        buf = (BbRecord * max(n_max, 1))()
        n = C.c_int32(0)
        _raise(self._lib.sa_blackbox_read(self._ptr, BB_SNAPSHOT if snapshot else BB_LIVE, buf, n_max, C.byref(n)),
               "sa_blackbox_read")
        return [buf[i] for i in range(n.value)]

    @property
    def config(self) -> Config | None:
        """A copy of the configuration last accepted by :meth:`configure`."""
        return self._config

    @property
    def mode(self) -> int:
        return self.status().mode

    @property
    def faults(self) -> int:
        return self.status().faults_latched

    @property
    def next_t_ns(self) -> int:
        """The timestamp the next automatic step will carry."""
        return self.T0_NS + self._k * self._period_ns

    def __repr__(self) -> str:
        st = self.status()
        return f"Controller(mode={mode_name(st.mode)}, faults={'|'.join(fault_names(st.faults_latched)) or 'NONE'}, tick={st.tick})"


def unset_fields(cfg: Config) -> list[str]:
    """The double fields of ``cfg`` that are not finite (the ones ``sa_config_init`` leaves NaN and nobody set)."""
    return [n for n in CONFIG_DOUBLES if not math.isfinite(getattr(cfg, n))]
