"""The certificate of a design: what holds, by how much, how it was checked.

For every requirement: its margin at the worst person the adversary found, the
method of one evaluation (``exact``, ``sufficient``, ``sampled``) and the
method over the *set*: with a box of people only finitely many are visited, so
the set-level label is ``sampled`` (no interval-arithmetic proof is attempted
here, so ``proved`` is never claimed); with no box (the nominal person, or a
table whose every row is checked) the set-level label is the requirement's own.

The design is then re-verified by two checks that share no code path with the
search's margins:

* *spectral*: the rightmost roots of ``Delta`` by Chebyshev collocation of the
  delay equation's generator refined by Newton
  (:func:`strongarm.analysis.delays.rightmost_roots`) -- not the polynomial
  roots the stability requirement uses -- at the worst people, the box's
  vertices and random people of the set;
* *simulated*: a batch of the config's manoeuvre over the set
  (:func:`strongarm.sim.batch.run_batch`, uniform over the box) or over the
  table's rows, counting the runs whose summary is "not bounded".
"""

from __future__ import annotations

import math
import platform
from dataclasses import dataclass

import numpy as np

from .adversary import worst_person

__all__ = ["RequirementResult", "Verification", "Certificate", "certify", "versions"]


@dataclass(frozen=True)
class RequirementResult:
    """One requirement of the final design.

    Attributes
    ----------
    name, description : str
    holds : bool
        The margin at the worst person found is ``>= 0``.
    margin : float
        In ``unit``.
    unit : str
    method : str
        Over the set: ``exact``, ``sufficient``, ``sampled`` (see the module docstring).
    evaluation_method : str
        Of one evaluation.
    worst_person : dict
    where : str
        Where in the set the worst person lies (``vertex``, ``interior``, ``centre``, ``table``).
    evaluations : int
        People the adversary evaluated.
    tolerance : float
        Of one evaluation (relative, or in ``unit``).
    """

    name: str
    description: str
    holds: bool
    margin: float
    unit: str
    method: str
    evaluation_method: str
    worst_person: dict
    where: str
    evaluations: int
    tolerance: float


@dataclass(frozen=True)
class Verification:
    """Independent re-verification of the final design.

    Attributes
    ----------
    spectral : dict
        ``people`` checked, ``unstable`` among them, ``max_real`` (1/s) the largest
        rightmost real part seen, ``method``.
    simulated : dict
        ``samples``, ``unstable`` (not bounded), ``undecided``, ``method``.
    """

    spectral: dict
    simulated: dict


@dataclass(frozen=True)
class Certificate:
    """Everything the design claims and how each claim was checked."""

    design: dict
    objective: dict
    worst_person: dict
    requirements: tuple
    verified: Verification | None
    seed: int
    tolerances: dict
    versions: dict
    notes: tuple = ()

    @property
    def holds(self) -> bool:
        return all(r.holds for r in self.requirements)


def versions() -> dict:
    """Versions of Python and of the packages the results depend on."""
    import numpy
    import scipy

    from .. import __version__

    out = {"strongarm": __version__, "python": platform.python_version(), "numpy": numpy.__version__,
           "scipy": scipy.__version__}
    try:
        import control

        out["control"] = control.__version__
    except Exception:  # pragma: no cover - optional
        pass
    return out


def _set_method(req, uset) -> str:
    return "sampled" if uset.free else req.method


def certify(prob, design: dict, *, verify: bool = True, verify_samples: int = 64, notes=()) -> Certificate:
    """Check every requirement of ``design`` over the whole set and re-verify it."""
    uset = prob.uset
    results = []
    for r in prob.requirements:
        wc = worst_person(lambda p, r=r: r.evaluate(design, p), uset, seed=prob.seed)
        results.append(RequirementResult(
            name=r.name, description=r.describe(), holds=bool(wc.value >= 0), margin=float(wc.value), unit=r.unit,
            method=_set_method(r, uset), evaluation_method=r.method, worst_person=dict(wc.person), where=wc.where,
            evaluations=wc.evaluations, tolerance=float(r.tolerance),
        ))
    wo = worst_person(lambda p: prob.objective.value(design, p), uset, seed=prob.seed)
    objective = {"kind": prob.objective.kind, "value": float(wo.value), "unit": prob.objective.unit,
                 "method": "sampled" if uset.free else prob.objective.method}
    allnotes = list(notes) + list(prob.objective.notes)
    try:  # what the model itself cancels or assumes (hidden integrators, realisation poles ...)
        allnotes += [n for n in prob.builder.system(design, {}).all_notes() if n not in allnotes]
    except AttributeError:  # pragma: no cover - a system type without notes
        pass
    if uset.free:
        allnotes.append("over the box the requirements are checked at its vertices and by local searches from "
                        "several starts (the adversary): 'sampled', not a proof for every person of the box")
    refused = sum(r.refused for r in prob.requirements)
    if refused:
        allnotes.append(f"{refused} (design, person) pair(s) were refused by an analysis (extreme values) and "
                        "counted as infeasible")
    ver = None
    if verify:
        people = [res.worst_person for res in results] + [wo.person]
        rng = np.random.default_rng(prob.seed + 1)
        for row in uset.rows():
            people += [uset.point(row, u) for u in uset.vertex_units(rng)]
        people += uset.samples(verify_samples, rng) if uset.free else []
        from ..errors import StrongarmError

        try:
            sim = _simulated(prob, design, verify_samples)
        except StrongarmError as e:  # e.g. a config with no manoeuvre to simulate
            sim = {"samples": 0, "unstable": None, "undecided": None, "method": f"not run: {e}"}
            allnotes.append(f"the simulated re-verification was not run: {e}")
        ver = Verification(spectral=_spectral(prob, design, people), simulated=sim)
        if ver.spectral["unstable"]:
            allnotes.append(f"re-verification FAILED: {ver.spectral['unstable']} of {ver.spectral['people']} people "
                            "unstable by the spectral method")
        if ver.simulated.get("unstable"):
            allnotes.append(f"re-verification FAILED: {ver.simulated['unstable']} of {ver.simulated['samples']} "
                            "simulated runs not bounded")
    tol = {"boundary_xtol_unit": prob.xtol, "adversary_xatol_unit": 1e-4}
    tol.update({r.name: r.tolerance for r in prob.requirements})
    return Certificate(design=dict(design), objective=objective, worst_person=dict(wo.person),
                       requirements=tuple(results), verified=ver, seed=prob.seed, tolerances=tol,
                       versions=versions(), notes=tuple(allnotes))


def _spectral(prob, design, people) -> dict:
    from ..analysis.delays import rightmost_roots

    seen = []
    unstable = 0
    worst = -math.inf
    for p in people:
        if any(p == q for q in seen):
            continue
        seen.append(p)
        s = prob.builder.system(design, p)
        q = s.force_characteristic
        r = rightmost_roots(q, {k: s.delays.get(k, 0.0) for k in q.names})
        worst = max(worst, float(r.max_real))
        unstable += 0 if r.stable else 1
    return {"people": len(seen), "unstable": unstable, "max_real": worst,
            "method": "rightmost roots by Chebyshev collocation of the generator, Newton-refined"}


def _simulated(prob, design, n: int) -> dict:
    from ..sim.run import simulate_config

    uset = prob.uset
    base = prob.builder.config(design, {})
    if uset.free and not uset.people:
        from ..sim.batch import run_batch

        spreads = [f"{i.key}={i.lo!r}:{i.hi!r}" for i in uset.free]
        fixed = {i.key: i.lo for i in uset.box if i.hi == i.lo}
        cfg = prob.builder.config(design, fixed)
        # on the search's own executor: the designer's (serial) runs in a daemonic process,
        # which may start no pool of its own
        res = run_batch(cfg, n, spreads, seed=prob.seed, executor=getattr(prob, "executor", None))
        s = res.summary
        return {"samples": s["samples"], "unstable": s["unbounded"], "undecided": s["undecided"],
                "method": "batch simulation of the config's manoeuvre, uniform over the box"}
    people = [uset.point(row, np.full(len(uset.free), 0.5)) for row in uset.rows()] if not uset.free else uset.samples(n, np.random.default_rng(prob.seed))
    bad = und = 0
    for p in people:
        run = simulate_config(prob.builder.config(design, p) if p else base)
        b = run.summary.get("bounded")
        bad += 1 if b is False else 0
        und += 1 if b is None else 0
    return {"samples": len(people), "unstable": bad, "undecided": und,
            "method": "simulation of the config's manoeuvre" + (" for every table row" if uset.people else "")}
