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

__all__ = ["WorstCase", "worst_person"]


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
    """Minimise ``f(person)`` over ``uset`` (see the module docstring).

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
    rng = np.random.default_rng(seed)
    free = uset.free
    n = len(free)
    best = (np.inf, {}, "table")
    count = 0
    for row in uset.rows():
        if n == 0:
            v = f(uset.point(row, []))
            count += 1
            if v < best[0]:
                best = (v, uset.point(row, []), "table" if row else "nominal")
            continue
        V = uset.vertex_units(rng)
        vals = []
        for u in V:
            vals.append(f(uset.point(row, u)))
        count += len(V)
        order = np.argsort(vals, kind="stable")
        i0 = int(order[0])
        if vals[i0] < best[0]:
            best = (vals[i0], uset.point(row, V[i0]), "vertex")
        c = np.full(n, 0.5)
        vc = f(uset.point(row, c))
        count += 1
        if vc < best[0]:
            best = (vc, uset.point(row, c), "centre")
        R = [rng.uniform(0, 1, n) for _ in range(random_starts)]
        vr = [f(uset.point(row, u)) for u in R]
        count += len(R)
        for v_, u_ in zip(vr, R):
            if v_ < best[0]:
                best = (v_, uset.point(row, u_), "interior")
        # local searches from the lowest of: the best vertices, the centre, the random points
        cands = [(vals[int(j)], V[int(j)]) for j in order[:best_vertices]] + [(vc, c)] + list(zip(vr, R))
        cands.sort(key=lambda t: t[0])
        starts = [u for _, u in cands[:local_searches]]
        for u0 in starts:
            # a start at a vertex: pull it 5 % inside so the simplex is not degenerate on the faces
            u0 = 0.05 + 0.9 * np.asarray(u0, float)
            seen = {"n": 0}

            def g(u):
                seen["n"] += 1
                return f(uset.point(row, u))

            res = minimize(g, u0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * n,
                           options={"maxfev": maxfev_per_dim * n, "xatol": xatol, "fatol": 0.0,
                                    "initial_simplex": _simplex(u0, 0.25)})
            count += seen["n"]
            if res.fun < best[0]:
                u = np.clip(res.x, 0.0, 1.0)
                on_vertex = bool(np.all((u <= 1e-9) | (u >= 1 - 1e-9)))
                best = (float(res.fun), uset.point(row, u), "vertex" if on_vertex else "interior")
    v, person, where = best
    return WorstCase(person=person, value=float(v), evaluations=count, at_vertex=where in ("vertex", "table", "nominal"),
                     where=where)


def _simplex(u0: np.ndarray, h: float) -> np.ndarray:
    n = len(u0)
    S = [u0.copy()]
    for i in range(n):
        e = u0.copy()
        e[i] = e[i] + h if e[i] + h <= 1.0 else e[i] - h
        S.append(e)
    return np.array(S)
