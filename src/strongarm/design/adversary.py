"""The inner adversary: the worst person of the uncertainty set for one figure.

For a function ``f(person)`` (a requirement's margin or the objective; lower is
worse) the adversary

1. evaluates every vertex of the box (all ``2^n`` up to
   :data:`~strongarm.design.uncertainty.MAX_VERTEX_DIM` parameters) and its centre,
   for every row of a people table;
2. evaluates ``random_starts`` uniform points drawn from a generator seeded by
   ``seed`` and runs a bounded Nelder-Mead minimisation (derivative-free:
   margins are maxima over roots and have kinks where the rightmost root
   changes) from the ``local_searches`` lowest of the best vertices, the
   centre and the random points;
3. returns the lowest value seen and the person where it was seen.

Vertices alone are not enough: the spectral abscissa of Gadi et al.'s device
against the velocity-reflex delay ``d2`` peaks inside ``[0, 0.08]`` s, so the
worst person of such a box is interior.  The result is a *sample* of the set --
a local search can miss a narrow worse region -- and the certificate says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

__all__ = ["WorstCase", "worst_person", "worst_people", "POINTS_PER_TASK"]


@dataclass(frozen=True)
class WorstCase:
    """The worst person found for one figure.

    Attributes
    ----------
    person : dict
        ``{key: value}`` of the worst person (empty for the nominal person).
    value : float
        ``f`` there (the lowest seen).
    evaluations : int
    at_vertex : bool
        The worst person is a vertex of the box (or a table row with no box).
    where : str
        ``"vertex"``, ``"centre"``, ``"interior"``, ``"table"`` (a row, no box) or ``"nominal"``
        (no uncertainty).
    """

    person: dict
    value: float
    evaluations: int
    at_vertex: bool
    where: str


def worst_person(f, uset, seed: int = 0, best_vertices: int = 2, random_starts: int = 2, local_searches: int = 2,
                 maxfev_per_dim: int = 15, xatol: float = 1e-4) -> WorstCase:
    """Minimise ``f(person)`` over ``uset`` (see the module docstring), in this process.

    Parameters
    ----------
    f : callable
        ``person dict -> float``; lower is worse.
    uset : UncertaintySet
    seed : int
        Seeds the random starts (the result is deterministic for a given seed).
    best_vertices, random_starts : int
        Candidate starts: this many best vertices, the centre, and this many random points.
    local_searches : int
        Local searches run from this many of the candidates (the lowest).
    maxfev_per_dim : int
        Evaluations per local search and per free box parameter.
    xatol : float
        Nelder-Mead's tolerance in unit box coordinates.
    """
    return worst_people([f], uset, seed, best_vertices=best_vertices, random_starts=random_starts,
                        local_searches=local_searches, maxfev_per_dim=maxfev_per_dim, xatol=xatol)[0]


#: Points of one figure evaluated per task of the first phase.  A point is one analysis of one
#: person (1-20 ms: a delay margin, a sampled loop); four amortise a Dask task's few ms of
#: overhead, and a 3-parameter box's 11 points per figure still make 3 tasks per figure, so the
#: figures' unequal costs (the objective is ~50 times cheaper than a delay margin) spread over
#: the workers.  The local searches are one task each (45 evaluations in sequence).
POINTS_PER_TASK = 4


def _points_task(figures, uset, i: int, pts: list) -> list:
    """Phase 1 task: ``figures[i]`` at each ``(row, u)`` of ``pts``."""
    f = figures[i]
    return [float(f(uset.point(row, u))) for row, u in pts]


def _local_task(figures, uset, i: int, row: dict, u0, maxfev: int, xatol: float):
    """Phase 2 task: one bounded Nelder-Mead minimisation of ``figures[i]`` from ``u0``:
    ``(fun, x, evaluations)``."""
    f = figures[i]
    seen = [0]

    def g(u):
        seen[0] += 1
        return f(uset.point(row, u))

    res = minimize(g, u0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * len(u0),
                   options={"maxfev": maxfev, "xatol": xatol, "fatol": 0.0, "initial_simplex": _simplex(u0, 0.25)})
    return float(res.fun), np.asarray(res.x, float), seen[0]


def _in_process(fn, tasks):
    return [fn(*t) for t in tasks]


def worst_people(figures, uset, seed: int = 0, mapper=None, best_vertices: int = 2, random_starts: int = 2,
                 local_searches: int = 2, maxfev_per_dim: int = 15, xatol: float = 1e-4) -> list[WorstCase]:
    """:func:`worst_person` of each of ``figures`` (callables ``person -> float``), as tasks.

    ``mapper(fn, tasks)`` returns ``[fn(figures, uset, *task) for task in tasks]``, wherever it runs
    them (:class:`strongarm.design.parallel.Evaluations`; default in this process, when the figures
    need not be picklable).  Two phases of independent tasks: (1) every figure at the vertices,
    centre and random points of every row, up to :data:`POINTS_PER_TASK` points a task; (2) the
    local searches, one per task.  The points, the starts and the order in which the values are
    compared are those of one figure evaluated alone, so the answer does not depend on the mapper.
    """
    if mapper is None:
        def mapper(fn, tasks):
            return _in_process(fn, [(figures, uset, *t) for t in tasks])
    free = uset.free
    n = len(free)
    rows = uset.rows()
    # the points of every (figure, row), drawn in the order of one figure evaluated alone
    plan = []  # plan[i][k] = (row, V, c, R) of figure i, row k
    for _ in figures:
        rng = np.random.default_rng(seed)
        per = []
        for row in rows:
            if n == 0:
                per.append((row, None, None, None))
                continue
            V = uset.vertex_units(rng)
            c = np.full(n, 0.5)
            R = [rng.uniform(0, 1, n) for _ in range(random_starts)]
            per.append((row, V, c, R))
        plan.append(per)
    # phase 1: every point of every figure
    tasks, where = [], []
    for i, per in enumerate(plan):
        flat = []
        for k, (row, V, c, R) in enumerate(per):
            us = [[]] if V is None else list(V) + [c] + list(R)
            flat += [(k, j, row, u) for j, u in enumerate(us)]
        for a in range(0, len(flat), POINTS_PER_TASK):
            chunk = flat[a:a + POINTS_PER_TASK]
            tasks.append((_points_task, i, [(row, u) for _, _, row, u in chunk]))
            where.append([(i, k, j) for k, j, _, _ in chunk])
    vals = {}
    for w, res in zip(where, _run_points(mapper, tasks)):
        for key, v in zip(w, res):
            vals[key] = v
    # phase 2: the local searches from the lowest candidates of every (figure, row)
    best = [(np.inf, {}, "table") for _ in figures]
    count = [0 for _ in figures]
    local, owner = [], []
    for i, per in enumerate(plan):
        for k, (row, V, c, R) in enumerate(per):
            if V is None:
                v = vals[(i, k, 0)]
                count[i] += 1
                if v < best[i][0]:
                    best[i] = (v, uset.point(row, []), "table" if row else "nominal")
                continue
            nv = len(V)
            vv = [vals[(i, k, j)] for j in range(nv)]
            count[i] += nv
            order = np.argsort(vv, kind="stable")
            i0 = int(order[0])
            if vv[i0] < best[i][0]:
                best[i] = (vv[i0], uset.point(row, V[i0]), "vertex")
            vc = vals[(i, k, nv)]
            count[i] += 1
            if vc < best[i][0]:
                best[i] = (vc, uset.point(row, c), "centre")
            vr = [vals[(i, k, nv + 1 + j)] for j in range(len(R))]
            count[i] += len(R)
            for v_, u_ in zip(vr, R):
                if v_ < best[i][0]:
                    best[i] = (v_, uset.point(row, u_), "interior")
            cands = [(vv[int(j)], V[int(j)]) for j in order[:best_vertices]] + [(vc, c)] + list(zip(vr, R))
            cands.sort(key=lambda t: t[0])
            for _, u0 in cands[:local_searches]:
                # a start at a vertex: pulled 5 % inside so the simplex is not degenerate on the faces
                local.append((_local_task, i, row, 0.05 + 0.9 * np.asarray(u0, float), maxfev_per_dim * n, xatol))
                owner.append((i, row))
    for (i, row), (fun, x, nfev) in zip(owner, _run_points(mapper, local)):
        count[i] += nfev
        if fun < best[i][0]:
            u = np.clip(x, 0.0, 1.0)
            on_vertex = bool(np.all((u <= 1e-9) | (u >= 1 - 1e-9)))
            best[i] = (fun, uset.point(row, u), "vertex" if on_vertex else "interior")
    return [WorstCase(person=p, value=float(v), evaluations=count[i], at_vertex=w in ("vertex", "table", "nominal"),
                      where=w) for i, (v, p, w) in enumerate(best)]


def _run_points(mapper, tasks):
    """``tasks`` of ``(fn, *args)``: one call of ``mapper`` per task function, results in task order."""
    if not tasks:
        return []
    fn = tasks[0][0]
    assert all(t[0] is fn for t in tasks)
    return mapper(fn, [t[1:] for t in tasks])


def _simplex(u0: np.ndarray, h: float) -> np.ndarray:
    n = len(u0)
    S = [u0.copy()]
    for i in range(n):
        e = u0.copy()
        e[i] = e[i] + h if e[i] + h <= 1.0 else e[i] - h
        S.append(e)
    return np.array(S)
