"""Reproduction rows for ``docs/reproduction.md``: each seed paper's design next to the one
``strongarm design`` finds under that paper's own requirement (
:func:`reproduction_rows` and :func:`gadi_pareto` are drawn by :mod:`strongarm.report.reproduce`).

* Part II (Kazerooni): ``K_h`` of eq. 10, requirement exact stability of the
  constrained manoeuvre (the strut, eq. 6); the paper runs ``K_h = 15`` (Figs 7-8).
* Part I (Kazerooni): ``alpha`` of eqs 44-47, requirement the small-gain condition
  the paper designs by (eqs 29-36) and exact stability; the paper uses ``alpha = 0.5``.
* Gadi et al.: ``K_A`` of eq. 8, requirement stability for equal reflex delays up to
  the critical delay of the paper's own ``K_A = 125`` (Fig. 3) -- a round trip: the
  design must come back to 125.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ReproductionRow", "reproduction_rows", "gadi_pareto"]


@dataclass(frozen=True)
class ReproductionRow:
    """Paper's design against the design found."""

    system: str
    variable: str
    requirement: str
    paper_value: float
    paper_objective: float
    found_value: float
    found_objective: float
    margin: float
    method: str
    note: str


def _design(cfg, tune: str, reqs, seed: int):
    from .builder import Builder
    from .certificate import certify
    from .objectives import Static
    from .search import Problem, robust_search
    from .uncertainty import UncertaintySet
    from .variables import parse_tune

    b = Builder(cfg)
    v = parse_tune(tune, cfg)
    prob = Problem(b, [v], UncertaintySet(), Static(b), [r(b) for r in reqs], seed=seed)
    start = {v.key: float(cfg.raw_value(v.key))}  # plain scalar keys here
    res = robust_search(prob, start)
    cert = certify(prob, res.design, verify_samples=1)
    paper_obj = prob.objective.value(start, {})
    return v.key, start[v.key], paper_obj, res.design[v.key], cert


def reproduction_rows(seed: int = 0) -> list[ReproductionRow]:
    """One row per seed system (see the module docstring)."""
    from ..analysis.delays import single_delay
    from ..config import build_system, load_example
    from .requirements import DelayMargin, SmallGain, Stability

    rows = []
    p2 = load_example("kazerooni_part2", variant="constrained")
    key, pv, po, fv, cert = _design(p2, "compensator.Kh=1:200", [Stability], seed)
    rows.append(ReproductionRow("Kazerooni Part II (strut)", key, "exact stability", pv, po, fv,
                                cert.objective["value"], cert.requirements[0].margin, cert.requirements[0].method,
                                "the paper's K_h is well inside the stable interval; the found K_h is its end"))
    p1 = load_example("kazerooni1990")
    key, pv, po, fv, cert = _design(p1, "compensator.alpha=0.05:2", [Stability, SmallGain], seed)
    sg = cert.requirements[1]
    rows.append(ReproductionRow("Kazerooni Part I (force shaping)", key, "exact stability + small gain", pv, po, fv,
                                cert.objective["value"], sg.margin, sg.method,
                                "small gain is sufficient only: the exact stable range of alpha is wider"))
    g = load_example("gadi2013")
    D = single_delay(build_system(g).force_characteristic).critical_delay_s
    key, pv, po, fv, cert = _design(g, "controller.KA=1:300", [Stability, lambda b: DelayMargin(b, D=D)], seed)
    dm = cert.requirements[1]
    rows.append(ReproductionRow("Gadi et al. (FAD)", key, f"equal-delay critical delay >= {D:.6g} s", pv, po, fv,
                                cert.objective["value"], dm.margin, dm.method,
                                "round trip: D is the critical delay of the paper's K_A = 125"))
    return rows


def gadi_pareto(n: int = 6, seed: int = 0, D: float = 0.12):
    """Gadi et al.: the designed ``K_A`` in [1, 300] and its worst-case ``|f_en/f_eh|`` against the
    required equal-delay margin (epsilon-constraint sweep around ``D``, nominal person); a list
    of :class:`~strongarm.design.pareto.ParetoPoint`, each certified."""
    from ..config import load_example
    from .builder import Builder
    from .objectives import Static
    from .pareto import pareto_front
    from .requirements import DelayMargin, Stability
    from .search import Problem
    from .uncertainty import UncertaintySet
    from .variables import parse_tune

    g = load_example("gadi2013")
    b = Builder(g)
    prob = Problem(b, [parse_tune("controller.KA=1:300", g)], UncertaintySet(), Static(b),
                   [Stability(b), DelayMargin(b, D=D)], seed=seed)
    pts, _ = pareto_front(prob, {"controller.KA": 125.0}, D, n, verify_samples=1)
    return pts
