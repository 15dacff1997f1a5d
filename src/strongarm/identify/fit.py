"""The fit engine: weighted least squares on a frequency response, with 95 % intervals.

Residual of bin ``k`` (stacked as real and imaginary parts, :func:`scipy.optimize.least_squares`
with the trust-region reflective method, bounds, analytic Jacobians where the model has one)::

    complex:  e_k = w_k (H_model(j w_k) - H_k)
    log:      e_k = w_k |H_k| log(H_model / H_k)       (log-magnitude and phase)

Weights ``w_k``: ``sqrt(2) / std_k`` when the data give the std of each bin (then the
real and imaginary residuals have unit variance), else from the coherence
(``|H_k| sqrt((1 - gamma_k^2) / gamma_k^2)`` as the bin's relative error, Bendat & Piersol), else
``1 / |H_k|`` (relative error).

Parameters that must be ``> 0`` are fitted as ``log p`` (so their intervals are
``exp(log p +- z sigma)``, never negative), ``>= 0`` ones and delays linearly
within their bounds.  Several starts (the model's own initial estimates, then
seeded random perturbations) guard against local minima; the best is kept and
the result says how many starts reached it.

Covariance: ``C = s^2 (J^T J)^-1`` from the Jacobian ``J`` at the solution (in
the fitted coordinates), with ``s^2 = 1`` when the std of each bin is known
(``sigma = "absolute"``) and ``s^2 = RSS / (2N - p)`` otherwise
(``"scaled"``; then the interval uses Student's t with ``2N - p`` degrees of
freedom).  These intervals are only as good as the linearisation: where
parameters correlate strongly (a gain against a delay) it fails, and :func:`fit`
checks it by the profile likelihood (:mod:`strongarm.identify.profile`,
``profile="auto"``): the re-optimised residual at both linearised ends of every
free parameter, and the profile interval (found by root-finding) for each
parameter whose correlation exceeds 0.95 or whose linearised ends are off the
chi^2 threshold.  The bootstrap over segments
(:mod:`strongarm.identify.bootstrap`) is the other interval that does not rely on
the linearisation.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import least_squares
from scipy.stats import norm, t as student_t

from ..errors import InputError, ModelError
from .data import FrequencyData
from .fitcore import _LOG_BOUND, FitResult, Parameter, Transform, _residuals, weights_for
from .models import Model, check_reference
from .quality import nrmse, vaf_pct, whiteness

__all__ = ["Parameter", "FitResult", "fit", "weights_for", "Transform", "intervals"]


def _valid(model, p, w) -> bool:
    try:
        with np.errstate(all="ignore"):
            return bool(np.all(np.isfinite(model.response(p, w))))
    except ModelError:
        return False


def _perturb(rng, model, tr, theta0):
    th = theta0.copy()
    for k, i in enumerate(tr.free):
        d = model.params[i].domain
        if d == "pos":
            th[k] += rng.uniform(-1.0, 1.0) * math.log(3.0)
        elif d == "delay":
            th[k] = rng.uniform(0.0, model.params[i].hi)
        elif d == "nonneg":
            th[k] = abs(th[k]) * math.exp(rng.uniform(-1.0, 1.0) * math.log(3.0))
        else:
            th[k] = th[k] * (1 + 0.3 * rng.standard_normal())
    return np.clip(th, tr.lb, tr.ub)


def fit(model: Model, data: FrequencyData, fixed: dict | None = None, n_starts: int = 4, seed: int = 0,
        residual: str = "complex", starts: list | None = None, absolute: bool | None = None,
        n_samples: int | None = None, method: str = "dogbox", profile: str = "auto") -> FitResult:
    """Fit ``model`` to ``data`` (see the module docstring).

    Parameters
    ----------
    model : Model
    data : FrequencyData
    fixed : dict, optional
        ``{name: value}`` of parameters held at a value.
    n_starts : int
        Starts in total (the model's initial estimates first, then random perturbations of the best).
    seed : int
        Seed of the perturbations (results are reproducible).
    residual : str
        ``"complex"`` or ``"log"``.
    starts : list of arrays, optional
        Full parameter vectors to start from instead of the model's estimates.
    absolute : bool, optional
        Override whether the weights are absolute (known std) or relative.
    n_samples : int, optional
        Recorded for the result (time-series source).
    method : str
        :func:`scipy.optimize.least_squares` method with bounds: ``"dogbox"`` (default: it
        converges in far fewer evaluations than ``"trf"`` on the ill-conditioned valleys of
        the delay models) or ``"trf"``.
    profile : str
        ``"auto"`` (default): check every linearised interval by the profile likelihood and
        replace the doubtful ones by profile intervals; ``"always"``: profile intervals for
        every free parameter; ``"never"``: the Jacobian intervals only (see
        :mod:`strongarm.identify.profile`).  Skipped when the data are reproduced to rounding
        error.  A re-optimisation of the profile that ends below the fit's minimum by more
        than the interval threshold restarts the fit from there (once).
    """
    if profile not in ("auto", "always", "never"):
        raise InputError(f"must be auto, always or never, got {profile!r}", "--profile")
    r = _fit(model, data, fixed, n_starts, seed, residual, starts, absolute, n_samples, method)
    if profile == "never" or r.dof <= 0 or r.cost <= 1e-20 * max(float(np.sum(np.abs(r.weights * data.H) ** 2)),
                                                                  1e-300):
        return r
    from .profile import apply_profile, profile as _profile

    prof = _profile(r, mode=profile)
    if prof.lower_p is not None and prof.lower_by <= prof.threshold:
        # a lower point inside the interval's threshold: the estimate is within the confidence region of
        # that minimum, and the intervals (relative to the higher minimum) are wider, not narrower
        prof.notes.append(f"the profile found a residual {prof.lower_by:.4g} below the fit's minimum (less than the "
                          f"interval threshold {prof.threshold:.4g}): the minimum is not unique at this noise; the "
                          "intervals are relative to the reported fit, so they are conservative")
    elif prof.lower_p is not None:
        note = (f"the profile found a residual {prof.lower_by:.4g} below the first fit's minimum: refitted from "
                "there (the first fit was in a local minimum)")
        free_fixed = {k: v.value for k, v in r.parameters.items() if v.fixed}
        r = _fit(model, data, free_fixed, 1, seed, residual, [prof.lower_p], absolute, n_samples, method)
        r.notes.append(note)
        prof = _profile(r, mode=profile)
        if prof.lower_p is not None and prof.lower_by > prof.threshold:
            prof.notes.append(f"the profile again found a residual {prof.lower_by:.4g} below the refitted minimum: the "
                              "fit is not at its global minimum and the intervals are not reliable")
    return apply_profile(r, prof)


def _fit(model, data, fixed, n_starts, seed, residual, starts, absolute, n_samples, method) -> FitResult:
    """The fit with Jacobian intervals (:func:`fit` without the profile)."""
    if residual not in ("complex", "log"):
        raise InputError(f"must be complex or log, got {residual!r}", "--residual")
    if not (isinstance(n_starts, int) and n_starts >= 1):
        raise InputError(f"must be an integer >= 1, got {n_starts!r}", "--starts")
    fixed = dict(fixed or {})
    p_fixed = np.full(len(model.params), np.nan)
    for k, v in fixed.items():
        i = model.index(k)
        prm = model.params[i]
        v = float(v)
        if not math.isfinite(v):
            raise InputError(f"must be finite, got {v}", f"--fix {k}")
        if prm.domain == "pos" and v <= 0 or prm.domain in ("nonneg", "delay") and v < 0:
            raise InputError(f"must be {'> 0' if prm.domain == 'pos' else '>= 0'}, got {v:g}", f"--fix {k}")
        if prm.domain == "delay" and v > prm.hi:
            raise InputError(f"{v:g} s is above --delay-max {prm.hi:g} s", f"--fix {k}")
        p_fixed[i] = v / (model.scale[i] if model.scale is not None else 1.0)
    for k, why in model.required_fixed.items():
        if np.isnan(p_fixed[model.index(k)]):
            raise InputError(why, f"--fix {k}")
    n_free = int(np.isnan(p_fixed).sum())
    if n_free == 0:
        raise InputError("every parameter is fixed: nothing to fit", "--fix")
    if 2 * data.n_bins <= n_free:
        raise InputError(f"{data.n_bins} frequency bins (2 x {data.n_bins} real values) cannot determine "
                         f"{n_free} parameters of {model.name}", "DATA")
    if np.any(data.H == 0) and residual == "log":
        raise InputError("the log residual needs a non-zero response at every bin", "DATA")
    wt, how, abs_w = weights_for(data)
    if absolute is not None:
        abs_w = bool(absolute)
    tr = Transform(model, p_fixed)
    fun, jac = _residuals(model, tr, data, wt, residual)
    cand = [np.asarray(s, float) for s in (starts if starts is not None else model.starts(data, p_fixed))]
    notes: list[str] = list(data.notes)
    if model.reference is not None and cand:
        check_reference(model, cand[0], data.w)
    thetas = [tr.to_theta(c) for c in cand][: max(1, n_starts)]
    rng = np.random.default_rng(seed)
    n_extra = max(0, n_starts - len(thetas))
    kw = dict(method=method, jac=jac, bounds=(tr.lb, tr.ub), x_scale="jac", ftol=1e-10, xtol=1e-10, gtol=1e-10)

    def run(th0, budget):
        th0 = np.clip(th0, tr.lb, tr.ub)
        with np.errstate(all="ignore"):
            f0 = fun(th0)
        if not np.all(np.isfinite(f0)) or not _valid(model, tr.to_p(th0), data.w):
            return None
        try:
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                r = least_squares(fun, th0, max_nfev=budget, **kw)
        except np.linalg.LinAlgError:
            return None
        return r if np.isfinite(r.cost) else None

    # stage 1: every start with a short budget; stage 2: the best few polished to convergence
    short = 8 * (n_free + 1)
    floor = 1e-24 * max(float(np.sum(np.abs(wt * data.H) ** 2)), 1e-300)  # rounding level of the cost
    stage1 = []
    for th0 in thetas:
        r = run(th0, short)
        if r is not None:
            stage1.append(r)
            if 2 * r.cost <= floor:
                n_extra = 0
                break  # the data are reproduced to rounding error: no start can do better
    if not stage1:
        raise InputError(f"no start of {model.name} gives a finite response on the data; check the model and "
                         "the data's units", "--model")
    best0 = min(stage1, key=lambda r: r.cost)
    for _ in range(n_extra):
        r = run(_perturb(rng, model, tr, best0.x), short)
        if r is not None:
            stage1.append(r)
    stage1.sort(key=lambda r: r.cost)
    polished = []
    conv = [r.cost for r in stage1 if r.status > 0]
    best_conv = min(conv) if conv else np.inf
    for r in stage1[:3]:
        if r is not stage1[0] and r.cost > 10.0 * stage1[0].cost + 1e-300:
            continue  # far above the best after stage 1: not worth polishing
        if r.status == 0 and r.cost >= best_conv:
            polished.append(r)  # a converged start is already at least as good
            continue
        rp = r if r.status > 0 else run(r.x, 400 * (n_free + 1))
        polished.append(rp if rp is not None else r)
    best = min(polished, key=lambda r: r.cost)
    tol = 1e-6 * best.cost + 1e-20
    at_best = sum(1 for r in polished if r.cost <= best.cost + tol) + sum(
        1 for r in stage1[3:] if r.cost <= best.cost + tol)
    results = stage1
    if best.status == 0:
        notes.append(f"the optimiser stopped at its evaluation limit ({best.nfev}) before its tolerances: "
                     "the fit may not be converged")
    theta = best.x
    p = tr.to_p(theta)
    if model.reference is not None:
        check_reference(model, p, data.w)
    J = best.jac if not hasattr(best.jac, "toarray") else best.jac.toarray()
    params, corr, cov, cost, dof = intervals(model, tr, theta, J, best.fun, abs_w, notes)
    free_names = [model.names[i] for i in tr.free]
    Hm = model.response(p, data.w)
    wres = wt * (Hm - data.H)
    big = np.argwhere(np.triu(np.abs(np.nan_to_num(corr)) > 0.95, 1))
    if big.size:
        pairs = ", ".join(f"{free_names[a]}~{free_names[b]} ({corr[a, b]:+.3f})" for a, b in big[:4])
        notes.append(f"strongly correlated parameters: {pairs}; a linearised (Jacobian) interval is not reliable "
                     "there (the profile likelihood or, on time-series data, --bootstrap N gives intervals that do "
                     "not rest on the linearisation)")
    if abs_w and dof > 0 and cost / dof > 4.0:
        notes.append(f"chi^2/dof = {cost / dof:.3g} with the given std: the model does not explain the data to "
                     "within its noise (or the std is too small); the intervals are too narrow")
    if at_best < 2 and len(results) > 1:
        notes.append(f"only 1 of {len(results)} starts reached the best fit: there may be other minima")
    notes.append(f"weights: {how}; covariance {'absolute (known std)' if abs_w else 'scaled by the residual variance'}")
    wh = whiteness(wres)
    exact = cost <= 1e-20 * max(float(np.sum(np.abs(wt * data.H) ** 2)), 1e-300)
    if exact:
        notes.append("the model reproduces the data to rounding error (noise-free data?): the intervals "
                     "and the whiteness test say nothing")
    if not wh.white and not exact:
        notes.append(f"the residuals are correlated across frequency (Ljung-Box p = {wh.p_value:.2g}): a model "
                     "error, not only noise, remains")
    return FitResult(
        model=model.name, block=model.block, parameters=params, free=free_names,
        correlation=np.nan_to_num(corr), cost=cost, dof=dof, sigma="absolute" if abs_w else "scaled",
        residual=residual, vaf_pct=vaf_pct(data.H, Hm, wt), nrmse=nrmse(data.H, Hm, wt), whiteness=wh,
        n_bins=data.n_bins, n_samples=n_samples, starts=len(results), starts_at_best=int(at_best), notes=notes,
        data=data, H_fit=Hm, model_obj=model, p=p, theta=theta, cov_theta=cov, transform=tr, weights=wt,
    )


def intervals(model: Model, tr: "Transform", theta, J, e, abs_w: bool, notes: list):
    """Parameters with 95 % intervals from the Jacobian ``J`` of the residual ``e`` at ``theta``.

    ``abs_w``: the residual has unit variance (known std) — else the covariance is scaled by
    ``RSS / dof`` and the interval uses Student's t.  Notes on bounds, unidentified directions
    and dead parameters are appended to ``notes``.  Returns ``(parameters, correlation,
    covariance of theta, cost, dof)``; shared by the frequency-domain :func:`fit` and the
    time-domain refinement (:mod:`strongarm.identify.timefit`).
    """
    n_free = tr.free.size
    p = tr.to_p(theta)
    e = np.asarray(e, float)
    cost = float(np.sum(e**2))
    m = e.size
    dof = m - n_free
    if not np.all(np.isfinite(J)):
        J = np.nan_to_num(J, nan=0.0, posinf=0.0, neginf=0.0)
        notes.append("the Jacobian at the solution is not finite everywhere: the intervals are not reliable")
    names = model.names
    free_names = [names[i] for i in tr.free]
    s2 = 1.0 if abs_w else (cost / dof if dof > 0 else float("inf"))
    q = norm.ppf(0.975) if abs_w else student_t.ppf(0.975, max(dof, 1))
    # parameters the fit does not depend on at all (a reflex delay whose gain is 0) are left out of
    # the covariance of the others; parameters on a bound stay in it (their one-sided derivative):
    # holding them would make the others' intervals conditional on the bound, too narrow when the
    # bound parameter correlates with them (a reflex delay on 0 against the stiffness)
    cn_all = np.linalg.norm(J, axis=0)
    on_bound = np.zeros(n_free, bool)
    for k, i in enumerate(tr.free):
        prm = model.params[i]
        if prm.domain in ("nonneg", "delay"):
            on_bound[k] = p[i] <= 1e-9 * max(abs(p[i]), 1e-12) or (prm.domain == "delay" and p[i] >= prm.hi * (1 - 1e-9))
    dead = cn_all <= 1e-10 * max(float(cn_all.max()) if cn_all.size else 0.0, 1e-300)
    inner = ~dead
    cov = np.full((n_free, n_free), np.inf)
    ii = np.flatnonzero(inner)
    if ii.size:
        Ji = J[:, ii]
        cn = np.linalg.norm(Ji, axis=0)
        U, sv, Vt = np.linalg.svd(Ji / cn, full_matrices=False)
        rank_tol = sv.max() * max(Ji.shape) * np.finfo(float).eps * 1e3
        good = sv > rank_tol
        if good.all():
            ci = (Vt.T / sv**2) @ Vt / cn[:, None] / cn[None, :] * s2
            cov[np.ix_(ii, ii)] = ci
        if not good.all() or sv.min() < 1e-10 * sv.max():
            v = Vt[-1] / cn
            v = v / np.abs(v).max()
            combo = " ".join(f"{c:+.3g} {free_names[ii[k]]}" for k, c in enumerate(v) if abs(c) > 0.05)
            notes.append(f"not identifiable from these data: the direction ({combo}) changes the fit by almost "
                         f"nothing (condition number {sv.max() / max(sv.min(), 1e-300):.3g}); fix one of these "
                         "parameters or use richer data")
    for k in np.flatnonzero(dead):
        notes.append(f"{free_names[k]} does not affect the fit at the solution (another parameter switches its "
                     "term off): it is not identified, its interval is its whole domain")
    # one-sided intervals of the parameters on a bound: their marginal standard error (the others
    # free), or the conditional one (that parameter alone) where the joint covariance is singular
    sd_cond = np.where(cn_all > 0, np.sqrt(s2) / np.where(cn_all > 0, cn_all, 1.0), np.inf)
    with np.errstate(invalid="ignore"):
        sd_th = np.sqrt(np.maximum(np.diag(cov), 0.0))
        corr = cov / np.outer(sd_th, sd_th)
    corr[~np.isfinite(corr)] = 0.0
    scale = model.scale if model.scale is not None else np.ones(len(names))
    params: dict = {}
    k_free = {int(i): k for k, i in enumerate(tr.free)}
    for i, prm in enumerate(model.params):
        val = float(p[i] * scale[i])
        if i not in k_free:
            params[prm.name] = Parameter(prm.name, val, (val, val), 0.0, prm.unit, fixed=True, interval="fixed")
            continue
        k = k_free[i]
        hi_dom = prm.hi if prm.domain == "delay" else math.inf
        if dead[k]:
            params[prm.name] = Parameter(prm.name, val, (0.0 if prm.domain != "real" else -math.inf, hi_dom),
                                         math.inf, prm.unit, at_bound=bool(on_bound[k]), interval="not identified")
            continue
        if on_bound[k]:
            joint = bool(np.isfinite(sd_th[k]))
            sd = sd_th[k] if joint else sd_cond[k]
            at_lo = p[i] <= prm.hi / 2
            lo, hi = (0.0, min(q * sd, hi_dom)) if at_lo else (max(prm.hi - q * sd, 0.0), prm.hi)
            notes.append(f"{prm.name} = {val:.6g} is on a bound of its domain: its interval is one-sided ("
                         + ("the marginal standard error, the others free; their intervals allow for it)" if joint
                            else "the conditional standard error, the others held: the joint covariance is "
                            "singular)"))
            params[prm.name] = Parameter(prm.name, val, (float(lo * scale[i]), float(hi * scale[i])),
                                         float(sd * scale[i]), prm.unit, at_bound=True, interval="one-sided")
            continue
        sd = sd_th[k]
        if prm.domain == "pos":
            lo = math.exp(theta[k] - q * sd) if np.isfinite(sd) else 0.0
            hi = math.exp(min(theta[k] + q * sd, _LOG_BOUND)) if np.isfinite(sd) else math.inf
            params[prm.name] = Parameter(prm.name, val, (lo * scale[i], hi * scale[i]), float(val * sd), prm.unit,
                                         interval="jacobian (log)")
            continue
        lo, hi = (p[i] - q * sd) * scale[i], (p[i] + q * sd) * scale[i]
        if prm.domain in ("nonneg", "delay"):
            lo = max(lo, 0.0)
            hi = min(hi, hi_dom)
        params[prm.name] = Parameter(prm.name, val, (float(lo), float(hi)), float(sd * scale[i]), prm.unit)
    return params, corr, cov, cost, dof
