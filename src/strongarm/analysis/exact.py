"""Exact stability: closed-loop poles, root locus, stable parameter intervals, Routh.

The poles are the roots of the characteristic polynomial ``Delta`` of the
interconnection (:attr:`strongarm.system.CoupledSystem.force_characteristic`,
i.e. with position integrators that no force sees removed and reported).  The
roots are those of the companion matrix of the *scaled* polynomial
``Delta(rho t)`` (``rho`` the geometric mean root magnitude), polished by
Newton steps (:func:`strongarm._poly.roots`).

A parameter interval (e.g. ``compensator.Kh`` for Part II Fig. 11) is found
exactly when ``Delta`` is affine in the parameter ``p`` (checked numerically
on four values): ``Delta = a(s) + p b(s)`` has a root ``j w`` iff
``Im(a(jw) conj b(jw)) = 0`` (a real polynomial in ``w``) and then
``p = -a(jw)/b(jw)``; the ends of the interval are the nearest such ``p``
(and the ``p`` where the degree of ``Delta`` drops) on either side of the
configured value.  Otherwise the rightmost real part is followed outward in
geometric steps and each sign change is refined by Brent's method to a
relative tolerance of 1e-10.

A system is *stable* when every root of ``Delta`` (hidden ones included) has
``Re < -1e-9 max(1, |root|)``; the only exception is an exact position
integrator that no force sees, which is reported as a marginal mode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import brentq

from .. import _poly
from ..delay import QPoly
from ..errors import AnalysisError, NotSupportedError, StrongarmError
from ..system import CoupledSystem, divide_s

__all__ = [
    "STABILITY_TOL",
    "StabilityResult",
    "IntervalResult",
    "RootLocus",
    "RouthResult",
    "force_poles",
    "stability",
    "stable_interval",
    "root_locus",
    "routh",
    "parametric",
]

STABILITY_TOL = 1e-9
"""Relative margin: a root counts as stable when ``Re < -STABILITY_TOL * max(1, |root|)``."""


@dataclass(frozen=True)
class StabilityResult:
    """Closed-loop poles and the stability verdict.

    Attributes
    ----------
    stable : bool
        Every mode asymptotically stable (the position integrator excepted).
    rightmost_root : complex
        Rightmost root of the force loop.
    poles : numpy.ndarray
        Roots of the force-loop characteristic polynomial, sorted by real part (descending).
    hidden : list of complex
        Roots that no force map shows (cancelled); they still count for ``stable``.
    position_integrators : int
        Exact poles at ``s = 0`` hidden from every force (marginal position modes).
    method : str
    notes : list of str
    """

    stable: bool
    rightmost_root: complex
    poles: np.ndarray
    hidden: list = field(default_factory=list)
    position_integrators: int = 0
    method: str = "polynomial roots (scaled companion matrix, Newton-polished)"
    notes: list = field(default_factory=list)


def _is_stable_root(r: np.ndarray) -> np.ndarray:
    return r.real < -STABILITY_TOL * np.maximum(1.0, np.abs(r))


def _delay_free_poly(system: CoupledSystem, q: QPoly) -> np.ndarray:
    nonzero = {k: v for k, v in system.delays.items() if v > 0 and k in q.delay_names_used()}
    if nonzero:
        raise NotSupportedError(
            "the system has non-zero delays " + ", ".join(f"{k} = {v:g} s" for k, v in nonzero.items())
            + "; use the delay analysis (strongarm delays) for its roots",
            "delays",
        )
    return q.at_zero_delay()


def force_poles(system: CoupledSystem) -> np.ndarray:
    """Roots of the force-loop characteristic polynomial (delay-free systems)."""
    c = _delay_free_poly(system, system.force_characteristic)
    if _poly.degree(c) < 1:
        return np.zeros(0, complex)
    r = _poly.roots(c)
    return r[np.argsort(-r.real, kind="stable")]


def _hidden(system: CoupledSystem, roots: np.ndarray, tol: float = 1e-8) -> list[complex]:
    """Roots at which every force-map numerator vanishes too (cancelled modes).

    A system given only by its characteristic function (no blocks, no force
    maps: :class:`~strongarm.system.QuasiPolynomialSystem`) has nothing to
    cancel in, so none of its roots is hidden."""
    if not isinstance(system, CoupledSystem):
        return []
    k = system.hidden_integrators
    nums = []
    for o, i in system.force_maps:
        n = divide_s(system.diagram.numerator(o, i), k)
        nums.append(n.at_zero_delay() if n.names else n.principal)
    out = []
    for r in roots:
        hid = True
        for c in nums:
            if _poly.is_zero(c):
                continue
            scale = float(np.sum(np.abs(c) * np.abs(r) ** np.arange(len(c) - 1, -1, -1)))
            if abs(_poly.polyval(c, r)) > tol * scale:
                hid = False
                break
        if hid:
            out.append(complex(r))
    return out


def has_active_delays(system) -> bool:
    """Does the characteristic function carry a delay with a non-zero value?"""
    q = system.force_characteristic
    return any(system.delays.get(n, 0.0) > 0 for n in q.delay_names_used())


def stability(system) -> StabilityResult:
    """Poles and verdict of a coupled system.

    The position integrators that no force sees are excluded from the poles and
    reported in ``position_integrators`` and ``notes``; every other root of
    ``Delta`` counts, including modes cancelled in the force maps.  With
    non-zero delays the rightmost roots come from the spectral method of
    :func:`strongarm.analysis.delays.rightmost_roots` (Chebyshev collocation
    of the delay equation's generator, refined by Newton on ``Delta``).
    """
    if has_active_delays(system):
        return _stability_delayed(system)
    roots = force_poles(system)
    notes = list(system.cancellation_notes())
    if roots.size == 0:
        return StabilityResult(True, complex(-math.inf, 0.0), roots, [], system.hidden_integrators, notes=notes)
    hidden = _hidden(system, roots)
    stable = bool(np.all(_is_stable_root(roots)))
    if hidden:
        bad = [h for h in hidden if not _is_stable_root(np.array([h]))[0]]
        notes.append(
            f"{len(hidden)} mode(s) are cancelled in every force map (pole-zero cancellation between blocks) at "
            + ", ".join(f"{h.real:.4g}{h.imag:+.4g}j" for h in hidden[:6])
            + ("; they are unstable, so the system is internally unstable" if bad else "; they are stable")
        )
    return StabilityResult(
        stable=stable,
        rightmost_root=complex(roots[0]),
        poles=roots,
        hidden=hidden,
        position_integrators=system.hidden_integrators,
        notes=notes,
    )


def _stability_delayed(system) -> StabilityResult:
    from .delays import rightmost_roots

    q = system.force_characteristic
    r = rightmost_roots(q, {n: system.delays[n] for n in q.names})
    roots = np.asarray(r.roots, complex)
    roots = roots[np.argsort(-roots.real, kind="stable")]
    notes = list(system.cancellation_notes()) + [
        "delays: rightmost roots by Chebyshev collocation of the delay equation's generator, refined by "
        f"Newton on Delta (every root right of Re = {r.complete_right_of:.4g} is listed)"
    ]
    notes += [n for n in r.notes if n not in notes]
    stable = bool(r.stable)
    return StabilityResult(
        stable=stable,
        rightmost_root=complex(roots[0]) if roots.size else complex(-math.inf, 0.0),
        poles=roots,
        hidden=[],
        position_integrators=system.hidden_integrators,
        method="spectral discretisation of the delay equation + Newton (rightmost roots only)",
        notes=notes,
    )


# ----------------------------------------------------------- parameters
def parametric(cfg, path: str) -> Callable[[float], CoupledSystem]:
    """``p -> CoupledSystem`` with ``path`` set to ``p`` in the config.

    Raises :class:`~strongarm.errors.ConfigError` (naming ``path``) when it is not
    a scalar model parameter.
    """
    from ..config import build_system, param_domain

    param_domain(cfg, path)

    def make(p: float) -> CoupledSystem:
        return build_system(cfg.with_value(path, float(p)))

    return make


@dataclass(frozen=True)
class IntervalResult:
    """The interval of a parameter, containing its configured value, where a property holds.

    Attributes
    ----------
    parameter : str
    value : float
        The configured value.
    holds_at_value : bool
    range : tuple of (float or None, float or None) or None
        ``(lo, hi)``; ``None`` for an end that is unbounded; the whole range
        is ``None`` when the property fails at the configured value.
    crossing_frequency_rad_s : tuple of (float or None, float or None)
        Frequency at which the boundary is met at each end (``None`` if the
        end is a domain limit or unbounded).
    end_kind : tuple of str
        ``"crossing"``, ``"domain"``, ``"unbounded"`` or ``"degree_drop"`` for each end.
    closed : tuple of bool
        Whether each end belongs to the interval (a closed domain limit such as
        ``K_h >= 0``); crossings never do.
    method : str
    tolerance : float
        Relative accuracy of the ends.
    notes : list of str
    """

    parameter: str
    value: float
    holds_at_value: bool
    range: tuple | None
    crossing_frequency_rad_s: tuple = (None, None)
    end_kind: tuple = ("", "")
    closed: tuple = (False, False)
    method: str = ""
    tolerance: float = 1e-10
    notes: list = field(default_factory=list)

    @classmethod
    def from_ends(cls, path, p0, ends, lo_open, method, tol, notes, unbounded_note) -> "IntervalResult":
        """From ``[(lo, w_lo, kind_lo), (hi, w_hi, kind_hi)]``, with a note for each kind of end."""
        notes = list(notes)
        for (_, _, kind), side in zip(ends, ("lower", "upper")):
            if kind == "searched":
                notes.append(f"the {side} end is as far as the search went; the parameter's domain limit is "
                             "open (excluded), so it was not evaluated there and the interval may extend further")
            elif kind == "search_limit":
                notes.append(f"the {side} end is where the search had to stop (the analysis failed beyond it); "
                             "the property beyond it is not established")
            elif kind == "domain":
                notes.append(f"the {side} end is the parameter's domain limit")
            elif kind == "unbounded":
                notes.append(unbounded_note.format(side=side))
            elif kind == "degree_drop":
                notes.append(f"at the {side} end the leading coefficient of Delta vanishes (roots through infinity)")
        return cls(
            parameter=path,
            value=p0,
            holds_at_value=True,
            range=(ends[0][0], ends[1][0]),
            crossing_frequency_rad_s=(ends[0][1], ends[1][1]),
            end_kind=(ends[0][2], ends[1][2]),
            closed=(ends[0][2] == "domain" and not lo_open, ends[1][2] == "domain"),
            method=method,
            tolerance=tol,
            notes=notes,
        )


def _poly_at(make, p) -> np.ndarray:
    sysp = make(p)
    return _delay_free_poly(sysp, sysp.force_characteristic)


def _pad(a: np.ndarray, n: int) -> np.ndarray:
    return np.concatenate([np.zeros(n - len(a)), a])


def _affine_parts(make, p0: float, lo: float, hi: float):
    """``(a, b)`` with ``Delta(p) = a + p b`` if ``Delta`` is affine in ``p`` (else None)."""
    scale = abs(p0) if p0 != 0 else 1.0
    cands = [p0, p0 + 0.5 * scale, p0 + 2.0 * scale, p0 - 0.5 * scale, p0 + 7.0 * scale]
    ps = [p for p in cands if lo <= p <= hi][:4]
    if len(ps) < 3:
        return None
    try:
        polys = [_poly_at(make, p) for p in ps]
    except Exception:
        return None
    n = max(len(c) for c in polys)
    P = np.array([_pad(c, n) for c in polys])
    b = (P[1] - P[0]) / (ps[1] - ps[0])
    a = P[0] - ps[0] * b
    norm = np.max(np.abs(P))
    for p, row in zip(ps[2:], P[2:]):
        if np.max(np.abs(a + p * b - row)) > 1e-9 * norm:
            return None
    return a, b


def _jw_parts(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Real polynomials ``R, I`` in ``w`` with ``c(jw) = R(w) + j I(w)``."""
    n = len(c) - 1
    R = np.zeros(n + 1)
    I = np.zeros(n + 1)
    for i, ck in enumerate(c):
        k = n - i
        unit = (1j) ** k
        R[i] = ck * unit.real
        I[i] = ck * unit.imag
    return R, I


def _real_nonneg_roots(c: np.ndarray) -> np.ndarray:
    c = _poly.trim(c)
    if _poly.degree(c) < 1:
        return np.zeros(0)
    r = _poly.roots(c, polish=3)
    keep = r[(np.abs(r.imag) <= 1e-6 * np.maximum(1.0, np.abs(r))) & (r.real >= -1e-12)]
    return np.unique(np.round(np.abs(keep.real), 14))


def _affine_candidates(a: np.ndarray, b: np.ndarray) -> list[tuple[float, float, str]]:
    """``(p, w, kind)`` where ``a + p b`` has a root on the imaginary axis or loses degree."""
    n = max(len(a), len(b))
    a, b = _pad(a, n), _pad(b, n)
    Ar, Ai = _jw_parts(a)
    Br, Bi = _jw_parts(b)
    F = _poly.sub(_poly.mul(Ai, Br), _poly.mul(Ar, Bi))
    out = []
    for w in _real_nonneg_roots(F):
        bw = _poly.polyval(b, 1j * w)
        aw = _poly.polyval(a, 1j * w)
        if abs(bw) <= 1e-14 * max(1.0, float(np.max(np.abs(b)))) * max(1.0, w) ** (n - 1):
            continue
        p = -aw / bw
        if abs(p.imag) > 1e-6 * max(1.0, abs(p.real)):
            continue
        out.append((float(p.real), float(w), "crossing"))
    # roots through infinity: the leading coefficient vanishes
    ia = np.flatnonzero(a)
    ib = np.flatnonzero(b)
    if ib.size and (ia.size == 0 or ib[0] <= ia[0]):
        lead = min(ia[0] if ia.size else n, ib[0])
        if b[lead] != 0:
            out.append((float(-a[lead] / b[lead]), float("inf"), "degree_drop"))
    return out


def _affine_qparts(make, p0: float, lo: float, hi: float):
    """``(A, B)`` quasi-polynomials with ``Delta(p) = A + p B`` (delays kept symbolic), or None."""
    scale = abs(p0) if p0 != 0 else 1.0
    cands = [p0, p0 + 0.5 * scale, p0 + 2.0 * scale, p0 - 0.5 * scale, p0 + 7.0 * scale]
    ps = [p for p in cands if lo <= p <= hi][:4]
    if len(ps) < 3:
        return None
    try:
        qs = [make(p).force_characteristic for p in ps]
    except Exception:
        return None
    names = tuple(sorted(set().union(*(q.names for q in qs))))
    qs = [q.with_names(names) for q in qs]
    keys = set().union(*(q.terms for q in qs))
    A, B = {}, {}
    norm = max(float(np.max(np.abs(c))) for q in qs for c in q.terms.values())
    for e in keys:
        n = max(len(q.terms.get(e, [0.0])) for q in qs)
        rows = [_pad(q.terms.get(e, np.zeros(1)), n) for q in qs]
        b = (rows[1] - rows[0]) / (ps[1] - ps[0])
        a = rows[0] - ps[0] * b
        for p, row in zip(ps[2:], rows[2:]):
            if np.max(np.abs(a + p * b - row)) > 1e-9 * norm:
                return None
        A[e], B[e] = a, b
    from ..delay import QPoly

    return QPoly(A, names), QPoly(B, names)


def _affine_candidates_delayed(A, B, delays) -> list[tuple[float, float, str]]:
    """Crossings of ``A + p B`` with delays: real roots of ``Im(A(jw) conj B(jw))``.

    The function is transcendental, so its sign changes are located on 4000
    log-spaced frequencies (four decades below and three above the principal
    polynomial's root magnitudes) and refined by Brent's method; two crossings
    closer than one grid step could merge (the notes say so).
    """
    P0 = (A + B).principal
    r = _poly.roots(P0) if _poly.degree(P0) >= 1 else np.ones(1)
    r = r[np.abs(r) > 0]
    lo_w = float(np.min(np.abs(r))) * 1e-4 if r.size else 1e-4
    hi_w = float(np.max(np.abs(r))) * 1e3 if r.size else 1e3
    w = np.concatenate([[0.0], np.logspace(math.log10(lo_w), math.log10(hi_w), 4000)])

    def F(x):
        s = 1j * np.atleast_1d(x)
        a, b = A(s, delays), B(s, delays)
        return np.imag(a * np.conj(b)) / np.maximum(np.abs(a) * np.abs(b), 1e-300)

    vals = F(w)
    out = []
    for i in np.flatnonzero(np.sign(vals[1:]) * np.sign(vals[:-1]) < 0):
        wc = brentq(lambda x: float(F(x)[0]), w[i], w[i + 1], xtol=1e-14, rtol=1e-13)
        a, b = A(np.array([1j * wc]), delays)[0], B(np.array([1j * wc]), delays)[0]
        if abs(b) == 0:
            continue
        p = -a / b
        if abs(p.imag) <= 1e-6 * max(1.0, abs(p.real)):
            out.append((float(p.real), float(wc), "crossing"))
    a0, b0 = A(np.zeros(1), delays)[0], B(np.zeros(1), delays)[0]
    if b0 != 0:
        out.append((float(np.real(-a0 / b0)), 0.0, "crossing"))
    la, lb = A.principal, B.principal
    if _poly.degree(lb) >= _poly.degree(la) and _poly.degree(lb) >= 0:
        n = max(len(la), len(lb))
        la, lb = _pad(la, n), _pad(lb, n)
        if lb[0] != 0:
            out.append((float(-la[0] / lb[0]), float("inf"), "degree_drop"))
    return out


def _exact_candidates(make, p0: float, lo: float, hi: float):
    """Boundary candidates ``(p, w, kind)`` when ``Delta`` is affine in ``p`` or in ``1/p``.

    Returns ``(None, "")`` when neither holds.  (A design parameter usually
    enters one block linearly, in a numerator or in a denominator: ``K_h``
    and ``K_A`` are affine, ``alpha`` of force shaping enters as ``1/alpha``.)
    """
    if has_active_delays(make(p0)):
        delays = dict(make(p0).delays)
        aff = _affine_qparts(make, p0, lo, hi)
        if aff is not None:
            return _affine_candidates_delayed(*aff, delays), "the parameter (with delays: crossings on a frequency grid refined by Brent)"
        return None, ""
    aff = _affine_parts(make, p0, lo, hi)
    if aff is not None:
        return _affine_candidates(*aff), "the parameter"
    if p0 != 0 and (lo >= 0 or hi <= 0):
        # q = 1/p maps a one-signed domain onto a one-signed domain (a zero end maps to +-inf)
        inv = lambda v: math.copysign(math.inf, p0) if v == 0 else 1.0 / v
        qlo, qhi = sorted((inv(lo), inv(hi)))
        aff = _affine_parts(lambda q: make(1.0 / q), 1.0 / p0, qlo, qhi)
        if aff is not None:
            out = []
            for q, w, kind in _affine_candidates(*aff):
                if q != 0:
                    out.append((1.0 / q, w, kind))
            return out, "the reciprocal of the parameter"
    return None, ""


def stable_interval(cfg, path: str, max_ratio: float = 1e6) -> IntervalResult:
    """The interval of parameter ``path`` containing its configured value on which
    the coupled system is stable (Part II Fig. 11: ``compensator.Kh``).

    Parameters
    ----------
    cfg : LoadedConfig
    path : str
        Dotted config path of a scalar parameter.
    max_ratio : float
        For the fallback search (``Delta`` not affine in the parameter): how far
        (as a ratio to the configured value) to look before calling an end unbounded.
    """
    from ..config import get_path, param_domain

    lo_dom, hi_dom, lo_open = param_domain(cfg, path)
    p0 = float(get_path(cfg.raw, path))
    make = parametric(cfg, path)
    base = stability(make(p0))
    if not base.stable:
        return IntervalResult(
            path, p0, False, None, method="configured value is unstable",
            notes=[f"the system is unstable at {path} = {p0:g} (rightmost root {base.rightmost_root:.6g})"],
        )
    notes: list[str] = []
    cands, how = _exact_candidates(make, p0, lo_dom, hi_dom)
    if cands is not None:
        below = [c for c in cands if c[0] < p0 - 1e-12 * max(1.0, abs(p0))]
        above = [c for c in cands if c[0] > p0 + 1e-12 * max(1.0, abs(p0))]
        lo_c = max(below, key=lambda c: c[0]) if below else None
        hi_c = min(above, key=lambda c: c[0]) if above else None
        ends = []
        snap = 1e-9 * max(1.0, abs(p0))  # a crossing this close to a finite domain limit is that limit
        for c, dom, side in ((lo_c, lo_dom, "lo"), (hi_c, hi_dom, "hi")):
            if c is not None and ((side == "lo" and c[0] > dom + snap) or (side == "hi" and c[0] < dom - snap)):
                ends.append((c[0], c[1] if math.isfinite(c[1]) else None, c[2]))
            elif math.isinf(dom):
                ends.append((None, None, "unbounded"))
            else:
                ends.append((dom, None, "domain"))
        method = f"exact: Delta affine in {how}; imaginary-axis crossings from Im(a(jw) conj b(jw)) = 0"
        tol = 1e-12
    else:
        if has_active_delays(make(p0)):
            max_ratio = min(max_ratio, 1e3)  # each step is a spectral eigenvalue problem
        ends = [_scan(make, p0, lo_dom, hi_dom, -1, max_ratio, lo_open=lo_open),
                _scan(make, p0, lo_dom, hi_dom, +1, max_ratio)]
        method = "rightmost real part followed in geometric steps, sign changes refined by Brent's method"
        tol = 1e-10
        notes.append(
            "Delta is not affine in the parameter: the interval was followed in steps of 2 % and an "
            "instability window narrower than one step could be missed"
        )
    return IntervalResult.from_ends(path, p0, ends, lo_open, method, tol, notes, "no loss of stability toward the {side} end")


def _margin(make, p) -> float:
    """``max_i Re(r_i) + STABILITY_TOL max(1, |r_i|)``: < 0 exactly when stable."""
    sysp = make(p)
    if has_active_delays(sysp):
        st = stability(sysp)
        r = np.asarray([st.rightmost_root])
        m = float(np.max(r.real + STABILITY_TOL * np.maximum(1.0, np.abs(r))))
        # the spectral verdict decides the sign (it has its own margin); m gives the size
        return -max(abs(m), 1e-300) if st.stable else max(abs(m), 1e-300)
    r = force_poles(sysp)
    if r.size == 0:
        return -1.0
    return float(np.max(r.real + STABILITY_TOL * np.maximum(1.0, np.abs(r))))


#: What a search step may meet at an extreme parameter value: the end is then where the search stopped.
SEARCH_ERRORS = (StrongarmError, np.linalg.LinAlgError, ArithmeticError)


def search_end(margin, frequency, p0, lo, hi, direction, max_ratio, next_value, lo_open=False, rtol=1e-10):
    """Follow a parameter from ``p0`` toward one end until a property is lost.

    Parameters
    ----------
    margin : callable
        ``p -> float``, negative exactly while the property holds (it may raise one of
        :data:`SEARCH_ERRORS` at a value the analysis refuses).
    frequency : callable
        ``p -> float or None``: the frequency (rad/s) of the loss at a refined end.
    p0 : float
        The configured value (the property holds there).
    lo, hi : float
        The parameter's domain; ``lo_open``: ``lo`` itself is excluded (a mass ``> 0``)
        and never evaluated.
    direction : int
        ``-1`` (toward ``lo``) or ``+1``.
    max_ratio : float
        How far to search, as a ratio to ``p0`` (or to 1 when ``p0 = 0``).
    next_value : callable
        ``(p, direction, scale) -> p'``: the search's step.
    rtol : float
        Relative tolerance of Brent's refinement.

    Returns
    -------
    ``(p, w, kind)``: kind ``"crossing"`` (refined end ``p`` and frequency ``w``),
    ``"domain"`` (the domain limit), ``"searched"`` (an open limit: the last value
    searched), ``"search_limit"`` (the analysis failed beyond ``p``) or
    ``"unbounded"`` (``p = None``).
    """
    scale = abs(p0) if p0 != 0 else 1.0
    if direction > 0:
        far = min(hi, p0 + scale * max_ratio)
    else:
        far = max(lo, p0 / max_ratio if (p0 > 0 and lo >= 0) else p0 - scale * max_ratio)
        if lo_open and far == lo:
            far = lo + (p0 - lo) / max_ratio

    def refine(a, b):
        a, b = sorted((a, b))
        pc = brentq(margin, a, b, xtol=1e-300, rtol=rtol)
        return (pc, frequency(pc), "crossing")

    prev = p0
    while (direction > 0 and prev < far) or (direction < 0 and prev > far):
        nxt = next_value(prev, direction, scale)
        nxt = min(nxt, far) if direction > 0 else max(nxt, far)
        try:
            m = margin(nxt)
        except SEARCH_ERRORS:  # e.g. the delay analysis refuses an extreme value
            return (prev, None, "search_limit")
        if m >= 0:
            return refine(prev, nxt)
        prev = nxt
    bound = hi if direction > 0 else lo
    if math.isinf(bound):
        return (None, None, "unbounded")
    if prev == bound:
        return (bound, None, "domain")
    if direction < 0 and lo_open:
        return (prev, None, "searched")
    # the steps stop short of a closed finite domain limit (e.g. 0): look at the limit itself
    try:
        m = margin(bound)
    except SEARCH_ERRORS:
        return (prev, None, "search_limit")
    return (bound, None, "domain") if m < 0 else refine(prev, bound)


def _scan(make, p0, lo, hi, direction, max_ratio, step=0.02, lo_open=False):
    """Follow ``p`` from ``p0`` in relative steps of ``step`` until stability is lost
    (:func:`search_end` with the rightmost root's real part as the margin)."""

    def frequency(pc):
        sysc = make(pc)
        r = [stability(sysc).rightmost_root] if has_active_delays(sysc) else force_poles(sysc)
        return float(abs(r[0].imag))

    def next_value(prev, direction, scale):
        return prev + direction * step * max(abs(prev), scale * step)

    return search_end(lambda p: _margin(make, p), frequency, p0, lo, hi, direction, max_ratio, next_value,
                      lo_open=lo_open, rtol=1e-10)


@dataclass(frozen=True)
class RootLocus:
    """Force-loop poles over parameter values (Part II Fig. 11).

    Attributes
    ----------
    parameter : str
    values : numpy.ndarray
    roots : list of numpy.ndarray
        One array of poles per value.
    """

    parameter: str
    values: np.ndarray
    roots: list


def root_locus(cfg, path: str, values: Sequence[float]) -> RootLocus:
    """Poles of the force loop at each parameter value."""
    make = parametric(cfg, path)
    vals = np.asarray(values, float)
    return RootLocus(path, vals, [force_poles(make(v)) for v in vals])


# --------------------------------------------------------------- Routh
@dataclass(frozen=True)
class RouthResult:
    """Routh-Hurwitz array of a real polynomial (Gadi et al. eqs 15-23).

    Attributes
    ----------
    table : list of numpy.ndarray
        Rows ``s^n ... s^0``.
    first_column : numpy.ndarray
    sign_changes : int
        Number of roots in the open right half-plane (when no row vanished).
    stable : bool
    notes : list of str
    """

    table: list
    first_column: np.ndarray
    sign_changes: int
    stable: bool
    notes: list = field(default_factory=list)


def routh(coeffs) -> RouthResult:
    """Build the Routh array; a zero row is replaced by the derivative of the
    auxiliary polynomial (imaginary-axis roots), a zero pivot by ``eps``."""
    c = _poly.as_poly(coeffs).astype(float)
    if c[0] < 0:
        c = -c
    n = len(c) - 1
    if n < 1:
        raise AnalysisError("the Routh array needs a polynomial of degree >= 1", "coeffs")
    width = n // 2 + 1
    r0 = np.zeros(width)
    r1 = np.zeros(width)
    r0[: len(c[0::2])] = c[0::2]
    r1[: len(c[1::2])] = c[1::2]
    rows = [r0, r1]
    notes = []
    marginal = False
    eps = 1e-12 * np.max(np.abs(c))
    for i in range(2, n + 1):
        a, b = rows[-2], rows[-1]
        if np.all(np.abs(b) <= 1e-14 * np.max(np.abs(c))):
            # zero row: auxiliary polynomial from the row above
            deg = n - (i - 2)
            aux = np.zeros(deg + 1)
            aux[0::2] = a[: len(aux[0::2])]
            d = _poly.derivative(aux)
            b = np.zeros(width)
            b[: len(d[0::2])] = d[0::2]
            rows[-1] = b
            marginal = True
            notes.append(f"row s^{n - i + 1} vanished: roots on the imaginary axis (auxiliary polynomial of degree {deg})")
        if b[0] == 0:
            b = b.copy()
            b[0] = eps
            rows[-1] = b
            notes.append(f"zero pivot in row s^{n - i + 1} replaced by eps")
        new = np.zeros(width)
        for j in range(width - 1):
            new[j] = (b[0] * a[j + 1] - a[0] * b[j + 1]) / b[0]
        rows.append(new)
    first = np.array([r[0] for r in rows])
    signs = np.sign(first[first != 0])
    changes = int(np.sum(signs[1:] != signs[:-1]))
    return RouthResult(rows, first, changes, bool(changes == 0 and not marginal and np.all(first > 0)), notes)
