"""ctypes bridge to the C simulation kernel (``_kernel.c``), the fast path of the engine.

:func:`run_native` takes the same prepared problem as the Python loop in
:mod:`strongarm.sim.engine` and fills the same output array.  A batch runs
through the lane kernel (``_lanes.c``: several samples per pass through the
step loop, each lane the single-run kernel's operations, bit for bit); one
sample, or ``kernel="single"``, through ``_kernel.c``.  Samples of a batch are
split over threads (the GIL is released while C runs).
"""

from __future__ import annotations

import ctypes as C
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..errors import InternalError, ModelError
from ..native import library

__all__ = ["run_native"]

_dp = C.POINTER(C.c_double)
_ip = C.POINTER(C.c_int)


class _Problem(C.Structure):
    _fields_ = [
        ("N", C.c_int), ("n", C.c_int), ("nS", C.c_int), ("nD", C.c_int), ("nK", C.c_int), ("nc", C.c_int),
        ("nm", C.c_int), ("nd", C.c_int), ("nrec", C.c_int),
        ("has_nl", C.c_int), ("has_u", C.c_int), ("cont_ctrl", C.c_int), ("digital", C.c_int), ("comp_delay", C.c_int),
        ("steps", C.c_int), ("ratio", C.c_int), ("record_every", C.c_int), ("Lbuf", C.c_int),
        ("s_Lx", C.c_long), ("s_Ld", C.c_long), ("s_LrK", C.c_long), ("s_Lrnl", C.c_long), ("s_Lru", C.c_long),
        ("s_Ax", C.c_long), ("s_Bd", C.c_long), ("s_BrK", C.c_long), ("s_Brnl", C.c_long), ("s_Bru", C.c_long),
        ("Lx", _dp), ("Ld", _dp), ("LrK", _dp), ("Lrnl", _dp), ("Lru", _dp),
        ("Ax", _dp), ("Bd", _dp), ("BrK", _dp), ("Brnl", _dp), ("Bru", _dp),
        ("cA", _dp), ("cB", _dp), ("cC", _dp), ("cD", _dp),
        ("dA", _dp), ("dB", _dp), ("dC", _dp), ("dD", _dp),
        ("meas_idx", _ip),
        ("R", _dp),
        ("s_delay", C.c_long),
        ("dstart", _ip), ("dw", _dp), ("cidx", _ip),
        ("nl_kind", C.c_int), ("nl_p0", C.c_double), ("nl_p1", C.c_double), ("nl_p2", C.c_double),
        ("iy", C.c_int), ("iv", C.c_int),
        ("lo", C.c_double), ("hi", C.c_double), ("rate", C.c_double), ("limits_active", C.c_int),
        ("rec_idx", _ip), ("rec_cmd", _ip),
        ("x0", _dp), ("xc0", _dp), ("xd0", _dp), ("Sd0", _dp), ("u0", _dp),
        ("out", _dp), ("T_out", C.c_int),
    ]


def _lib():
    lib = library()
    if not getattr(lib, "_sk_ready", False):
        lib.sk_run.argtypes = [C.POINTER(_Problem), C.c_int, C.c_int, C.c_double]
        lib.sk_run.restype = C.c_int
        lib.sk_run_lanes.argtypes = [C.POINTER(_Problem), C.c_int, C.c_int, C.c_double]
        lib.sk_run_lanes.restype = C.c_int
        lib.sk_lanes.restype = C.c_int
        lib.sk_sizeof_problem.restype = C.c_ulong
        if lib.sk_sizeof_problem() != C.sizeof(_Problem):
            raise ModelError("the native simulation kernel does not match its Python mirror (rebuild)", "native")
        lib._sk_ready = True
    return lib


def _arr(a, dtype=np.float64):
    a = np.ascontiguousarray(a, dtype=dtype)
    return a


def run_native(prob: dict, N: int, dt: float, threads: int | None = None, kernel: str = "auto") -> None:
    """Run the kernel on a prepared problem (see engine._prepare); fills prob["out"].

    ``kernel``: ``"auto"`` (the lane kernel for a batch, the single-run kernel for one sample),
    ``"lanes"`` or ``"single"`` (one sample after another: the reference the lanes are tested on)."""
    if kernel not in ("auto", "lanes", "single"):
        raise ValueError(f"internal: unknown kernel {kernel!r}")
    lib = _lib()
    keep = []

    def ptr(name, dtype=np.float64):
        a = prob[name]
        if a is None or (hasattr(a, "size") and a.size == 0):
            a = np.zeros(1, dtype)
        a = _arr(a, dtype)
        prob[name] = a if name == "out" else a
        keep.append(a)
        return a.ctypes.data_as(_ip if dtype == np.int32 else _dp)

    P = _Problem()
    for k in ("N", "n", "nS", "nD", "nK", "nc", "nm", "nd", "nrec", "has_nl", "has_u", "cont_ctrl", "digital",
              "comp_delay", "steps", "ratio", "record_every", "Lbuf", "nl_kind", "iy", "iv", "limits_active", "T_out"):
        v = int(prob[k])
        # the kernel's sizes and divisors are C ints: a value that would wrap is a defect of the
        # caller's checks (a wrapped ratio once made it divide by zero), never passed on
        if not -2**31 <= v < 2**31 or (k in ("ratio", "record_every", "Lbuf") and v < 1):
            raise InternalError(f"the native kernel cannot take {k} = {v}")
        setattr(P, k, v)
    for k in ("s_Lx", "s_Ld", "s_LrK", "s_Lrnl", "s_Lru", "s_Ax", "s_Bd", "s_BrK", "s_Brnl", "s_Bru", "s_delay"):
        setattr(P, k, int(prob[k]))
    for k in ("nl_p0", "nl_p1", "nl_p2", "lo", "hi", "rate"):
        setattr(P, k, float(prob[k]))
    for k in ("Lx", "Ld", "LrK", "Lrnl", "Lru", "Ax", "Bd", "BrK", "Brnl", "Bru", "cA", "cB", "cC", "cD",
              "dA", "dB", "dC", "dD", "R", "dw", "x0", "xc0", "xd0", "Sd0", "u0"):
        setattr(P, k, ptr(k))
    for k in ("meas_idx", "dstart", "cidx", "rec_idx", "rec_cmd"):
        setattr(P, k, ptr(k, np.int32))
    out = prob["out"]
    if not (out.flags.c_contiguous and out.dtype == np.float64):
        raise ModelError("internal: output array layout", "native")
    P.out = out.ctypes.data_as(_dp)
    lanes = kernel == "lanes" or (kernel == "auto" and N >= 2)
    run = lib.sk_run_lanes if lanes else lib.sk_run
    W = int(lib.sk_lanes()) if lanes else 1
    threads = min(threads or os.cpu_count() or 1, -(-N // W))
    if threads <= 1 or N < 2:
        rc = run(C.byref(P), 0, N, dt)
        if rc:
            raise MemoryError("the simulation kernel could not allocate its buffers")
        return
    # whole groups of lanes per thread (a thread's last group may be short)
    bounds = np.minimum(N, W * np.round(np.linspace(0, -(-N // W), threads + 1))).astype(int)
    with ThreadPoolExecutor(max_workers=threads) as ex:
        rcs = list(ex.map(lambda ab: run(C.byref(P), int(ab[0]), int(ab[1]), dt), zip(bounds[:-1], bounds[1:])))
    if any(rcs):
        raise MemoryError("the simulation kernel could not allocate its buffers")
