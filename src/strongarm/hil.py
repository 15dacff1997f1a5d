"""The runtime's programs from Python: build, ctest, the fault table, the UDP HIL harness.

The C runtime in ``runtime/`` has a CMake build with a ``ctest`` suite, a
fault-injection table program (``sa_fault_table``) and a two-process
hardware-in-the-loop harness (``sa_hil``: a plant process and a controller
process exchanging samples over UDP on 127.0.0.1 at 1 kHz).  This module
builds and runs them so that the Python tests (``python3 -m pytest``) run them
too, parses the harness's timing statistics and reads its per-tick log.

Replay of a HIL log: the log's columns are
``t_s,tick,f_eh,f_en,y,v,command,faults,mode,counter,u_law,status`` (the
controller's conditioned values; ``t_s`` is the controller's wall clock).
:func:`to_replay_csv` writes a CSV with a ``t`` column on the plant's sample
grid (``counter * dt``, strictly increasing) and ``f_eh`` (plus ``f_en, y, v,
command``) that ``strongarm simulate --replay FILE`` reads.

Everything here needs the repository's ``runtime/`` folder (an editable
install) and, for the build, ``cmake`` and a C compiler.
"""

from __future__ import annotations

import atexit
import csv
import functools
import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError, NotSupportedError

__all__ = ["runtime_source_dir", "build_runtime", "run_ctest", "fault_table", "compile_fault_table", "HilRun",
           "run_hil", "parse_hil_stats", "read_hil_csv", "to_replay_csv", "HIL_COLUMNS", "C_FLAGS"]

HIL_COLUMNS = ("t_s", "tick", "f_eh", "f_en", "y", "v", "command", "faults", "mode", "counter", "u_law", "status")
# the flags of the runtime's own build (CMakeLists.txt): no FMA, so the documented order is the executed one
C_FLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wshadow",
           "-Wstrict-prototypes", "-Wmissing-prototypes")


def runtime_source_dir() -> Path:
    """The repository's ``runtime/`` folder (next to ``src/``)."""
    here = Path(__file__).resolve()
    for up in here.parents:
        cand = up / "runtime"
        if (cand / "CMakeLists.txt").is_file() and (cand / "include" / "strongarm_rt").is_dir():
            return cand
    raise NotSupportedError("the runtime sources (runtime/) are not next to this installation "
                            "(use an editable install of the repository)", "runtime")


def _need(tool: str) -> str:
    p = shutil.which(tool)
    if p is None:
        raise NotSupportedError(f"{tool} is not installed", tool)
    return p


def _tmpdir(prefix: str) -> Path:
    d = Path(tempfile.mkdtemp(prefix=prefix))
    atexit.register(shutil.rmtree, d, True)
    return d


def _run(cmd, timeout: float, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=timeout, cwd=cwd)


@functools.lru_cache(maxsize=None)
def _cached_build() -> Path:
    return build_runtime(_tmpdir("strongarm-rt-build-"))


def build_runtime(build_dir: Path | None = None, jobs: int = 2, timeout: float = 300.0) -> Path:
    """``cmake -S runtime -B build_dir && cmake --build build_dir``; returns the build folder.

    Without ``build_dir`` the build goes to a temporary folder, once per
    process (later calls return it).
    """
    if build_dir is None:
        return _cached_build()
    cmake = _need("cmake")
    src = runtime_source_dir()
    build_dir = Path(build_dir)
    r = _run([cmake, "-S", src, "-B", build_dir, "-DCMAKE_BUILD_TYPE=Release"], timeout)
    if r.returncode != 0:
        raise NotSupportedError(f"cmake configure failed:\n{r.stdout}{r.stderr}", "cmake")
    r = _run([cmake, "--build", build_dir, "-j", str(jobs)], timeout)
    if r.returncode != 0:
        raise NotSupportedError(f"cmake build failed:\n{r.stdout}{r.stderr}", "cmake")
    return build_dir


def run_ctest(build_dir: Path, jobs: int = 2, timeout: float = 300.0) -> subprocess.CompletedProcess:
    """``ctest --test-dir build_dir --output-on-failure``; the completed process (check ``returncode``)."""
    ctest = _need("ctest")
    return _run([ctest, "--test-dir", build_dir, "-j", str(jobs), "--output-on-failure"], timeout)


@functools.lru_cache(maxsize=None)
def compile_fault_table() -> Path:
    """``sa_fault_table`` compiled directly from the runtime's core, plant and tool sources
    (the runtime's warning and floating-point flags; the README states its output is the same at
    -O0, -O2 and under sanitizers).  Cached per process."""
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise NotSupportedError("no C compiler (cc) to build the fault table", "cc")
    src = runtime_source_dir()
    out = _tmpdir("strongarm-fault-table-") / "sa_fault_table"
    sources = sorted((src / "src").glob("*.c")) + sorted((src / "plant").glob("*.c")) + [src / "tools" / "sa_fault_table.c"]
    cmd = [cc, *C_FLAGS, "-I", src / "include", "-I", src / "src", "-I", src / "plant", *sources, "-o", out, "-lm"]
    r = _run(cmd, 300.0)
    if r.returncode != 0:
        raise NotSupportedError(f"building sa_fault_table failed:\n{r.stderr}", "cc")
    return out


def fault_table(binary: Path | None = None) -> str:
    """The Markdown fault-injection table printed by ``sa_fault_table`` (deterministic).

    The text is returned even when a row fails (the program then exits 1 and
    the rows say FAIL); a crash or no output is an error.
    """
    exe = Path(binary) if binary is not None else compile_fault_table()
    r = _run([exe], 120.0)
    if r.returncode not in (0, 1) or "| # |" not in r.stdout:
        raise NotSupportedError(f"sa_fault_table failed ({r.returncode}): {r.stderr}", "sa_fault_table")
    return r.stdout


# ------------------------------------------------------------------- HIL
@dataclass
class HilRun:
    """One run of ``sa_hil``.

    Attributes
    ----------
    returncode : int
    stdout, stderr : str
    stats : dict
        :func:`parse_hil_stats` of the output.
    csv_path : Path or None
    """

    returncode: int
    stdout: str
    stderr: str
    stats: dict = field(default_factory=dict)
    csv_path: Path | None = None


def run_hil(duration: float = 2.0, csv_path: Path | None = None, binary: Path | None = None,
            deadline_tol: float = 0.02, watchdog: float = 0.1, check: str = "plumbing",
            realtime: bool = False, timeout: float = 120.0) -> HilRun:
    """Run the UDP HIL harness (the FAD test plant and the demo controller, two processes).

    Parameters
    ----------
    duration : float
        Seconds of the plant loop at 1 kHz.
    csv_path : Path, optional
        Per-tick log of the controller.
    binary : Path, optional
        An ``sa_hil`` program (default: the one of :func:`build_runtime`).
    deadline_tol, watchdog : float
        The controller's deadline tolerance and watchdog timeout (s); lenient
        by default (a shared CI host, see ``runtime/README.md``).
    check : str
        ``"plumbing"`` (the exchange works; only timing faults allowed),
        ``"clean"`` (no fault at all) or ``"none"``.
    realtime : bool
        Ask for ``SCHED_FIFO`` + ``mlockall`` (best effort).
    """
    if not (0 < duration <= 3600):
        raise InputError(f"must be in (0, 3600] s, got {duration}", "duration")
    exe = Path(binary) if binary is not None else build_runtime() / "sa_hil"
    if not exe.is_file():
        raise NotSupportedError(f"no sa_hil program at {exe} (built with SA_BUILD_POSIX=ON)", "sa_hil")
    cmd = [exe, "--duration", repr(float(duration)), "--deadline-tol", repr(float(deadline_tol)),
           "--watchdog", repr(float(watchdog))]
    if csv_path is not None:
        cmd += ["--csv", Path(csv_path)]
    if realtime:
        cmd.append("--rt")
    if check == "plumbing":
        cmd.append("--expect-plumbing")
    elif check == "clean":
        cmd.append("--expect-clean")
    elif check != "none":
        raise InputError(f"unknown check {check!r} (plumbing, clean or none)", "check")
    r = _run(cmd, timeout)
    return HilRun(r.returncode, r.stdout, r.stderr, parse_hil_stats(r.stdout),
                  Path(csv_path) if csv_path is not None else None)


_LOOP = re.compile(
    r"^(?P<name>plant loop|controller step interval)[^:]*: (?P<n>\d+) periods, (?P<within>[\d.]+) % within 100 us of "
    r"(?P<nominal>[\d.]+) ms; \|dev\| p50 (?P<p50>[\d.]+) us, p99 (?P<p99>[\d.]+) us, p99.9 (?P<p999>[\d.]+) us, "
    r"max (?P<max>[\d.]+) us; missed (?P<missed>\d+)", re.M)
_COUNTS = re.compile(r"samples sent (\d+), commands received (\d+), late commands (\d+), watchdog commands (\d+), "
                     r"steps (\d+)")
_STEP = re.compile(r"sa_step in the loop: p50 ([\d.]+) ns, p99.9 ([\d.]+) ns, max ([\d.]+) ns; sample sent -> its "
                   r"command used by the plant: p50 ([\d.]+) us, p99.9 ([\d.]+) us")
_CTRL = re.compile(r"controller: reached ACTIVE (yes|no), final mode (\w+), faults latched ([\w|]+); realtime plant "
                   r"(yes|no), controller (yes|no)")


def parse_hil_stats(text: str) -> dict:
    """The figures ``sa_hil`` prints, as numbers.

    Every quantile is the harness's one definition (``sa_quantile_rank`` in
    ``runtime/posix/sa_posix.h``): the nearest-rank quantile, the k-th smallest
    of n values with ``k = max(1, ceil(q n))``.  The loop deviations
    (``p50_us, p99_us, p999_us``) come from a 1 us histogram: the quantile
    rounded up to the 1 us grid and never above the exact maximum ``max_us``
    (printed to 0.001 us), so ``p50_us <= p99_us <= p999_us <= max_us`` holds
    for every run, loaded host or not; the step cost and round trip quantiles
    are exact order statistics of the same definition.

    Keys: ``plant`` and ``controller`` (each ``periods, within_100us_pct,
    nominal_ms, p50_us, p99_us, p999_us, max_us, missed``), ``samples_sent,
    commands_received, late_commands, watchdog_commands, steps``,
    ``step_p50_ns, step_p999_ns, step_max_ns, latency_p50_us, latency_p999_us``,
    ``reached_active, final_mode, faults`` (list of names), ``realtime_plant,
    realtime_controller``.  Missing lines give missing keys.
    """
    out: dict = {}
    for m in _LOOP.finditer(text):
        key = "plant" if m["name"] == "plant loop" else "controller"
        out[key] = dict(periods=int(m["n"]), within_100us_pct=float(m["within"]), nominal_ms=float(m["nominal"]),
                        p50_us=float(m["p50"]), p99_us=float(m["p99"]), p999_us=float(m["p999"]),
                        max_us=float(m["max"]), missed=int(m["missed"]))
    m = _COUNTS.search(text)
    if m:
        out.update(zip(("samples_sent", "commands_received", "late_commands", "watchdog_commands", "steps"),
                       map(int, m.groups())))
    m = _STEP.search(text)
    if m:
        out.update(zip(("step_p50_ns", "step_p999_ns", "step_max_ns", "latency_p50_us", "latency_p999_us"),
                       map(float, m.groups())))
    m = _CTRL.search(text)
    if m:
        out["reached_active"] = m[1] == "yes"
        out["final_mode"] = m[2]
        out["faults"] = [] if m[3] == "NONE" else m[3].split("|")
        out["realtime_plant"] = m[4] == "yes"
        out["realtime_controller"] = m[5] == "yes"
    return out


def read_hil_csv(path: Path) -> dict:
    """The per-tick log of ``sa_hil`` as ``{column: numpy array}`` (header checked)."""
    path = Path(path)
    try:
        fh = path.open(newline="")
    except OSError as e:
        raise InputError(f"cannot read {path}: {e.strerror}", "csv") from None
    with fh:
        rows = list(csv.reader(fh))
    if not rows or tuple(h.strip() for h in rows[0]) != HIL_COLUMNS:
        raise InputError(f"{path}: not a HIL log (expected the header {','.join(HIL_COLUMNS)})", "csv")
    data = rows[1:]
    if not data:
        raise InputError(f"{path}: no rows", "csv")
    try:
        arr = np.array([[float(v) for v in r] for r in data])
    except ValueError:
        raise InputError(f"{path}: non-numeric value", "csv") from None
    if arr.shape[1] != len(HIL_COLUMNS):
        raise InputError(f"{path}: rows of {arr.shape[1]} columns, expected {len(HIL_COLUMNS)}", "csv")
    return {c: arr[:, i] for i, c in enumerate(HIL_COLUMNS)}


def to_replay_csv(hil_csv: Path, out_csv: Path, dt: float = 1e-3) -> Path:
    """Write a CSV that ``strongarm simulate --replay`` reads from a HIL log.

    Columns ``t, f_eh, f_en, y, v, command``; ``t = (counter - counter[0]) * dt``
    is the plant's sample time (the controller's wall clock ``t_s`` may repeat a
    microsecond after a stall).  Rows whose counter did not advance (a stale
    sample stepped twice) are dropped.
    """
    d = read_hil_csv(hil_csv)
    cnt = d["counter"].astype(np.int64)
    keep = np.concatenate([[True], np.diff(cnt) > 0])
    t = (cnt - cnt[0]) * float(dt)
    cols = ("f_eh", "f_en", "y", "v", "command")
    with Path(out_csv).open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(("t",) + cols)
        for i in np.flatnonzero(keep):
            w.writerow([repr(float(t[i]))] + [repr(float(d[c][i])) for c in cols])
    return Path(out_csv)
