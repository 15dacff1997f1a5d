"""The terms of a characteristic quasi-polynomial, prepared for the delay analyses.

Grouping by delay multiple (one common delay), time scaling ``s = rho sigma``
(:func:`~strongarm.analysis._spectral.scale_polys`), removal of
imaginary-axis factors common to every term, and the roots at zero delay.
Scaled units (``sigma``) unless said otherwise.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ... import _poly
from ...delay import QPoly
from ...errors import AnalysisError, ModelError
from .._spectral import check_qpoly, check_retarded, scale_polys

TWO_PI = 2.0 * math.pi


def _single_terms(P: QPoly, delay_map: Mapping[str, int] | None) -> tuple[dict[int, np.ndarray], dict]:
    check_qpoly(P)
    used = P.delay_names_used()
    if not used:
        raise AnalysisError(
            "P has no delay terms: its stability does not depend on a delay "
            "(analyse the polynomial's roots instead)",
            "P",
        )
    if delay_map is None:
        dm = {nm: 1 for nm in P.names}
    else:
        if not isinstance(delay_map, Mapping):
            raise ModelError("delay_map must map delay names to integer multiples", "delay_map")
        dm = {}
        for nm, k in delay_map.items():
            if nm not in P.names:
                raise ModelError(f"unknown delay {nm!r}; P has {P.names}", "delay_map")
            if isinstance(k, bool) or int(k) != k or k < 0:
                raise ModelError(f"multiple of {nm!r} must be a non-negative integer, got {k!r}", "delay_map")
            dm[nm] = int(k)
        for nm in used:
            if nm not in dm:
                raise ModelError(f"no multiple given for delay {nm!r}", "delay_map")
        for nm in P.names:
            dm.setdefault(nm, 0)
    mult = np.array([dm[nm] for nm in P.names], dtype=int)
    terms: dict[int, np.ndarray] = {}
    for e, c in P.terms.items():
        m = int(np.dot(e, mult)) if len(e) else 0
        terms[m] = _poly.add(terms[m], c) if m in terms else c
    terms = {m: c for m, c in terms.items() if not _poly.is_zero(c)}
    if all(m == 0 for m in terms):
        raise AnalysisError("with this delay_map no term is delayed (every multiple is 0)", "delay_map")
    return terms, dm


def _strip_persistent(sc: dict[int, np.ndarray], notes: list[str], rho: float = 1.0):
    """Remove imaginary-axis factors common to every a_m (scaled units)."""
    persistent: list[complex] = []
    sc = dict(sc)
    # common roots at zero
    while all(c[-1] == 0 for c in sc.values()):
        sc = {m: _poly.trim(c[:-1]) for m, c in sc.items()}
        persistent.append(0.0)
    a0 = sc[0]
    if len(a0) > 1:
        for z in _poly.roots(a0):
            if z.imag <= 0 or abs(z.real) > 1e-8 * abs(z):
                continue
            w = z.imag
            s = 1j * w
            if all(abs(_poly.polyval(c, s)) <= 1e-9 * _poly.polyval(np.abs(c), abs(s)) for c in sc.values()):
                fac = np.array([1.0, 0.0, w * w])
                new = {}
                ok = True
                for m, c in sc.items():
                    q, r = np.polydiv(c, fac)
                    if np.max(np.abs(r), initial=0.0) > 1e-9 * np.max(np.abs(c)):
                        ok = False
                        break
                    new[m] = _poly.trim(q)
                if ok:
                    sc = new
                    persistent.extend([1j * w, -1j * w])
    if persistent:
        notes.append(
            "every term shares the imaginary-axis root(s) "
            + ", ".join(f"{p * rho:.6g}" for p in persistent)
            + " rad/s: a root on the imaginary axis for every delay; never asymptotically stable"
        )
    return sc, persistent


def _single_scaled(P: QPoly, delay_map: Mapping[str, int] | None):
    """The terms of :func:`single_delay` and :func:`rekasius_single_delay`, ready to analyse.

    Returns ``(terms, dm, sc, rho, persistent, notes)``: the terms ``a_m`` of
    :func:`_single_terms` and the delay map, the terms scaled by ``rho``
    (:func:`scale_polys`, ``P`` checked retarded) with the imaginary-axis
    factors common to all removed (``persistent``, scaled units), and the
    notes started by that removal.
    """
    terms, dm = _single_terms(P, delay_map)
    a0 = terms.get(0, np.zeros(1))
    others = {m: c for m, c in terms.items() if m != 0}
    check_retarded(a0, list(others.values()))
    keys = sorted(others)
    a0s, oth_s, rho = scale_polys(a0, [others[m] for m in keys])
    sc = {0: a0s, **{m: c for m, c in zip(keys, oth_s)}}
    notes: list[str] = []
    sc, persistent = _strip_persistent(sc, notes, rho)
    return terms, dm, sc, rho, persistent, notes


def _zero_delay_state(polys) -> tuple[bool, np.ndarray, np.ndarray, int, bool]:
    """The roots at zero delay of ``sum(polys)`` (the terms ``a_m``, scaled units).

    Returns ``(zero_pinned, roots, tol, n_rhp, on_axis)``: ``zero_pinned`` when
    ``P(0) = 0`` for every delay (the root nearest 0 is then left out of
    ``roots``); ``tol`` the imaginary-axis tolerance of each of ``roots``;
    ``n_rhp`` how many lie right of it; ``on_axis`` whether any lies within it.
    """
    polys = list(polys)
    p_at0 = sum(c[-1] for c in polys)
    size0 = sum(abs(c[-1]) for c in polys)
    zero_pinned = bool(size0 == 0 or abs(p_at0) <= 1e-13 * size0)
    p_zero = np.zeros(1)
    for c in polys:
        p_zero = _poly.add(p_zero, c)
    r0 = _poly.roots(p_zero) if len(p_zero) > 1 else np.zeros(0, complex)
    if zero_pinned and r0.size:
        r0 = np.delete(r0, np.argmin(np.abs(r0)))
    tol0 = 1e-9 * np.maximum(np.abs(r0), 1e-3)
    n0 = int(np.sum(r0.real > tol0))
    on_axis = bool(np.any(np.abs(r0.real) <= tol0))
    return zero_pinned, r0, tol0, n0, on_axis

