"""The core of a frequency-response fit: its result, its coordinates and its residual.

:class:`Parameter` and :class:`FitResult` (what :func:`strongarm.identify.fit.fit` returns),
:class:`Transform` (the fit's coordinates: free parameters, log space where positive),
:func:`weights_for` and :func:`_residuals` (the weighted residual and its Jacobian).  Both the fit
(:mod:`strongarm.identify.fit`) and the profile likelihood (:mod:`strongarm.identify.profile`)
build on them; this module imports neither.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ModelError
from .data import FrequencyData
from .models import Model
from .quality import Whiteness

_LOG_BOUND = 690.0

#: How the notes that describe a result's intervals begin (the Jacobian's, the profile's, the
#: bootstrap's); a method that replaces the intervals drops them (:func:`without_interval_notes`).
INTERVAL_NOTES = ("intervals: ", "one-sided interval: ")


def without_interval_notes(notes) -> list:
    """``notes`` without those describing intervals (:data:`INTERVAL_NOTES`)."""
    return [n for n in notes if not n.startswith(INTERVAL_NOTES)]


@dataclass(frozen=True)
class Parameter:
    """A fitted (or fixed) parameter.

    Attributes
    ----------
    name : str
        Config key in the model's block.
    value : float
    ci95 : tuple of float
        95 % interval ``(lo, hi)``; ``(value, value)`` when fixed.
    std : float
        Standard error (delta method for log-space parameters); 0 when fixed.
    unit : str
    fixed : bool
    at_bound : bool
        The estimate sits on a bound of its domain (the interval is then one-sided at best).
    interval : str
        How ``ci95`` was obtained: ``"jacobian"``, ``"jacobian (log)"``, ``"one-sided"`` (Jacobian, on a
        bound), ``"not identified"``, ``"profile"``, ``"profile (one-sided)"``,
        ``"jacobian (profile-checked)"`` (:mod:`strongarm.identify.profile`), ``"bootstrap"`` or
        ``"fixed"``.
    """

    name: str
    value: float
    ci95: tuple
    std: float
    unit: str
    fixed: bool = False
    at_bound: bool = False
    interval: str = "jacobian"


@dataclass
class FitResult:
    """The outcome of :func:`fit`.

    Attributes
    ----------
    model : str
        The model's name (``human.flesh_muscle``, ``tf:1/3``).
    block : str
        Config table of the parameters.
    parameters : dict of str -> Parameter
        Every parameter, fixed ones included, in the model's order.
    free : list of str
        The fitted ones.
    correlation : numpy.ndarray
        Correlation matrix of the free parameters (fitted coordinates).
    cost : float
        ``sum e^2`` at the solution.
    dof : int
        ``2 n_bins - len(free)``.
    sigma : str
        ``"absolute"`` or ``"scaled"`` (see the module docstring).
    residual : str
        ``"complex"`` or ``"log"``.
    vaf_pct, nrmse : float
        On the frequency response, weighted as in the fit.
    whiteness : Whiteness
        Of the weighted residual across bins.
    n_bins : int
    n_samples : int or None
        Samples of the time series the response came from.
    starts, starts_at_best : int
        Starts run, and how many ended at the best cost.
    notes : list of str
    profile : ProfileResult or None
        The profile-likelihood check of the intervals (:mod:`strongarm.identify.profile`), when run.
    """

    model: str
    block: str
    parameters: dict
    free: list
    correlation: np.ndarray
    cost: float
    dof: int
    sigma: str
    residual: str
    vaf_pct: float
    nrmse: float
    whiteness: Whiteness
    n_bins: int
    n_samples: int | None
    starts: int
    starts_at_best: int
    notes: list = field(default_factory=list)
    data: FrequencyData | None = None
    H_fit: np.ndarray | None = None
    model_obj: Model | None = None
    p: np.ndarray | None = None
    theta: np.ndarray | None = None
    cov_theta: np.ndarray | None = None
    transform: "Transform | None" = None
    weights: np.ndarray | None = None
    time_vaf_pct: float | None = None
    time_nrmse: float | None = None
    profile: object | None = None

    def values(self) -> dict:
        """``{name: value}`` of every parameter."""
        return {k: v.value for k, v in self.parameters.items()}

    def response(self, w) -> np.ndarray:
        """The fitted model at ``w`` (rad/s)."""
        return self.model_obj.response(self.p, np.asarray(w, float))

    @property
    def delay_s(self) -> dict:
        """Fitted delays (s), by name."""
        return {k: v.value for k, v in self.parameters.items()
                if self.model_obj.params[self.model_obj.index(k)].domain == "delay" and not v.fixed}

    @property
    def order(self) -> tuple | None:
        o = self.model_obj.options
        return (o["nz"], o["np"]) if "nz" in o else None

    def band(self, w, n: int = 300, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Pointwise 95 % band of ``|H|`` and phase (deg) at ``w`` from the parameter covariance.

        Samples the fitted coordinates from ``N(theta, C)`` (``n`` draws), so it says what the
        linearised intervals say (parameters on a bound or not identified are held at their
        value); returns ``(mag_lo, mag_hi, phase_lo, phase_hi)``.
        """
        w = np.asarray(w, float)
        rng = np.random.default_rng(seed)
        C = self.cov_theta
        if C is None or C.size == 0 or not np.isfinite(C).any():
            H = self.response(w)
            return np.abs(H), np.abs(H), np.rad2deg(np.angle(H)), np.rad2deg(np.angle(H))
        # parameters without a finite variance (on a bound, not identified) are held at their value
        ok = np.isfinite(np.diag(C))
        C = np.where(np.outer(ok, ok), np.nan_to_num(C, nan=0.0, posinf=0.0, neginf=0.0), 0.0)
        L = _psd_sqrt(C)
        H0 = self.response(w)
        mags, phs = [], []
        for _ in range(n):
            th = self.theta + L @ rng.standard_normal(self.theta.size)
            th = np.clip(th, self.transform.lb, self.transform.ub)
            H = self.model_obj.response(self.transform.to_p(th), w)
            mags.append(np.abs(H))
            phs.append(np.rad2deg(np.angle(H / H0)))
        mags, phs = np.array(mags), np.array(phs)
        ph0 = np.rad2deg(np.unwrap(np.angle(H0)))
        return (np.percentile(mags, 2.5, axis=0), np.percentile(mags, 97.5, axis=0),
                ph0 + np.percentile(phs, 2.5, axis=0), ph0 + np.percentile(phs, 97.5, axis=0))


def _psd_sqrt(C):
    vals, vecs = np.linalg.eigh((C + C.T) / 2)
    return vecs * np.sqrt(np.maximum(vals, 0.0))


class Transform:
    """Between the full parameter vector ``p`` and the fitted coordinates ``theta`` (free, log where positive)."""

    def __init__(self, model: Model, p_fixed: np.ndarray):
        self.model = model
        self.p_fixed = np.asarray(p_fixed, float)
        self.free = np.flatnonzero(np.isnan(self.p_fixed))
        doms = [model.params[i].domain for i in self.free]
        self.log = np.array([d == "pos" for d in doms], bool)
        lb, ub = [], []
        for i, d in zip(self.free, doms):
            prm = model.params[i]
            if d == "pos":
                lb.append(-_LOG_BOUND)
                ub.append(_LOG_BOUND)
            elif d in ("nonneg", "delay"):
                lb.append(0.0)
                ub.append(prm.hi)
            else:
                lb.append(-np.inf)
                ub.append(np.inf)
        self.lb, self.ub = np.array(lb), np.array(ub)

    def to_p(self, theta) -> np.ndarray:
        p = self.p_fixed.copy()
        th = np.asarray(theta, float)
        p[self.free] = np.where(self.log, np.exp(np.where(self.log, th, 0.0)), th)
        return p

    def to_theta(self, p) -> np.ndarray:
        v = np.asarray(p, float)[self.free]
        with np.errstate(divide="ignore"):
            th = np.where(self.log, np.log(np.where(self.log, np.maximum(v, 1e-300), 1.0)), v)
        return np.clip(th, self.lb, self.ub)

    def dp_dtheta(self, theta) -> np.ndarray:
        th = np.asarray(theta, float)
        return np.where(self.log, np.exp(np.where(self.log, th, 0.0)), 1.0)


def weights_for(data: FrequencyData) -> tuple[np.ndarray, str, bool]:
    """``(w_k, how, absolute)``: the fit weights of each bin (see the module docstring)."""
    H = data.H
    absH = np.maximum(np.abs(H), 1e-300)
    if data.std is not None:
        absolute = data.segments is None  # a user's std is taken as known; one estimated from segments is not
        how = "1/std of each bin" + ("" if absolute else " (estimated from the segments)")
        return math.sqrt(2.0) / data.std, how, absolute
    if data.coherence is not None:
        g2 = np.clip(data.coherence, 1e-6, 0.999)
        return 1.0 / (absH * np.sqrt((1 - g2) / g2)), "relative error from the coherence", False
    return 1.0 / absH, "relative (1/|H|)", False


def _residuals(model, tr, data, wt, kind):
    w, H = data.w, data.H
    jac_model = model.jacobian
    if kind == "log":
        wl = wt * np.abs(H)

    big = None

    def fun(th):
        nonlocal big
        try:
            Hm = model.response(tr.to_p(th), w)
        except ModelError:  # the block model refuses these values (e.g. a zero muscle impedance)
            Hm = None
        if Hm is None or not np.all(np.isfinite(Hm)):
            if big is None:
                big = 1e6 * np.sqrt(2.0 * H.size) * np.ones(2 * H.size)
            return big  # a step there is rejected by the trust region
        e = wt * (Hm - H) if kind == "complex" else wl * np.log(Hm / H)
        out = np.concatenate([e.real, e.imag])
        if big is None:
            big = np.full(out.size, 1e6 * max(1.0, float(np.abs(out).max())))
        return out

    if jac_model is None:
        return fun, "2-point"

    def jac(th):
        p = tr.to_p(th)
        Jc = jac_model(p, w)[:, tr.free] * tr.dp_dtheta(th)[None, :]
        if kind == "complex":
            Jc = wt[:, None] * Jc
        else:
            Jc = wl[:, None] * Jc / model.response(p, w)[:, None]
        out = np.vstack([Jc.real, Jc.imag])
        if not np.all(np.isfinite(out)):  # at a singular point of the model: no direction from there
            out = np.nan_to_num(out, nan=0.0, posinf=0.0, neginf=0.0)
        return out

    return fun, jac
