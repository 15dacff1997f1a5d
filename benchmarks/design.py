"""Benchmark of ``strongarm design`` against a grid search (not a test).

    PYTHONPATH=src python benchmarks/design.py [--grid N] [--seed S]

Problem (the example config ``gadi2013``): three design variables
``controller.KA = 1:300``, ``controller.Kd = 10:200``, ``controller.Kp = 10:200``;
a three-parameter human box ``human.K, human.B, human.E`` each +-20 %; requirements
exact stability, equal-delay margin ``D = 0.13`` s, and the sampled loop at 1 kHz
(ZOH); objective the worst-case static ``|f_en/f_eh|``.

strongarm: :func:`strongarm.design.search.robust_search` (differential evolution,
polish, boundary by Brent, adversary rounds) -- the design is then checked at the
box's vertices like the baseline's.
baseline: an ``N x N x N`` grid of designs (the same unit coordinates, log scale
for the same variables), each checked at the 8 vertices of the box, the best
design whose every check holds.

Prints wall and CPU times of both (one process; on a shared machine the CPU time
is the figure to compare), both objectives, and the CPU ratio; and, since a grid's
shortfall shrinks like its step ``1/(N-1)``, the grid sizes that would come within
1 % and within 1e-6 of strongarm's objective and their extrapolated CPU times.  Targets (issue 8): strongarm under 60 s on 2 cores, at least 10x faster
than the grid at equal accuracy.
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


def problem(seed: int) -> Problem:
    cfg = load_example("gadi2013")
    b = Builder(cfg)
    return Problem(b, [parse_tune(t, cfg) for t in TUNES], UncertaintySet(tuple(parse_human(h, cfg) for h in HUMANS)),
                   Static(b), [Stability(b), DelayMargin(b, D=0.13), Sampled(b, rate_hz=1000.0)], seed=seed)


def at_vertices(prob: Problem, design: dict) -> tuple[bool, float]:
    people = [prob.uset.point({}, u) for u in prob.uset.vertex_units()]
    for r in prob.requirements:
        if min(r.evaluate(design, p) for p in people) < 0:
            return False, 0.0
    return True, min(prob.objective.value(design, p) for p in people)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=6, help="grid points per variable (default 6)")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)

    prob = problem(a.seed)
    t0, c0 = time.perf_counter(), time.process_time()
    res = robust_search(prob, {"controller.KA": 125.0, "controller.Kd": 65.0, "controller.Kp": 45.0})
    t_sa, c_sa = time.perf_counter() - t0, time.process_time() - c0
    ok, obj_sa = at_vertices(prob, res.design)
    print(f"strongarm design: {t_sa:8.2f} s wall, {c_sa:8.2f} s CPU  objective {obj_sa:.8g} (vertex-feasible: {ok})  "
          f"{res.evaluations} search evaluations, {res.rounds} round(s); design "
          + ", ".join(f"{k} = {v:.6g}" for k, v in res.design.items()))

    gp = problem(a.seed)  # fresh caches: the grid pays for its own analyses
    N = a.grid
    t0, c0 = time.perf_counter(), time.process_time()
    best = (0.0, None)
    for u in itertools.product(np.linspace(0, 1, N), repeat=len(gp.variables)):
        d = decode(gp.variables, np.array(u))
        ok, v = at_vertices(gp, d)
        if ok and v > best[0]:
            best = (v, d)
    t_grid, c_grid = time.perf_counter() - t0, time.process_time() - c0
    print(f"grid {N}^3 at 8 vertices: {t_grid:8.2f} s wall, {c_grid:8.2f} s CPU  objective {best[0]:.8g}; design "
          + (", ".join(f"{k} = {v:.6g}" for k, v in best[1].items()) if best[1] else "none feasible"))
    print(f"ratio grid / strongarm (this grid, CPU): {c_grid / c_sa:.3g}x")
    gap = (obj_sa - best[0]) / obj_sa if obj_sa else float("nan")
    print(f"grid's objective below strongarm's by {100 * gap:.3g} % at step {1 / (N - 1):.3g}")
    if gap > 0:
        # the grid's shortfall ~ its step: the grid that would come within 1 % and within 1e-6 of strongarm
        for acc in (1e-2, 1e-6):
            n_eq = (N - 1) * gap / acc + 1
            c_eq = c_grid * (n_eq / N) ** 3
            print(f"grid within {acc:g} of strongarm's objective: ~{n_eq:.3g} points per variable, ~{c_eq:.3g} s CPU "
                  f"(extrapolated), ratio ~{c_eq / c_sa:.3g}x")
    print("targets (issue 8): strongarm < 60 s on 2 cores; >= 10x faster than the grid at equal accuracy")
    return 0


if __name__ == "__main__":
    sys.exit(main())
