"""Benchmark of the delay analyses against a naive Pade baseline (not a test).

    PYTHONPATH=src python benchmarks/delays.py [--repeats N] [--quick] [--fig5]

Runs on one core (BLAS threads set to 1 and the process pinned to one CPU
before numpy is imported), except the last row, which runs the Fig. 5 sweep on
two cores.  Prints, for each task, the median time of strongarm and of the
baseline, the ratio, the target, and the baseline's accuracy error measured
against the exact answer.

Tasks (the example config ``gadi2013``: Gadi et al., K_A = 125, K_d = 65, K_p = 45 unless swept;
its characteristic quasi-polynomial is the product's own, built from the config's blocks):

1. critical delay, all delays equal (target < 20 ms)
   strongarm: ``single_delay``.
   baseline: d on a grid of 1000 points in [0, 0.5] s, each delay replaced
   by ``control.pade(d, 5)``, ``numpy.roots``, first unstable grid point.
2. 200 x 200 (d1, d2) stability grid, [0, 1] x [0, 0.5] s (target < 60 s)
   strongarm: ``stability_grid`` (spectral rightmost roots + Newton).
   baseline: Pade(5) for each delay, ``numpy.roots`` of the degree-14
   polynomial at every point.  Error: points classified differently from
   the exact answer (the crossing curves, which agree with the spectral grid
   at every point -- checked here).
3. Fig. 5 sweep: 151 values of K_A in [50, 200], two-delay crossing curves
   with 500 points each plus the stable region (target < 10 s)
   strongarm: ``delay_study.sweep_maps`` on the example config, what
   ``strongarm delays gadi2013 --sweep controller.KA=50:200:151 --maps`` runs
   (each value's system is built from the config).
   baseline: what one would do without the curves: a 100 x 50 Pade(5) grid per
   K_A and a contour of it; run on 5 of the 151 values and extrapolated.
   Error: misclassified grid points against the exact map, and the boundary
   error along the d1 axis (half a grid step at best).
4. the same Fig. 5 sweep on 2 cores (issue 11 target < 2 s)
   strongarm: ``sweep_maps`` on the local process pool of 2 workers (``executor=
   PoolExecutor(2)``, what the CLI uses for ``--maps`` sweeps), the process unpinned
   for this row.
   baseline: task 3, the same sweep on one core in this process, in this run.
   Error: whether the 2-core maps equal the 1-core maps (curves and counts).
   For the record (not measured here): before issue 11 task 3 took about 12.6 s on
   this machine (commit 9b95bb6: dense path counts, one column at a time).
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"
try:  # one core
    ALL_CPUS = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {sorted(ALL_CPUS)[0]})
except (AttributeError, OSError):
    ALL_CPUS = None

import argparse  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import control  # noqa: E402
import numpy as np  # noqa: E402

from strongarm.analysis.delay_study import sweep_maps  # noqa: E402
from strongarm.analysis.delays import (  # noqa: E402
    rekasius_single_delay,
    single_delay,
    stability_grid,
    two_delay_map,
)
from strongarm.config import build_system, load_example  # noqa: E402
from strongarm.delay import QPoly  # noqa: E402
from strongarm.executors import PoolExecutor  # noqa: E402

CFG = load_example("gadi2013")
BOX = (1.0, 0.5)


def gadi(KA: float | None = None) -> QPoly:
    """The example's characteristic quasi-polynomial (Gadi et al. eqs 9-14), from its config."""
    cfg = CFG if KA is None else CFG.with_value("controller.KA", float(KA))
    return build_system(cfg).force_characteristic


def timed(fn, repeats):
    ts, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), out


def timed_cpu(fn, repeats):
    """Median wall time, median CPU time (this process and its finished children) and the result.
    The CPU time shows what the work costs when other processes share the cores (the wall time
    then also holds their share)."""
    ts, cs, out = [], [], None
    for _ in range(repeats):
        c0, t = os.times(), time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
        c1 = os.times()
        cs.append(sum(c1[:4]) - sum(c0[:4]))
    return statistics.median(ts), statistics.median(cs), out


def load_note():
    try:
        return f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs"
    except OSError:
        return "load average unknown"


# --------------------------------------------------------------------------- baselines
def _pade(d, n=5):
    if d <= 0:
        return np.ones(1), np.ones(1)
    num, den = control.pade(d, n)
    return np.asarray(num, float), np.asarray(den, float)


def pade_stable(P: QPoly, d1: float, d2: float) -> bool:
    a0, a1, a2 = P.terms[(0, 0)], P.terms[(1, 0)], P.terms[(0, 1)]
    n1, m1 = _pade(d1)
    n2, m2 = _pade(d2)
    p = np.polyadd(np.polyadd(np.polymul(a0, np.polymul(m1, m2)), np.polymul(a1, np.polymul(n1, m2))),
                   np.polymul(a2, np.polymul(m1, n2)))
    return bool(np.max(np.roots(p).real) < 0)


def baseline_critical_delay(P: QPoly) -> float:
    for d in np.linspace(0.0, 0.5, 1000):
        if not pade_stable(P, d, d):
            return float(d)
    return float("nan")


def baseline_grid(P: QPoly, d1s, d2s) -> np.ndarray:
    return np.array([[pade_stable(P, a, b) for b in d2s] for a in d1s])


# --------------------------------------------------------------------------- report
ROWS = []


def row(task, ours, base, target, err, note=""):
    ROWS.append((task, ours, base, target, err, note))
    ratio = base / ours
    print(f"{task:<44} {fmt(ours):>10} {fmt(base):>12} {ratio:>8.1f}x  {fmt(target):>8} "
          f"{'ok' if ours < target else 'MISS':>4}   {err}{('  ' + note) if note else ''}", flush=True)


def fmt(t):
    return f"{t * 1e3:.2f} ms" if t < 1 else f"{t:.2f} s"


def tasks_1_2(P, rep):
    # 1. critical delay ------------------------------------------------------
    t_ours, r = timed(lambda: single_delay(P), 51)
    t_base, d_base = timed(lambda: baseline_critical_delay(P), max(3, rep))
    rk = rekasius_single_delay(P)
    row("critical delay, d1 = d2 (K_A = 125)", t_ours, t_base, 0.020,
        f"|d_base - d_c| = {abs(d_base - r.critical_delay_s):.2e} s (d_c = {r.critical_delay_s:.10f} s; "
        f"Rekasius path differs by {abs(rk.critical_delay_s - r.critical_delay_s):.1e})")

    # 2. 200 x 200 grid ------------------------------------------------------
    d1s, d2s = np.linspace(0, BOX[0], 200), np.linspace(0, BOX[1], 200)
    t_ours, g = timed(lambda: stability_grid(P, d1s, d2s), rep)
    m = two_delay_map(P, d1_max=BOX[0], d2_max=BOX[1])
    D1, D2 = np.meshgrid(d1s, d2s, indexing="ij")
    exact = m.stable(D1, D2)
    agree = int(np.sum(exact == g.stable))
    t_base, b = timed(lambda: baseline_grid(P, d1s, d2s), 1)
    wrong = int(np.sum(b != exact))
    row("200 x 200 (d1, d2) grid by rightmost roots", t_ours, t_base, 60.0,
        f"{wrong} of 40000 points misclassified by Pade(5) ({100 * wrong / 40000:.2f} %); "
        f"spectral grid = curves at {agree} of 40000", "(baseline: 1 run)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="repeats of the expensive tasks (median)")
    ap.add_argument("--quick", action="store_true", help="one repeat of the expensive tasks")
    ap.add_argument("--fig5", action="store_true", help="only tasks 3 and 4 (the Fig. 5 sweep)")
    a = ap.parse_args(argv)
    rep = 1 if a.quick else max(1, a.repeats)
    P = gadi()
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}, control {control.__version__}; one core (task 4: two)")
    print(f"{'task':<44} {'strongarm':>10} {'baseline':>12} {'ratio':>9}  {'target':>8}        baseline error")

    if not a.fig5:
        tasks_1_2(P, rep)

    # 3. Fig. 5 sweep ----------------------------------------------------------
    KAs = np.linspace(50, 200, 151)
    t_ours, c_ours, sw = timed_cpu(lambda: sweep_maps(CFG, "controller.KA", KAs, BOX[0], BOX[1], points=500), rep)
    npts = min(len(c.points) for mp in sw.maps for c in mp.curves)
    sub = [50.0, 87.5, 125.0, 162.5, 200.0]
    g1, g2 = np.linspace(0, BOX[0], 100), np.linspace(0, BOX[1], 50)
    G1, G2 = np.meshgrid(g1, g2, indexing="ij")
    t0 = time.perf_counter()
    wrong = tot = 0
    bnd_err = 0.0
    for k in sub:
        Pk = gadi(KA=k)
        bg = baseline_grid(Pk, g1, g2)
        mk = sw.maps[int(np.argmin(abs(KAs - k)))]
        ex = mk.stable(G1, G2)
        wrong += int(np.sum(bg != ex))
        tot += bg.size
        # boundary of the stable region along d1 at d2 = 0 (first unstable point)
        first_b = g1[np.argmin(bg[:, 0])] if not bg[:, 0].all() else np.nan
        c0 = [p[0] for cv in mk.curves for p in cv.points[[0, -1]] if abs(p[1]) < 1e-12]
        if c0 and np.isfinite(first_b):
            bnd_err = max(bnd_err, abs(first_b - min(c0)))
    t_base = (time.perf_counter() - t0) / len(sub) * len(KAs)
    row(f"Fig. 5 sweep: 151 K_A, curves >= {npts} pts + region", t_ours, t_base, 10.0,
        f"100x50 Pade grid: {wrong} of {tot} misclassified, d1-axis boundary off by {bnd_err:.2e} s",
        f"(baseline extrapolated from {len(sub)} values; strongarm CPU {fmt(c_ours)}, {load_note()})")

    # 4. the same sweep on 2 cores ----------------------------------------------
    if ALL_CPUS is None or len(ALL_CPUS) < 2:
        print("Fig. 5 sweep on 2 cores: skipped (fewer than 2 CPUs available to this process)")
        return 0
    one = {os.sched_getaffinity(0).pop()}
    os.sched_setaffinity(0, set(sorted(ALL_CPUS)[:2]))
    def on_two_cores():  # the pool's start and close included, as the CLI runs it
        with PoolExecutor(2) as ex:
            return sweep_maps(CFG, "controller.KA", KAs, BOX[0], BOX[1], points=500, executor=ex)

    try:
        t_two, c_two, sw2 = timed_cpu(on_two_cores, rep)
    finally:
        os.sched_setaffinity(0, one)
    same = all(len(a.curves) == len(b.curves)
               and all(np.array_equal(c.points, d.points) for c, d in zip(a.curves, b.curves))
               and all(np.array_equal(x, y) for x, y in zip(a.region.counts, b.region.counts))
               for a, b in zip(sw.maps, sw2.maps))
    row("Fig. 5 sweep on 2 cores (local pool)", t_two, t_ours, 2.0,
        f"maps {'equal' if same else 'DIFFER from'} the 1-core maps (curves and counts)",
        f"(baseline: task 3, 1 core, this run; CPU {fmt(c_two)} in all processes, {load_note()})")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
