"""The outer search: the design variables that maximise the worst-case objective
subject to every requirement for every person of the active set.

Method
------
*Global:* :func:`scipy.optimize.differential_evolution` over the variables in
unit coordinates (log scale for gains spanning decades), with a fixed seed, so a
given ``seed`` gives the same design.  A generation is scored at once
(``updating='deferred'``): its candidates are tasks of the problem's executor,
one candidate a task (:mod:`strongarm.design.parallel`) -- a candidate costs
20-100 ms of analyses over the active people, well above a Dask task's overhead
of a few ms, and a population of 15-40 keeps 2 to ~16 workers busy; grouping
candidates would only idle workers behind the slowest group (an infeasible
candidate stops at its first failing person, a feasible one runs every check).
The scores come back in population order, so the design does not depend on the
executor.  Differential evolution
is chosen because the feasible set is bounded by stability boundaries that are
not smooth (a margin is a maximum over roots, with kinks where the rightmost
root changes) and not convex (a stable interval can end in a degree drop or a
second crossing); it needs no gradients, respects box bounds, and at the few
variables of a fixed-structure compensator its cost is a few hundred analyses.
Constraints enter by the feasibility rule: an infeasible point scores above
every feasible one, by its normalised violation, so the population is pulled
into the feasible set and then along the objective.

*Local polish:* from the best point, COBYLA (derivative-free, one constraint per
requirement and person) when there are several variables, then a step to the
boundary along the objective's gradient: the largest step that keeps every
margin ``>= 0`` is located by Brent's method on the smallest normalised margin
(tolerance ``xtol`` in unit coordinates).  A design at a stability boundary is
therefore located by root-finding, not by the best point of a sample.

*Robust loop:* the adversary (:mod:`strongarm.design.adversary`) looks for the
worst person of the whole set for every requirement and for the objective (all
figures at once, their points and local searches as tasks); each
violating person (and a person with a lower objective) is added to the active
set and the search repeats, warm-started (the last design is in the new
population, which runs a third of the generations), until the adversary finds
no violation (or ``max_rounds``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq, differential_evolution, minimize

from ..errors import AnalysisError
from .adversary import worst_people
from .parallel import Evaluations
from .variables import decode, encode

__all__ = ["Problem", "SearchResult", "InfeasibleError", "robust_search", "nominal_person"]

#: A design scores this much above any feasible one per unit of normalised violation.
_INFEASIBLE = 1e3


class InfeasibleError(AnalysisError):
    """No design within the bounds meets a requirement (the message names it and the best margin)."""


@dataclass
class Problem:
    """Everything the search needs.

    Attributes
    ----------
    builder : Builder
    variables : list of Variable
    uset : UncertaintySet
    objective : Objective
    requirements : list of Requirement
        In the order they are checked (cheapest first: a point failing one is not
        analysed further).
    seed : int
    popsize, maxiter : int
        Differential evolution's population multiplier and generations.
    max_rounds : int
        Adversary rounds.
    xtol : float
        Boundary location tolerance (unit coordinates).
    progress : callable or None
        ``progress(done, total)`` per generation.
    executor : Executor or None
        Where the candidates and the adversary's points run (:mod:`strongarm.executors`;
        None: in this process).  The design is the same on every executor.
    """

    builder: object
    variables: list
    uset: object
    objective: object
    requirements: list
    seed: int = 0
    popsize: int = 8
    maxiter: int = 25
    max_rounds: int = 6
    xtol: float = 1e-12
    progress: object = None
    spread_front: object = None
    executor: object = None


@dataclass(frozen=True)
class SearchResult:
    """The designed variables and how they were found.

    Attributes
    ----------
    design : dict
        ``{key: value}``.
    objective : float
        Worst-case objective over the active set.
    active : list of dict
        The people the final search was constrained by.
    rounds : int
        Search / adversary rounds.
    converged : bool
        The last adversary round found no violation.
    evaluations : int
        Objective-function evaluations of the outer search.
    notes : list of str
    """

    design: dict
    objective: float
    active: list
    rounds: int
    converged: bool
    evaluations: int
    notes: list = field(default_factory=list)


@dataclass(frozen=True)
class Margin:
    """``person -> margin`` of requirement ``req`` for ``design`` (a picklable adversary figure)."""

    req: object
    design: dict

    def __call__(self, person: dict) -> float:
        return self.req.evaluate(self.design, person)


@dataclass(frozen=True)
class ObjectiveValue:
    """``person -> objective`` for ``design`` (a picklable adversary figure)."""

    objective: object
    design: dict

    def __call__(self, person: dict) -> float:
        return self.objective.value(self.design, person)


def nominal_person(uset, cfg, row: dict | None = None) -> dict:
    """The configured values of the box parameters (clipped into the box), with ``row``."""
    out = {}
    for i in uset.box:
        v = float(cfg.raw_value(i.key))
        out[i.key] = min(i.hi, max(i.lo, v))
    out.update(row or {})
    return out


def _raw_margins(prob: Problem, active: list, design: dict, stop_at_first: bool = True) -> list:
    """Smallest margin of each requirement over ``active`` (``None`` after the first failing
    requirement when ``stop_at_first``; then the first failing person ends a requirement's loop)."""
    out = []
    failed = False
    for r in prob.requirements:
        if failed and stop_at_first:
            out.append(None)
            continue
        m = math.inf
        for p in active:  # the first person failing is enough to rank an infeasible point
            m = min(m, r.evaluate(design, p))
            if m < 0 and stop_at_first:
                break
        out.append(m)
        failed = failed or m < 0
    return out


def _score_of(prob: Problem, active: list, obj_ref: float, design: dict, raw: list) -> float:
    """The feasibility-rule score (lower is better) of ``design`` with margins ``raw``."""
    viol = sum(1.0 if m is None else min(max(-m / r.scale, 0.0), 1e6) for m, r in zip(raw, prob.requirements))
    if viol > 0:
        return _INFEASIBLE + viol
    return -min(prob.objective.value(design, p) for p in active) / obj_ref


def _candidate_task(prob: Problem, active: list, obj_ref: float, u) -> tuple:
    """One candidate of the population, in a worker: ``(score, raw margins)``."""
    d = decode(prob.variables, np.asarray(u, float))
    raw = _raw_margins(prob, active, d)
    return _score_of(prob, active, obj_ref, d, raw), raw


class _Scorer:
    """Margins and objective of a design over the active set, with bookkeeping of the
    best margin each requirement ever reached (for the infeasibility message)."""

    def __init__(self, prob: Problem, active: list, obj_ref: float):
        self.prob, self.active, self.obj_ref = prob, active, obj_ref
        self.calls = 0
        self.best_margin = {r.name: (-math.inf, None) for r in prob.requirements}

    def _note(self, design: dict, raw: list) -> list:
        out = []
        for r, m in zip(self.prob.requirements, raw):
            if m is None:
                out.append(None)
                continue
            if m > self.best_margin[r.name][0]:
                self.best_margin[r.name] = (m, dict(design))
            out.append(m / r.scale)
        return out

    def margins(self, design: dict, stop_at_first: bool = True) -> list:
        """Smallest normalised margin of each requirement over the active set (``None``
        after the first failing requirement when ``stop_at_first``)."""
        return self._note(design, _raw_margins(self.prob, self.active, design, stop_at_first))

    def objective(self, design: dict) -> float:
        return min(self.prob.objective.value(design, p) for p in self.active)

    def score(self, u) -> float:
        self.calls += 1
        d = decode(self.prob.variables, u)
        raw = _raw_margins(self.prob, self.active, d)
        self._note(d, raw)
        return _score_of(self.prob, self.active, self.obj_ref, d, raw)

    def feasibility(self, u) -> float:
        """Smallest normalised margin of all requirements (>= 0: feasible)."""
        ms = self.margins(decode(self.prob.variables, u), stop_at_first=False)
        return min(ms) if ms else 1.0


class _Population:
    """The map-like ``workers`` of :func:`~scipy.optimize.differential_evolution`: a generation's
    candidates scored as tasks (one candidate a task), the results and the best-margin bookkeeping
    taken in population order, so the search is the same on every executor."""

    def __init__(self, sc: _Scorer, ev):
        self.sc, self.ev = sc, ev

    def __call__(self, func, population):
        # ``func`` is differential_evolution's wrapper of ``sc.score``; the tasks compute the same
        # score (``_candidate_task``) on the executor
        xs = [np.array(x, float) for x in population]
        res = self.ev.map(_candidate_task, (self.ev.lean, self.sc.active, self.sc.obj_ref), [(x,) for x in xs])
        out = []
        for x, (score, raw) in zip(xs, res):
            self.sc.calls += 1
            self.sc._note(decode(self.sc.prob.variables, x), raw)
            out.append(score)
        return out


def _gradient(fun, u: np.ndarray, h: float = 1e-6) -> np.ndarray:
    g = np.zeros_like(u)
    f0 = fun(u)
    for i in range(len(u)):
        e = np.zeros_like(u)
        step = h if u[i] + h <= 1.0 else -h
        e[i] = step
        g[i] = (fun(u + e) - f0) / step
    return g


def _to_boundary(sc: _Scorer, u: np.ndarray, xtol: float) -> np.ndarray:
    """Step from feasible ``u`` along the objective's gradient to the feasibility boundary
    (or the bounds), by Brent's method on the smallest margin."""
    if sc.feasibility(u) < 0:
        return u
    g = _gradient(lambda x: sc.objective(decode(sc.prob.variables, x)), u)
    g[(u >= 1.0) & (g > 0)] = 0.0
    g[(u <= 0.0) & (g < 0)] = 0.0
    nrm = float(np.linalg.norm(g))
    if not nrm > 0:
        return u
    d = g / nrm
    with np.errstate(divide="ignore", invalid="ignore"):
        lim = np.where(d > 0, (1.0 - u) / d, np.where(d < 0, -u / d, np.inf))
    tmax = float(np.min(lim))
    if not (tmax > 0 and math.isfinite(tmax)):
        return u

    def F(t):
        return sc.feasibility(np.clip(u + t * d, 0.0, 1.0))

    if F(tmax) >= 0:
        return np.clip(u + tmax * d, 0.0, 1.0)
    # the first infeasible step on a geometric ladder toward 0, then Brent in between
    a, b = 0.0, tmax
    t = tmax
    while t > xtol:
        t *= 0.5
        if F(t) >= 0:
            a = t
            break
        b = t
    else:
        return u
    r = brentq(F, a, b, xtol=xtol, rtol=4 * np.finfo(float).eps, maxiter=200)
    # stay on the feasible side: back off from the root by growing multiples of its tolerance
    back = 2.0 * (xtol + 4 * np.finfo(float).eps * r)
    t = r
    while F(t) < 0:
        t = r - back
        back *= 2.0
        if t <= a:
            t = a
            break
    return np.clip(u + t * d, 0.0, 1.0)


def _outer(prob: Problem, active: list, obj_ref: float, warm: np.ndarray | None, round_: int, ev):
    sc = _Scorer(prob, active, obj_ref)
    n = len(prob.variables)
    gens = {"k": 0}

    def cb(*_a, **_k):
        gens["k"] += 1
        if prob.progress is not None:
            prob.progress(round_ * prob.maxiter + gens["k"], prob.max_rounds * prob.maxiter)

    # later rounds start from the last design (in the population) with a few added people: fewer generations
    gens_max = prob.maxiter if round_ == 0 else max(5, prob.maxiter // 3)
    res = differential_evolution(
        sc.score, [(0.0, 1.0)] * n, seed=prob.seed + 7919 * round_, popsize=prob.popsize, maxiter=gens_max,
        tol=1e-10, atol=0.0, polish=False, init="latinhypercube", x0=warm, updating="deferred",
        workers=_Population(sc, ev), callback=cb,
    )
    u = np.clip(np.asarray(res.x, float), 0.0, 1.0)
    if sc.score(u) >= _INFEASIBLE:
        return sc, u, False
    if n > 1:
        cons = [{"type": "ineq", "fun": (lambda x, j=j: _safe(sc, x, j))} for j in range(len(prob.requirements))]
        cons += [{"type": "ineq", "fun": (lambda x, i=i: x[i])} for i in range(n)]
        cons += [{"type": "ineq", "fun": (lambda x, i=i: 1.0 - x[i])} for i in range(n)]
        loc = minimize(lambda x: sc.score(np.clip(x, 0, 1)), u, method="COBYLA", constraints=cons,
                       options={"rhobeg": 0.05, "maxiter": 40 * n, "catol": 0.0})
        v = np.clip(np.asarray(loc.x, float), 0.0, 1.0)
        if sc.feasibility(v) >= 0 and sc.score(v) < sc.score(u):
            u = v
    u = _to_boundary(sc, u, prob.xtol)
    return sc, u, True


def _safe(sc: _Scorer, x, j: int) -> float:
    ms = sc.margins(decode(sc.prob.variables, np.clip(x, 0.0, 1.0)), stop_at_first=False)
    return ms[j]


def robust_search(prob: Problem, start: dict) -> SearchResult:
    """Outer search and adversary rounds (see the module docstring).

    Raises :class:`InfeasibleError` naming the requirement that no design in the bounds
    meets for the active people, with the best margin reached.
    """
    cfg = prob.builder.cfg
    active = [nominal_person(prob.uset, cfg, row) for row in prob.uset.rows()]
    obj_ref = max(abs(min(prob.objective.value(start, p) for p in active)), 1e-300)
    warm = np.clip(encode(prob.variables, start), 0.0, 1.0)
    notes: list[str] = []
    evaluations = 0
    converged = False
    design = dict(start)
    rounds = 0
    ev = Evaluations(prob, prob.executor)
    for rounds in range(1, prob.max_rounds + 1):
        sc, u, ok = _outer(prob, active, obj_ref, warm, rounds - 1, ev)
        evaluations += sc.calls
        if not ok:
            _raise_infeasible(prob, sc, active)
        design = decode(prob.variables, u)
        warm = u
        added = []
        # the worst person of every requirement and of the objective: one adversary, as tasks
        figures = [Margin(r, design) for r in ev.lean.requirements] + [ObjectiveValue(ev.lean.objective, design)]
        wcs = worst_people(figures, prob.uset, seed=prob.seed, mapper=ev.mapper((figures, prob.uset)))
        for wc in wcs[:-1]:
            if wc.value < 0 and not any(_same(wc.person, a) for a in active):
                added.append(wc.person)
        wo = wcs[-1]
        cur = sc.objective(design)
        if wo.value < cur * (1 - 1e-9) and not any(_same(wo.person, a) for a in active + added):
            added.append(wo.person)
        if not added:
            converged = True
            break
        active = active + added
        notes.append(f"round {rounds}: the adversary added {len(added)} person(s) to the active set")
    if not converged:
        notes.append(f"the adversary still found a violating or worse person after {prob.max_rounds} rounds: "
                     "the design is the last round's")
    sc = _Scorer(prob, active, obj_ref)
    return SearchResult(design=design, objective=sc.objective(design), active=active, rounds=rounds,
                        converged=converged, evaluations=evaluations, notes=notes)


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(abs(a[k] - b[k]) <= 1e-12 * max(1.0, abs(b[k])) for k in a)


def _fmt(d: dict | None) -> str:
    return ", ".join(f"{k} = {v:.6g}" for k, v in (d or {}).items())


def _raise_infeasible(prob: Problem, sc: _Scorer, active: list):
    worst = None
    for r in prob.requirements:  # checked in order: the first one never met blocked the search
        m, d = sc.best_margin[r.name]
        if m < 0 and math.isfinite(m):
            worst = (r, m, d)
            break
    if worst is None:  # pragma: no cover - the search reported infeasible, so one requirement failed
        raise InfeasibleError("no design in the bounds meets the requirements", "--tune")
    r, m, d = worst
    if d is not None:  # the search may have stopped at the first failing person: the full figure there
        m = min(r.evaluate(d, p) for p in active)
    who = "the nominal person" if len(active) == 1 else f"{len(active)} people of the set"
    raise InfeasibleError(f"no design in the bounds meets {r.name} for {who}: best margin {m:.6g} {r.unit}"
                          + (f" (at {_fmt(d)})" if d else ""), "--tune")
