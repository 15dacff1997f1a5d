"""Pareto fronts of worst-case amplification against the delay margin and the human spread.

:func:`spread_front` does the same with the spread of people: the box shrunk
about the configured person by a factor ``s`` (``s = 1`` the whole box), from the
whole box down; a smaller box is inside the larger one, so again the previous
design stays feasible and the front is monotone.

Epsilon-constraint sweep: the delay margin ``D`` is fixed at each of ``N``
values and the objective maximised under it (:func:`robust_search`), from the
largest ``D`` down, each search warm-started at the previous design.  Lowering
``D`` only enlarges the feasible set, so the previous design stays feasible and
the front is monotone by construction: a search that returns less than the
previous point keeps the previous design (said in the point's notes).  Every
point is certified and re-verified on its own (:func:`certify`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .certificate import certify
from .requirements import DelayMargin
from .search import InfeasibleError, robust_search

__all__ = ["ParetoPoint", "SpreadPoint", "pareto_front", "delay_values", "spread_front", "scaled_box"]


@dataclass(frozen=True)
class ParetoPoint:
    """One point: the delay margin required, the design and its certificate."""

    delay_margin_s: float
    objective: float
    design: dict
    certificate: object
    notes: tuple = field(default=())


def delay_values(D: float, n: int) -> np.ndarray:
    """The ``n`` delay margins swept: ``D/2 .. 3D/2`` (s), largest first."""
    return np.linspace(1.5 * D, 0.5 * D, n) if n > 1 else np.array([D])


def _sweep(steps, start: dict, verify: bool, verify_samples: int):
    """The warm-started epsilon-constraint sweep both fronts share.

    ``steps`` yields ``(value, problem, label, stricter)``: each problem is searched from the
    previous design; an infeasible one is left out with a note (``label``); when the search finds
    less than the previous point's design and that design still meets this problem's
    requirements, it is kept (the front is monotone) with a note naming the previous point as
    ``stricter``.  Returns ``([(value, problem, design, certificate, notes)], notes)``."""
    out: list = []
    notes: list[str] = []
    warm = dict(start)
    for value, p, label, stricter in steps:
        try:
            res = robust_search(p, warm)
        except InfeasibleError as e:
            notes.append(f"{label}: infeasible ({e.message})")
            continue
        design, pnotes = res.design, list(res.notes)
        if out:
            prev = out[-1][2]
            prev_val = min(p.objective.value(prev, q) for q in res.active)
            ok_prev = all(min(r.evaluate(prev, q) for q in res.active) >= 0 for r in p.requirements)
            if ok_prev and prev_val > res.objective:
                design = dict(prev)
                pnotes.append(f"the search found less than the previous ({stricter}) point's design, which is kept")
        cert = certify(p, design, verify=verify, verify_samples=verify_samples, notes=pnotes)
        out.append((value, p, design, cert, tuple(pnotes)))
        warm = design
    return out, notes


def pareto_front(prob, start: dict, D: float, n: int, verify: bool = True, verify_samples: int = 32):
    """``(points, notes)``: the front over :func:`delay_values` (infeasible margins left out, noted)."""
    idx = [i for i, r in enumerate(prob.requirements) if isinstance(r, DelayMargin)]
    if not idx:
        raise ValueError("pareto_front needs a DelayMargin requirement")
    j = idx[0]

    def steps():
        for Dk in delay_values(D, n):
            reqs = list(prob.requirements)
            reqs[j] = DelayMargin(prob.builder, D=float(Dk))
            yield float(Dk), replace(prob, requirements=reqs), f"delay margin {Dk:.6g} s", "stricter"

    done, notes = _sweep(steps(), start, verify, verify_samples)
    return [ParetoPoint(Dk, float(cert.objective["value"]), design, cert, pn) for Dk, _, design, cert, pn in done], notes


@dataclass(frozen=True)
class SpreadPoint:
    """One point of the spread front: the box scale ``s``, the design and its certificate."""

    scale: float
    box: tuple
    objective: float
    design: dict
    certificate: object
    notes: tuple = field(default=())


def scaled_box(uset, cfg, s: float):
    """The box shrunk about the configured person (clipped into the box) by ``s`` in (0, 1]."""
    from .search import nominal_person
    from .uncertainty import Interval, UncertaintySet

    nom = nominal_person(uset, cfg)
    box = tuple(Interval(i.key, nom[i.key] + s * (i.lo - nom[i.key]), nom[i.key] + s * (i.hi - nom[i.key]))
                for i in uset.box)
    return UncertaintySet(box, uset.people)


def spread_front(prob, start: dict, n: int, verify: bool = True, verify_samples: int = 32):
    """``(points, notes)`` over the box scales ``1, (n-1)/n, ..., 1/n``."""
    if not prob.uset.box:
        raise ValueError("spread_front needs a box of people")
    steps = ((float(s), replace(prob, uset=scaled_box(prob.uset, prob.builder.cfg, float(s))), f"box scale {s:.4g}",
              "larger box") for s in np.linspace(1.0, 1.0 / n, n))
    done, notes = _sweep(steps, start, verify, verify_samples)
    return [SpreadPoint(s, p.uset.box, float(cert.objective["value"]), design, cert, pn)
            for s, p, design, cert, pn in done], notes
