"""Profile-likelihood intervals: where the re-optimised residual stays within a chi^2 quantile.

The Jacobian intervals of :mod:`strongarm.identify.fit` assume the residual is
quadratic in the fitted coordinates over the whole interval.  Where parameters
trade against each other non-linearly (a reflex gain against its delay, the
servo-reflex arm's ``K`` against ``Gp``) that fails and the linearised interval
can miss the truth.  The profile of a free parameter ``p_k`` is

    chi2_k(v) = min over the other free parameters of  sum_i e_i^2   with p_k = v

(the weighted residual of the fit, re-optimised with ``p_k`` held at ``v``;
Venzon & Moolgavkar 1988; Bates & Watts 1988, ch. 6).  Its 95 % interval is the
connected set around the estimate where

    chi2_k(v) - chi2_min <= q^2 s^2,

``q^2 = 3.841`` (the chi^2(1) 95 % quantile) and ``s^2 = 1`` when the weights
are absolute (the std of each bin known), else ``q^2 = t_{0.975, dof}^2`` (the
F(1, dof) quantile) and ``s^2 = RSS / dof`` the estimated noise variance: the
same ``q`` and ``s^2`` as the Jacobian interval, so for a model linear in its
parameters the two agree.  A parameter fitted in log space is profiled in its
own value (the others are re-optimised in their fitted coordinates).

Each end is bracketed outward from the linearised end (the first
re-optimisation is there, and its ``Delta chi^2`` says how good the
linearisation is), the step grown from the local quadratic model, and found by
:func:`scipy.optimize.brentq` to ``XTOL_REL`` of its distance from the estimate
(in ``log v`` for a log-space parameter).  Every re-optimisation is warm-started
from the nearest point already re-optimised, shifted along the parameter's
column of the covariance.  A profile still inside the threshold at a bound of
the parameter's domain (``0`` of a non-negative parameter, a delay's
``[0, delay_max]``) gives a one-sided interval ending at that bound; one still
inside after ``MAX_WIDEN`` widenings is not bounded by the data on that side and
ends at the domain's end (``0`` or ``+-inf``).  Both are said in the notes.

The interval is the connected piece around the estimate: a second basin of the
residual beyond a crossing is not searched for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import brentq, least_squares
from scipy.stats import chi2 as chi2_dist, t as student_t

from ..errors import InputError, ModelError
from .fitcore import _LOG_BOUND, FitResult, Parameter, Transform, _residuals

__all__ = ["ProfileEnd", "ProfileInterval", "ProfileResult", "profile", "apply_profile", "doubtful",
           "XTOL_REL", "CORR_DOUBT", "DCHI2_DOUBT", "MODES"]

#: each end is located to this fraction of its distance from the estimate (brentq's xtol)
XTOL_REL = 1e-4
#: widenings of the bracket (each x1.5 .. x4, so at least 57 times the linearised half-width) before
#: an end is declared not bounded by the data
MAX_WIDEN = 10
#: evaluation budget of each re-optimisation, per re-optimised parameter (one that stops there is
#: counted and said: its residual is too high, the interval may be too narrow)
MAX_NFEV = 50
#: tolerances of each re-optimisation (least_squares ftol, xtol, gtol): the cost to ~1e-9 of itself,
#: far below the threshold's XTOL_REL share when the residual is at its noise level
INNER_TOL = 1e-9
#: brentq iterations per end (at XTOL_REL it needs about 10)
MAX_ROOT_ITER = 40
#: ``auto``: profile a parameter whose correlation with another exceeds this ...
CORR_DOUBT = 0.95
#: ... or whose linearised end has a ``Delta chi^2`` outside ``[q^2 / DCHI2_DOUBT, q^2 DCHI2_DOUBT]``
DCHI2_DOUBT = 1.25
#: ``profile=`` of :func:`profile` and :func:`strongarm.identify.fit.fit`
MODES = ("auto", "always", "never")


@dataclass(frozen=True)
class ProfileEnd:
    """One end of an interval checked or found by the profile.

    Attributes
    ----------
    value : float
        The end, in the parameter's reported unit (``0``, ``+-inf`` where not bounded).
    kind : str
        ``"root"`` (the profile crosses the threshold there, found by brentq), ``"bound"``
        (the profile is inside the threshold at a bound of the domain: one-sided),
        ``"unbounded"`` (still inside after the widest bracket tried: not bounded by the data)
        ``"validity"`` (inside the threshold up to where the model has no finite response: one-sided)
        or ``"linear"`` (the Jacobian end, kept: its ``Delta chi^2`` confirmed it).
    linear : float
        The linearised end on this side (reported unit; nan when there is none).
    dchi2_linear : float
        ``(chi2_k(linear end) - chi2_min) / s^2``: ``q^2`` where the linearisation holds
        (nan when there is no linearised end).
    """

    value: float
    kind: str
    linear: float
    dchi2_linear: float


@dataclass(frozen=True)
class ProfileInterval:
    """The profile of one free parameter.

    Attributes
    ----------
    name : str
    value : float
        The estimate (reported unit).
    lo, hi : ProfileEnd
    refits : int
        Re-optimisations of the other parameters spent on it.
    nfev : int
        Residual evaluations of those re-optimisations.
    unconverged : int
        Re-optimisations that stopped at their evaluation limit.
    """

    name: str
    value: float
    lo: ProfileEnd
    hi: ProfileEnd
    refits: int
    nfev: int
    unconverged: int = 0

    @property
    def ci95(self) -> tuple:
        return (self.lo.value, self.hi.value)

    @property
    def method(self) -> str:
        """``"profile"``, ``"profile (one-sided)"`` or ``"jacobian (profile-checked)"``."""
        if self.lo.kind == "linear" and self.hi.kind == "linear":
            return "jacobian (profile-checked)"
        return "profile" if self.lo.kind in ("root", "linear") and self.hi.kind in ("root", "linear") \
            else "profile (one-sided)"


@dataclass
class ProfileResult:
    """Profiles of the free parameters of a fit.

    Attributes
    ----------
    intervals : dict of str -> ProfileInterval
    mode : str
        ``"auto"`` (every linearised end checked; the doubtful parameters profiled) or ``"always"``.
    threshold : float
        ``q^2 s^2``: the rise of ``sum e^2`` that bounds the intervals.
    q2 : float
        ``q^2`` (3.841 with absolute weights, ``t_{0.975, dof}^2`` scaled).
    s2 : float
        The noise variance the threshold is scaled by (1 with absolute weights).
    refits, nfev : int
        Totals.
    lower_p : numpy.ndarray or None
        The full parameter vector of a re-optimisation that ended below the fit's minimum
        (the fit was not at its global minimum), else None.
    lower_by : float
        How far below (``sum e^2``).
    notes : list of str
    """

    intervals: dict
    mode: str
    threshold: float
    q2: float
    s2: float
    refits: int
    nfev: int
    lower_p: np.ndarray | None = None
    lower_by: float = 0.0
    notes: list = field(default_factory=list)


class _Profiler:
    """The profile of the free parameter ``k`` (index in the fitted coordinates) of ``result``."""

    def __init__(self, result: FitResult, k: int, threshold: float):
        self.r = result
        self.tr: Transform = result.transform
        self.model = result.model_obj
        self.i = int(self.tr.free[k])
        self.prm = self.model.params[self.i]
        self.log = bool(self.tr.log[k])
        self.others = np.array([j for j in range(self.tr.free.size) if j != k], int)
        self.chi2_min = float(result.cost)
        self.threshold = threshold
        self.refits = self.nfev = self.unconverged = 0
        self.lowest = (0.0, None)  # (chi2 - chi2_min, full p) of the lowest point found
        # warm start: d theta_others / d theta_k along the joint covariance (zero where it is singular)
        C = result.cov_theta
        slope = np.zeros(self.others.size)
        if C is not None and math.isfinite(C[k, k]) and C[k, k] > 0 and np.all(np.isfinite(C[self.others, k])):
            slope = C[self.others, k] / C[k, k]
        self.slope = slope
        theta = np.asarray(result.theta, float)
        self.u_hat = float(theta[k])  # the fitted coordinate: log v (log space) or v, the root-finding variable
        self.points = [(self.u_hat, theta[self.others])]
        self.cache = {self.u_hat: -threshold}

    def v(self, u: float) -> float:
        return math.exp(u) if self.log else float(u)

    def u(self, v: float) -> float:
        return math.log(v) if self.log else float(v)

    def g(self, u: float) -> float:
        """``chi2_k(v(u)) - chi2_min - threshold``; ``+inf`` where the model has no finite response."""
        u = float(u)
        if u in self.cache:
            return self.cache[u]
        p_fixed = self.tr.p_fixed.copy()
        p_fixed[self.i] = self.v(u)
        tr2 = Transform(self.model, p_fixed)
        fun, jac = _residuals(self.model, tr2, self.r.data, self.r.weights, self.r.residual)
        u_near, th_near = min(self.points, key=lambda pt: abs(pt[0] - u))
        th0 = np.clip(th_near + self.slope * (u - u_near), tr2.lb, tr2.ub)
        self.refits += 1
        with np.errstate(all="ignore"):
            if self.others.size == 0:
                e, x = fun(np.zeros(0)), th0
                self.nfev += 1
                c = float(np.sum(e**2))
            else:
                if not np.all(np.isfinite(fun(th0))):
                    th0 = np.clip(th_near, tr2.lb, tr2.ub)
                try:
                    sol = least_squares(fun, th0, jac=jac, bounds=(tr2.lb, tr2.ub), method="dogbox", x_scale="jac",
                                        ftol=INNER_TOL, xtol=INNER_TOL, gtol=INNER_TOL,
                                        max_nfev=MAX_NFEV * (self.others.size + 1))
                except (np.linalg.LinAlgError, ModelError):
                    self.cache[u] = math.inf
                    return math.inf
                self.nfev += int(sol.nfev)
                self.unconverged += int(sol.status == 0)
                x, c = sol.x, float(2.0 * sol.cost)
        # fun returns 1e6 x the data's scale where the model has no finite response
        if not math.isfinite(c) or c >= 1e11 * max(self.chi2_min, self.threshold):
            self.cache[u] = math.inf
            return math.inf
        self.points.append((u, x))
        if c - self.chi2_min < self.lowest[0]:
            self.lowest = (c - self.chi2_min, tr2.to_p(x))
        self.cache[u] = c - self.chi2_min - self.threshold
        return self.cache[u]

    def domain(self, side: int) -> tuple[float, bool]:
        """``(u at the domain's end on side, whether that end is a closed bound of the parameter)``."""
        if self.log:
            return side * _LOG_BOUND, False
        if self.prm.domain in ("nonneg", "delay") and side < 0:
            return 0.0, True
        if self.prm.domain == "delay":
            return float(self.prm.hi), True
        return side * math.inf, False

    def linear_dchi2(self, linear_v: float) -> float:
        """``Delta chi^2`` (unscaled) at the linearised end ``linear_v`` (nan when there is none)."""
        if not math.isfinite(linear_v) or (self.log and linear_v <= 0):
            return math.nan
        return self.g(self.u(linear_v)) + self.threshold

    def end(self, side: int, linear_v: float) -> tuple[float, str]:
        """``(v_end, kind)`` of the profile interval on ``side`` (-1 or +1); see the module docstring."""
        u_dom, closed = self.domain(side)
        u_hat = self.u_hat
        if closed and abs(u_hat - u_dom) <= 1e-12 * max(abs(u_dom), 1e-12):
            return self.v(u_dom), "bound"  # on the bound already: one-sided
        if math.isfinite(linear_v) and (linear_v - self.v(u_hat)) * side > 0 and (not self.log or linear_v > 0):
            d = abs(self.u(linear_v) - u_hat)
        else:  # no linearised end (singular covariance): start from a tenth of the value (or of a unit)
            d = 0.1 if self.log else 0.1 * abs(u_hat) if u_hat != 0 else 1e-3
        u_in = u_hat
        for _ in range(MAX_WIDEN + 1):
            u_out = u_hat + side * d
            at_dom = (u_out - u_dom) * side >= 0
            if at_dom:
                u_out = u_dom
            g_out = self.g(u_out)
            if g_out > 0:
                if not math.isfinite(g_out):  # no finite response there: find where it is finite and outside
                    a, b = u_in, u_out
                    for _ in range(60):
                        mid = 0.5 * (a + b)
                        gm = self.g(mid)
                        if gm > 0 and math.isfinite(gm):
                            u_out = mid
                            break
                        a, b = (a, mid) if gm > 0 else (mid, b)
                        if gm <= 0:
                            u_in = mid
                    else:  # inside the threshold up to the edge of the model's validity
                        return self.v(u_in), "validity"
                xtol = XTOL_REL * abs(u_out - u_hat)
                u_end = brentq(self.g, u_in, u_out, xtol=xtol, rtol=4 * np.finfo(float).eps, maxiter=MAX_ROOT_ITER,
                               disp=False)
                return self.v(u_end), "root"
            if at_dom:
                return (self.v(u_dom), "bound") if closed else (self._open_end(side), "unbounded")
            # grow from the local quadratic model (Delta chi^2 ~ (u - u_hat)^2), x1.5 .. x4
            rise = g_out + self.threshold
            grow = 1.1 * math.sqrt(self.threshold / rise) if rise > 0 else 4.0
            u_in = u_out
            d *= min(4.0, max(1.5, grow))
        return self._open_end(side), "unbounded"

    def _open_end(self, side: int) -> float:
        return (0.0 if self.log else -math.inf) if side < 0 else math.inf


def _threshold(result: FitResult, level: float) -> tuple[float, float]:
    """``(q^2, s^2)`` of the interval (see the module docstring)."""
    if result.sigma == "absolute":
        return float(chi2_dist.ppf(level, 1)), 1.0
    if result.dof <= 0:
        raise InputError("no degrees of freedom are left to estimate the noise variance", "profile")
    return float(student_t.ppf(0.5 + level / 2, result.dof) ** 2), float(result.cost / result.dof)


def doubtful(result: FitResult, corr: float = CORR_DOUBT) -> list:
    """Free parameters whose linearised interval is doubtful on its face: correlated beyond ``corr``
    with another free parameter, on a bound of the domain, or without a finite standard error."""
    C = np.abs(np.nan_to_num(result.correlation))
    out = []
    for k, name in enumerate(result.free):
        P = result.parameters[name]
        if P.interval == "not identified":
            continue
        c = np.delete(C[k], k) if C.size else np.zeros(0)
        if (c.size and c.max() > corr) or P.at_bound or not (math.isfinite(P.std) and P.std > 0):
            out.append(name)
    return out


def profile(result: FitResult, names=None, mode: str = "always", level: float = 0.95) -> ProfileResult:
    """Profiles of the free parameters ``names`` of ``result`` (every identified free one by default).

    ``mode="always"``: the profile interval of each.  ``mode="auto"``: the profile at both
    linearised ends of each; a parameter keeps its Jacobian interval (end kind ``"linear"``) when
    both ``Delta chi^2`` are within ``[q^2 / DCHI2_DOUBT, q^2 DCHI2_DOUBT]`` and it is not
    :func:`doubtful`, else it is profiled.  See the module docstring.
    """
    if mode not in ("auto", "always"):
        raise InputError(f"must be auto or always, got {mode!r}", "profile")
    if result.transform is None or result.data is None or result.theta is None:
        raise InputError("the profile needs the fit's data and fitted coordinates (a result of fit)", "profile")
    if result.residual not in ("complex", "log"):
        raise InputError(f"is implemented for the frequency-domain fit, not for a {result.residual!r} residual",
                         "profile")
    if not 0.0 < level < 1.0:
        raise InputError(f"must be in (0, 1), got {level!r}", "level")
    q2, s2 = _threshold(result, level)
    threshold = q2 * s2
    free = list(result.free)
    names = free if names is None else list(names)
    sus = set(doubtful(result))
    scale = result.model_obj.scale
    out, notes = {}, []
    refits = nfev = 0
    lowest = (0.0, None)
    for name in names:
        if name not in free:
            raise InputError(f"is not a free parameter of the fit (free: {', '.join(free)})", f"profile {name}")
        P: Parameter = result.parameters[name]
        if P.interval == "not identified":
            continue
        pr = _Profiler(result, free.index(name), threshold)
        sc = float(scale[pr.i]) if scale is not None else 1.0
        lin = [P.ci95[0] / sc, P.ci95[1] / sc]
        if P.interval == "one-sided":  # the side on the bound has no linearised end (as in fit.intervals)
            lin[0 if pr.v(pr.u_hat) <= pr.prm.hi / 2 else 1] = math.nan
        if not (math.isfinite(P.std) and P.std > 0):
            lin = [math.nan, math.nan]
        dlin = [pr.linear_dchi2(x) for x in lin]
        confirmed = all(math.isfinite(x) and q2 / DCHI2_DOUBT <= x / s2 <= q2 * DCHI2_DOUBT for x in dlin)
        ends = []
        for side, lv, dl in ((-1, lin[0], dlin[0]), (+1, lin[1], dlin[1])):
            if mode == "auto" and confirmed and name not in sus:
                v, kind = lv, "linear"
            else:
                v, kind = pr.end(side, lv)
            ends.append(ProfileEnd(float(v * sc) if math.isfinite(v) else float(v), kind,
                                   float(lv * sc) if math.isfinite(lv) else math.nan,
                                   float(dl / s2) if math.isfinite(dl) else math.nan))
        out[name] = ProfileInterval(name, P.value, ends[0], ends[1], pr.refits, pr.nfev, pr.unconverged)
        refits += pr.refits
        nfev += pr.nfev
        if pr.unconverged:
            notes.append(f"{pr.unconverged} of the {pr.refits} re-optimisations of the profile of {name} stopped at "
                         "their evaluation limit: its interval may be too narrow")
        if pr.lowest[1] is not None and pr.lowest[0] < lowest[0]:
            lowest = pr.lowest
    lower_p, lower_by = None, 0.0
    if lowest[1] is not None and -lowest[0] > 1e-6 * threshold + 1e-9 * result.cost:
        lower_p, lower_by = lowest[1], float(-lowest[0])
    return ProfileResult(out, mode, threshold, q2, s2, refits, nfev, lower_p, lower_by, notes)


def apply_profile(result: FitResult, prof: ProfileResult) -> FitResult:
    """``result`` with the intervals of ``prof`` and notes saying which kind each interval is."""
    params = dict(result.parameters)
    by_kind: dict = {}
    one_sided = []
    for name, iv in prof.intervals.items():
        P = params[name]
        kind = iv.method
        if kind == "jacobian (profile-checked)":  # the Jacobian interval is kept: say it was checked
            checked = P.interval[:-1] + ", profile-checked)" if P.interval.endswith(")") \
                else P.interval + " (profile-checked)"
            params[name] = replace(P, interval=checked)
        else:
            params[name] = Parameter(P.name, P.value, iv.ci95, P.std, P.unit, P.fixed, P.at_bound, kind)
        d = ", ".join(f"{e.dchi2_linear:.3g}" for e in (iv.lo, iv.hi) if math.isfinite(e.dchi2_linear))
        by_kind.setdefault(kind.split(" (one-sided)")[0], []).append(f"{name}" + (f" ({d})" if d else ""))
        for lab, e in (("lower", iv.lo), ("upper", iv.hi)):
            if e.kind == "bound":
                one_sided.append(f"{name}: its {lab} end is the bound {e.value:.6g} of its domain (the profile stays "
                                 "within the threshold up to it)")
            elif e.kind == "validity":
                one_sided.append(f"{name}: its {lab} end {e.value:.6g} is where the model stops having a finite "
                                 "response (the profile stays within the threshold up to it)")
            elif e.kind == "unbounded":
                one_sided.append(f"{name}: its {lab} end is not bounded by the data (the profile stays within the "
                                 "threshold as far as it was searched)")
    notes = list(result.notes)
    lvl = f"sum e^2 {prof.q2:.4g}" + (" s^2" if result.sigma != "absolute" else "") + " above its minimum"
    if "profile" in by_kind:
        notes.append(f"intervals: profile likelihood for {', '.join(by_kind['profile'])} — the others re-optimised, "
                     f"each end where {lvl}, by brentq to {XTOL_REL:g} of its distance from the estimate (in "
                     f"brackets: Delta chi^2 at the linearised ends, {prof.q2:.3g} where the linearisation holds)")
    if "jacobian (profile-checked)" in by_kind:
        notes.append(f"intervals: Jacobian (linearised) for {', '.join(by_kind['jacobian (profile-checked)'])} — "
                     f"checked by the profile: Delta chi^2 at both ends within x{DCHI2_DOUBT:g} of {prof.q2:.3g}")
    notes.extend(f"one-sided interval: {s}" for s in one_sided)
    notes.extend(prof.notes)
    rest = [n for n in result.free if n not in prof.intervals and result.parameters[n].interval != "not identified"]
    if rest:
        notes.append("intervals: Jacobian (linearised, not checked by the profile) for " + ", ".join(rest))
    return replace(result, parameters=params, notes=notes, profile=prof)
