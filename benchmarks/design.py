"""Benchmark of ``strongarm design`` against a grid search at equal accuracy (not a test).

    PYTHONPATH=src python benchmarks/design.py [--grids 9,17,33] [--cap 900] [--accuracy 0.01] [--seed S]
                                               [--no-dask]

Problem (the example config ``gadi2013``): three design variables
``controller.KA = 1:300``, ``controller.Kd = 10:200``, ``controller.Kp = 10:200``;
a three-parameter human box ``human.K, human.B, human.E`` each +-20 %; requirements
exact stability, equal-delay margin ``D = 0.13`` s, and the sampled loop at 1 kHz
(ZOH); objective the worst-case static ``|f_en/f_eh|``.

strongarm: :func:`strongarm.design.search.robust_search` (differential evolution,
polish, boundary by Brent, adversary rounds), serially in this process; its design is
then checked at the box's 8 vertices like the baseline's.  The same search on 2
workers (the process pool, and an embedded Dask ``LocalCluster`` unless ``--no-dask``)
gives the identical design; its wall time is printed beside the serial one.
baseline: ``N x N x N`` grids of designs (the same unit coordinates, log scale for the
same variables), each design checked at the 8 vertices of the box (stopping at its
first failing check), the best design whose every check holds; serially, in this
process, from fresh caches.  The grids of ``--grids`` are run in turn, each only if its
wall time projected from the last grid's (``~ N^3``) fits in what is left of ``--cap``
seconds, until one comes within ``--accuracy`` (relative) of strongarm's objective.
The default sizes are nested (every node of a grid is a node of the next: ``N = 2^k + 1``);
grids that are not nested need not improve (measured: 14^3 ended 28 % below strongarm,
10^3 only 25 %).

Prints, side by side, measured wall and CPU times (CPU is the figure to compare on a
shared machine) and objectives.  If a grid reached equal accuracy, the measured CPU
ratio; if none did within the cap, the largest grid's measured time is a *lower bound*
of the grid's time at equal accuracy, and the ratio a lower bound, said as such.
Targets (issue 8): strongarm under 60 s on 2 cores, at least 10x faster than the grid
at equal accuracy.
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from strongarm.config import load_example  # noqa: E402
from strongarm.design.builder import Builder  # noqa: E402
from strongarm.design.objectives import Static  # noqa: E402
from strongarm.design.requirements import DelayMargin, Sampled, Stability  # noqa: E402
from strongarm.design.search import Problem, robust_search  # noqa: E402
from strongarm.design.uncertainty import UncertaintySet, parse_human  # noqa: E402
from strongarm.design.variables import decode, parse_tune  # noqa: E402

TUNES = ["controller.KA=1:300", "controller.Kd=10:200", "controller.Kp=10:200"]
HUMANS = ["human.K=-20%:+20%", "human.B=-20%:+20%", "human.E=-20%:+20%"]


def problem(seed: int, executor=None) -> Problem:
    cfg = load_example("gadi2013")
    b = Builder(cfg)
    return Problem(b, [parse_tune(t, cfg) for t in TUNES], UncertaintySet(tuple(parse_human(h, cfg) for h in HUMANS)),
                   Static(b), [Stability(b), DelayMargin(b, D=0.13), Sampled(b, rate_hz=1000.0)], seed=seed, executor=executor)


def at_vertices(prob: Problem, design: dict) -> tuple[bool, float]:
    """Every requirement at the box's vertices (stopping at the first failing check) and, if all
    hold, the worst vertex objective."""
    people = [prob.uset.point({}, u) for u in prob.uset.vertex_units()]
    for r in prob.requirements:
        for p in people:
            if r.evaluate(design, p) < 0:
                return False, 0.0
    return True, min(prob.objective.value(design, p) for p in people)


START = {"controller.KA": 125.0, "controller.Kd": 65.0, "controller.Kp": 45.0}


def _fmt(d):
    return ", ".join(f"{k} = {v:.6g}" for k, v in d.items()) if d else "none feasible"


def design_on(seed, executor):
    prob = problem(seed, executor)
    t0, c0 = time.perf_counter(), time.process_time()
    res = robust_search(prob, START)
    return res, time.perf_counter() - t0, time.process_time() - c0


def grid(seed: int, N: int):
    gp = problem(seed)  # fresh caches: each grid pays for its own analyses
    t0, c0 = time.perf_counter(), time.process_time()
    best = (0.0, None)
    for u in itertools.product(np.linspace(0, 1, N), repeat=len(gp.variables)):
        d = decode(gp.variables, np.array(u))
        ok, v = at_vertices(gp, d)
        if ok and v > best[0]:
            best = (v, d)
    return best, time.perf_counter() - t0, time.process_time() - c0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grids", default="9,17,33", help="grid points per variable, in turn (default 9,17,33: nested)")
    ap.add_argument("--cap", type=float, default=900.0, help="seconds (wall) of grid time in all (default 900)")
    ap.add_argument("--accuracy", type=float, default=0.01, help="equal accuracy: within this share of "
                    "strongarm's objective (default 0.01)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-dask", action="store_true", help="skip the embedded Dask cluster")
    a = ap.parse_args(argv)
    sizes = [int(x) for x in a.grids.split(",")]

    from strongarm.executors import PoolExecutor, SerialExecutor, dask_available

    print(f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f} (1/5/15 min), "
          f"{os.cpu_count()} cores")
    res, t_sa, c_sa = design_on(a.seed, SerialExecutor())
    ok, obj_sa = at_vertices(problem(a.seed), res.design)
    print(f"strongarm design, serial:      {t_sa:8.2f} s wall, {c_sa:8.2f} s CPU  objective {obj_sa:.8g} "
          f"(vertex-feasible: {ok}); {res.evaluations} search evaluations, {res.rounds} round(s); design "
          + _fmt(res.design))
    runs = [("process pool, 2 workers", lambda: PoolExecutor(2))]
    if not a.no_dask and dask_available():
        from strongarm.executors import DaskExecutor

        runs.append(("embedded Dask, 2 workers", lambda: DaskExecutor(None, 2)))
    for name, make in runs:
        t0 = time.perf_counter()
        with make() as ex:
            t_start = time.perf_counter() - t0
            r2, t2, _ = design_on(a.seed, ex)
        same = r2.design == res.design and r2.objective == res.objective
        print(f"strongarm design, {name}: {t2:8.2f} s wall (+{t_start:.2f} s to start the workers)  speed-up "
              f"{t_sa / t2:.2f}x over serial; identical design: {same}")

    target = (1.0 - a.accuracy) * obj_sa
    left = a.cap
    last = None
    reached = None
    for N in sizes:
        if last is not None:
            proj = last[2] * (N / last[0]) ** 3
            if proj > left:
                print(f"grid {N}^3: not run (projected {proj:.0f} s wall > {left:.0f} s left of the {a.cap:g} s cap)")
                break
        best, tw, tc = grid(a.seed, N)
        left -= tw
        last = (N, tc, tw)
        gap = (obj_sa - best[0]) / obj_sa if obj_sa else float("nan")
        print(f"grid {N}^3 at 8 vertices:     {tw:8.2f} s wall, {tc:8.2f} s CPU  objective {best[0]:.8g} "
              f"({100 * gap:+.3g} % below strongarm's); design {_fmt(best[1])}")
        if best[0] >= target:
            reached = (N, tc)
            break
    if reached is not None:
        print(f"equal accuracy (within {100 * a.accuracy:g} %): grid {reached[0]}^3 {reached[1]:.2f} s CPU against "
              f"strongarm {c_sa:.2f} s CPU: ratio {reached[1] / c_sa:.3g}x (measured)")
    elif last is not None:
        print(f"no grid came within {100 * a.accuracy:g} % of strongarm's objective within the {a.cap:g} s cap: the "
              f"grid at equal accuracy takes MORE than {last[1]:.2f} s CPU (the {last[0]}^3 grid, measured): ratio "
              f"> {last[1] / c_sa:.3g}x (a lower bound)")
    print("targets (issue 8): strongarm < 60 s on 2 cores; >= 10x faster than the grid at equal accuracy")
    return 0


if __name__ == "__main__":
    sys.exit(main())
