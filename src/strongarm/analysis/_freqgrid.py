"""Frequency grids taken from a system's own dynamics, exact frequency limits, and the
refined supremum of a frequency function (used by the small-gain condition, Part I eqs 32-36).

A supremum over ``w in (0, inf)`` is only as good as the frequencies it looks at.  The grid
here spans two decades beyond every characteristic frequency of the functions given: the
magnitudes of the roots of every polynomial term of every numerator and denominator (delay
terms included), the roots of any extra characteristic function (e.g. the nominal loop's
rightmost roots), and the scales ``1/tau`` of every delay.  Lightly damped roots (resonances,
damping ratio ``zeta < 0.5``) get points at ``w0 (1 +- k zeta)``; with delays a linear grid
resolves the ripple of period ``2 pi / tau_max`` in ``w``.  Outside the grid the functions
follow their asymptotes, whose limits are taken exactly:

* ``w -> 0`` from the first non-vanishing Taylor coefficients of numerator and denominator at
  ``s = 0`` (delays expanded: ``exp(-s tau) = sum (-s tau)^m / m!``);
* ``w -> inf`` from the leading powers of ``s``; with equal degrees and delays the limit
  superior is the supremum of the ratio of the leading exponential sums, taken over one
  period when the delays are commensurate (ratios of small integers), else over the torus of
  the delay phases (the delays taken as rationally independent, so that the trajectory is dense).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np
from scipy.optimize import minimize_scalar

from .. import _poly
from ..delay import QPoly

__all__ = ["FrequencyGrid", "FrequencyResponse", "frequency_grid", "limit_at_zero", "limit_at_infinity", "refined_sup"]

POINTS_PER_DECADE = 150
DECADES_BEYOND = 2.0
MAX_LINEAR_POINTS = 200_000


@dataclass(frozen=True)
class FrequencyGrid:
    """Frequencies (rad/s) at which to look for a supremum.

    Attributes
    ----------
    omega : numpy.ndarray
        Sorted, positive.
    resonances : list of (float, float)
        ``(w0, zeta)`` of every lightly damped characteristic root (rad/s, 1).
    scales : numpy.ndarray
        The characteristic frequencies the grid was built from (rad/s).
    notes : list of str
    """

    omega: np.ndarray
    resonances: list
    scales: np.ndarray
    notes: list = field(default_factory=list)


class FrequencyResponse:
    """``t(j w)`` of a transfer function ``t`` (a :class:`~strongarm.lti.TF`) at fixed delay
    values, for ``w`` in rad/s: the values of ``t.freqresp(w, delays)``, bit for bit, at a
    fraction of its cost on short arrays (the refinement's single points).

    The terms of numerator and denominator are the rows of one coefficient matrix (shorter
    polynomials padded with leading zeros, which leave Horner's rule unchanged) evaluated by
    Horner's rule over all rows at once; each row with a delay ``tau > 0`` is multiplied by
    ``exp(-s tau)``, and the rows are summed in the order of the terms, as
    :meth:`strongarm.delay.QPoly.evaluate` does term by term.
    """

    __slots__ = ("_C", "_delayed", "_tau", "_nn")

    def __init__(self, tf, delays=None):
        rows, taus = [], []
        for q in (tf.num, tf.den):
            tau = q.term_delays(delays)
            for e, c in q.terms.items():
                rows.append(np.asarray(c, float))
                taus.append(float(tau[e]))
        self._nn = len(tf.num.terms)
        width = max((len(c) for c in rows), default=1)
        C = np.zeros((len(rows), width))
        for i, c in enumerate(rows):
            C[i, width - len(c):] = c
        self._C = [C[:, k:k + 1] for k in range(width)]  # the columns, highest power first
        tau = np.asarray(taus, float)
        self._delayed = np.flatnonzero(tau)
        self._tau = tau[self._delayed][:, None]

    def __call__(self, omega) -> np.ndarray:
        s = (1j * np.asarray(omega, dtype=float))
        shape = s.shape
        s = s.reshape(1, -1)
        out = np.zeros((self._C[0].shape[0], s.shape[1]), complex)
        mul, add = np.multiply, np.add
        for ck in self._C:  # out = out * s + ck, in place
            mul(out, s, out=out)
            add(out, ck, out=out)
        if self._delayed.size:
            out[self._delayed] = out[self._delayed] * np.exp(-s * self._tau)
        rows = list(out)
        num, den = self._sum(rows[:self._nn], s.shape[1]), self._sum(rows[self._nn:], s.shape[1])
        return (num / den).reshape(shape)

    @staticmethod
    def _sum(rows, n):
        """``0 + rows[0] + rows[1] + ...`` in this order, as :meth:`~strongarm.delay.QPoly.evaluate`
        sums its terms (no term: zeros)."""
        if not rows:
            return np.zeros(n, complex)
        acc = rows[0] + 0.0
        for row in rows[1:]:
            np.add(acc, row, out=acc)
        return acc

    def magnitude(self, omega) -> np.ndarray:
        """``|t(j w)|``."""
        return np.abs(self(omega))


def _qpolys(tfs):
    for t in tfs:
        if t is None:
            continue
        yield t.num
        yield t.den


#: The roots of the polynomials seen lately, by their coefficients (a designer moving one slider
#: re-grids blocks the slider does not change): ``_poly.roots`` is deterministic, so a hit is the
#: very array it would return.  Cleared when it holds more than :data:`ROOT_CACHE_SIZE`.
_ROOTS: dict = {}
ROOT_CACHE_SIZE = 2048


def _roots(c) -> np.ndarray:
    """``_poly.roots(c, polish=0)`` (a read-only array), memoised on the exact coefficients.  Only
    where the grid's points go depends on them (a root's magnitude and damping, to a relative
    1e-12 or so without Newton's polish, which would take three quarters of the time; the
    supremum is refined on the functions themselves)."""
    c = np.asarray(c)
    key = (c.dtype.str, c.tobytes())
    r = _ROOTS.get(key)
    if r is None:
        r = _poly.roots(c, polish=0)
        r.flags.writeable = False
        if len(_ROOTS) >= ROOT_CACHE_SIZE:
            _ROOTS.clear()
        _ROOTS[key] = r
    return r


def frequency_grid(tfs, delays, extra_roots=()) -> FrequencyGrid:
    """The grid of the module docstring for the transfer functions ``tfs`` (with named
    ``delays`` in s) and extra characteristic roots ``extra_roots`` (rad/s)."""
    roots = [np.asarray(extra_roots, complex).ravel()]
    taus = []
    for q in _qpolys(tfs):
        for c in q.terms.values():  # a constant term (degree 0) has no roots: an empty array
            roots.append(_roots(c))
        if q.names:
            taus.extend(t for t in q.term_delays(delays).values() if t > 0)
    r = np.concatenate(roots) if roots else np.zeros(0, complex)
    r = r[np.isfinite(r) & (np.abs(r) > 0)]
    scales = list(np.abs(r)) + [1.0 / t for t in taus]
    notes = []
    if not scales:
        lo, hi = 1e-2, 1e2
        notes.append("no characteristic frequency (static functions): grid 1e-4 .. 1e4 rad/s")
    else:
        lo, hi = float(min(scales)), float(max(scales))
    a, b = math.log10(lo) - DECADES_BEYOND, math.log10(hi) + DECADES_BEYOND
    parts = [np.logspace(a, b, int(math.ceil((b - a) * POINTS_PER_DECADE)) + 1)]
    # every lightly damped root at once (the magnitudes one by one, as abs() of each root gives them)
    m = np.array([abs(z) for z in r.tolist()], float)
    zeta = np.abs(r.real) / m if r.size else np.zeros(0)
    light = (zeta < 0.5) & (np.abs(r.imag) > 0)
    w0, zl, ml = np.abs(r.imag)[light], zeta[light], m[light]
    res = list(zip(w0.tolist(), zl.tolist()))
    if w0.size:
        k = np.array([0.25, 0.5, 1.0, 2.0, 4.0])
        pts = np.concatenate([np.stack([w0, ml], 1), w0[:, None] * (1 + k * zl[:, None]),
                              w0[:, None] * (1 - k * zl[:, None])], 1).ravel()
        parts.append(pts[pts > 0])
    if taus:
        step = 2.0 * math.pi / max(taus) / 16.0
        w_lo = 0.1 / max(taus)
        n = int(math.ceil((10.0**b - w_lo) / step))
        if n > MAX_LINEAR_POINTS:
            n = MAX_LINEAR_POINTS
            notes.append(f"delay ripple sampled with {n} linear points up to {10.0**b:.4g} rad/s "
                         f"(coarser than 16 per period 2 pi / {max(taus):.4g} s)")
        parts.append(np.linspace(w_lo, 10.0**b, n + 1))
    w = np.unique(np.concatenate(parts))
    w = w[(w >= 10.0**a) & (w <= 10.0**b)]
    return FrequencyGrid(w, sorted(set(res)), np.asarray(sorted(scales)), notes)


# ------------------------------------------------------------------ limits
def _taylor_at_zero(q: QPoly, delays, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Taylor coefficients ``c_0 .. c_order`` (ascending) of ``q(s)`` at ``s = 0``, and the sum
    of the magnitudes of their contributions (for a relative zero test)."""
    c = np.zeros(order + 1)
    mag = np.zeros(order + 1)
    tau = q.term_delays(delays) if q.names else {e: 0.0 for e in q.terms}

    def fit(x):  # the first order + 1 coefficients, zeros after the last
        out = np.zeros(order + 1)
        x = x[: order + 1]
        out[: len(x)] = x
        return out

    for e, p in q.terms.items():
        asc = np.asarray(p, float)[::-1]
        t = tau[e]
        ser = np.array([(-t) ** j / math.factorial(j) for j in range(order + 1)]) if t else np.ones(1)
        c += fit(np.convolve(asc, ser))
        mag += fit(np.convolve(np.abs(asc), np.abs(ser)))
    return c, mag


def _lowest_order(q: QPoly, delays) -> tuple[int, float]:
    """``(k, c_k)``: the first Taylor coefficient of ``q`` at 0 that does not vanish."""
    order = q.degree + 8
    c, mag = _taylor_at_zero(q, delays, order)
    for k in range(order + 1):
        if abs(c[k]) > 1e-10 * mag[k] and c[k] != 0:
            return k, float(c[k])
    return order + 1, 0.0


def limit_at_zero(num: QPoly, den: QPoly, delays) -> float:
    """``lim_{w -> 0} |num(jw) / den(jw)|`` exactly (delays expanded in their Taylor series)."""
    if num.is_zero:
        return 0.0
    kn, cn = _lowest_order(num, delays)
    kd, cd = _lowest_order(den, delays)
    if cn == 0:
        return 0.0
    if cd == 0 or kn < kd:
        return math.inf
    if kn > kd:
        return 0.0
    return abs(cn / cd)


def _leading(q: QPoly, delays) -> tuple[int, dict]:
    """Degree in ``s`` of ``q`` at the given delays and its leading coefficient of each
    total delay ``{tau: a}`` (terms of equal total delay collected first)."""
    groups = q.collect(delays) if q.names else {0.0: q.at_zero_delay()}
    deg = max((_poly.degree(_poly.trim(c)) for c in groups.values()), default=-1)
    lead = {}
    for t, c in groups.items():
        c = _poly.trim(c)
        if _poly.degree(c) == deg:
            lead[t] = float(c[0])
    return deg, lead


def _phases(taus):
    """Integer phase multipliers: ``(E, base, commensurate)`` with ``tau_i = E_i . base``."""
    nz = [t for t in taus if t > 0]
    if not nz:
        return np.zeros((len(taus), 0), int), np.zeros(0), True
    ref = min(nz)
    fr = [Fraction(t / ref).limit_denominator(64) for t in taus]
    if all(abs(float(f) * ref - t) <= 1e-9 * t for f, t in zip(fr, taus)):
        lcm = 1
        for f in fr:
            lcm = lcm * f.denominator // math.gcd(lcm, f.denominator)
        E = np.array([[int(f * lcm)] for f in fr])
        return E, np.array([ref / lcm]), True
    return None, None, False


def limit_at_infinity(num: QPoly, den: QPoly, delays) -> tuple[float, list[str]]:
    """``limsup_{w -> inf} |num(jw) / den(jw)|`` and notes on how it was taken."""
    if num.is_zero:
        return 0.0, []
    dn, an = _leading(num, delays)
    dd, ad = _leading(den, delays)
    notes = []
    if len(ad) <= 1 and len(an) <= 1:  # no oscillation in the leading terms: rational behaviour
        a = next(iter(an.values())) if an else 0.0
        b = next(iter(ad.values()))
        if dn > dd:
            return math.inf, notes
        return (abs(a / b) if dn == dd else 0.0), notes
    taus = sorted(set(an) | set(ad))
    E, base, comm = _phases(taus)
    idx = {t: i for i, t in enumerate(taus)}
    if comm:
        phi = np.linspace(0.0, 2.0 * math.pi, 4097)[:-1]
        th = phi[:, None] * E[:, 0][None, :]  # (P, terms)
        how = f"over one period 2 pi / {base[0]:.6g} s of the commensurate delays"
    else:
        # the delay names' values are taken as rationally independent: phases of names on a torus
        names = tuple(sorted(set(num.names) | set(den.names)))
        m = len(names)
        k = 128 if m <= 2 else 24
        axes = np.meshgrid(*[np.linspace(0, 2 * math.pi, k, endpoint=False)] * m, indexing="ij")
        pts = np.stack([a.ravel() for a in axes], 1)
        E = _name_exponents(num, den, delays, taus, names)
        th = pts @ E.T
        how = ("over the torus of the delay phases (delays " + ", ".join(f"{n} = {float(delays[n]):g} s" for n in names)
               + " taken as rationally independent)")

    def sums(lead):
        v = np.zeros(th.shape[0], complex)
        for t, a in lead.items():
            v = v + a * np.exp(-1j * th[:, idx[t]])
        return v

    A, B = np.abs(sums(an)), np.abs(sums(ad))
    if np.min(B) <= 1e-9 * np.max(B):
        notes.append("the denominator's leading delay terms cancel at some phases (neutral type): the ratio is "
                     "not bounded as w -> inf; the limit is taken as inf")
        return math.inf, notes
    if dn > dd:
        return math.inf, notes
    if dn < dd:
        return 0.0, notes
    r = A / B
    best = float(np.max(r))
    if comm:
        i = int(np.argmax(r))
        f = lambda x: -abs(sum(a * np.exp(-1j * x * E[idx[t], 0]) for t, a in an.items())) / abs(
            sum(a * np.exp(-1j * x * E[idx[t], 0]) for t, a in ad.items()))
        res = minimize_scalar(f, bounds=(phi[i] - 2 * math.pi / 4096, phi[i] + 2 * math.pi / 4096), method="bounded",
                              options={"xatol": 1e-12})
        best = max(best, -float(res.fun))
    notes.append(f"w -> inf: the limit superior of the ratio of the leading delay terms is taken {how}")
    return best, notes


def _name_exponents(num, den, delays, taus, names):
    """Exponent vectors (over ``names``) of each total delay in ``taus``."""
    out = {}
    for q in (num, den):
        qq = q.with_names(names)
        for e, t in qq.term_delays(delays).items():
            key = min(taus, key=lambda x: abs(x - t))
            if abs(key - t) <= 1e-12 * max(1.0, t):
                out[key] = list(e)
    return np.array([out.get(t, [0] * len(names)) for t in taus], float)


# ------------------------------------------------------------------ supremum
def _dedupe(res, rtol=1e-3):
    """Resonances closer than ``rtol`` in ``w0`` merged (the smallest damping kept)."""
    out = []
    for w0, z in sorted(res):
        if out and abs(w0 - out[-1][0]) <= rtol * w0:
            out[-1] = (out[-1][0], min(out[-1][1], z))
        else:
            out.append((w0, z))
    return out


#: Samples per bracket and per round of :func:`_zoom`; each round narrows a bracket 16-fold.
ZOOM_POINTS = 33
#: :func:`_zoom` stops when every bracket is narrower than this (in ``log10 w``, times
#: ``max(1, |log10 w|)``): the magnitude is then flat to rounding around a smooth maximum.
ZOOM_XTOL = 1e-13
#: A bound on :func:`_zoom`'s rounds, which the tolerance reaches long before (a guard only).
ZOOM_MAX_ROUNDS = 40


def _zoom(fn, brackets) -> list[tuple[float, float]]:
    """Maximum of ``fn`` on each bracket ``(a, b)`` (rad/s), all brackets at once: ``ZOOM_POINTS``
    log-spaced samples in each, then the same around the best sample of each (``+-`` one spacing,
    16 times narrower), until every bracket is narrower than :data:`ZOOM_XTOL` in ``log10 w``;
    ``[(max, w at max), ...]``, each the best of every sample taken in its bracket.  One
    vectorised ``fn`` call per round (about 11 from a decade down to the tolerance), where a
    scalar maximiser would call ``fn`` on one frequency at a time.  For a function with one
    maximum in the bracket the maximum lies within a spacing of the best sample, so each round
    keeps it, as a bounded scalar method (Brent) would; a non-finite value (``nan``: ``fn``
    cannot be evaluated) is taken as ``inf``, the conservative answer for a supremum that
    bounds a loop gain."""
    la = np.log10(np.array([a for a, _ in brackets], float))
    lb = np.log10(np.array([b for _, b in brackets], float))
    k = np.arange(len(brackets))
    t = np.linspace(0.0, 1.0, ZOOM_POINTS)
    best = np.full(len(brackets), -np.inf)
    xbest = la.copy()
    tol = ZOOM_XTOL * np.maximum(1.0, np.abs(la))
    for _ in range(ZOOM_MAX_ROUNDS):  # 16-fold a round: 14 rounds take 1e3 decades below 1e-13
        x = la[:, None] + (lb - la)[:, None] * t[None, :]
        v = np.asarray(fn(10.0**x.ravel()), float).reshape(x.shape)
        v = np.where(np.isnan(v), np.inf, v)
        i = np.argmax(v, axis=1)
        vi, xi = v[k, i], x[k, i]
        up = vi > best
        best[up], xbest[up] = vi[up], xi[up]
        if np.all((lb - la <= tol) | np.isinf(best)):
            break
        h = (lb - la) / (ZOOM_POINTS - 1)
        la, lb = np.maximum(la, xi - h), np.minimum(lb, xi + h)
    return [(float(b), float(10.0**x)) for b, x in zip(best, xbest)]


def refined_sup(fn, grid: FrequencyGrid, values: np.ndarray, n_peaks: int = 8) -> tuple[float, float]:
    """``(sup, w)`` of ``fn`` (vectorised, ``w`` in rad/s) from its ``values`` on ``grid``, refined by
    bounded maximisation (:func:`_zoom`: vectorised zooming in ``log10 w``, all brackets at once) around the
    ``n_peaks`` largest local maxima of the grid and around every resonance ``w0 (1 +- 4 zeta)``,
    each where its sampled values reach half the grid maximum.  (The grid holds ``w0 (1 +- k zeta)``,
    ``k = 1/4 .. 4``, so a resonance sampled below half the maximum cannot rise above it: its
    half-power width is about ``2 zeta w0``; elsewhere the grid's 150 points per decade resolve
    every peak of a function whose poles are at least 1 % damped.)"""
    w = grid.omega
    v = np.where(np.isfinite(values), values, np.inf)
    if np.any(np.isinf(v)):
        i = int(np.argmax(v))
        return math.inf, float(w[i])
    i0 = int(np.argmax(v))
    best, wbest = float(v[i0]), float(w[i0])
    inner = (v[1:-1] >= v[:-2]) & (v[1:-1] >= v[2:])
    peaks = list(np.flatnonzero(inner) + 1)
    if v[0] >= v[1]:
        peaks.append(0)
    if v[-1] >= v[-2]:
        peaks.append(len(v) - 1)
    peaks = [i for i in sorted(peaks, key=lambda i: -v[i])[:n_peaks] if v[i] >= 0.5 * best]
    brackets = [(w[max(i - 1, 0)], w[min(i + 1, len(w) - 1)]) for i in peaks]
    for w0, z in _dedupe(grid.resonances):
        a, b = max(w0 * (1 - 4 * z), w[0]), min(w0 * (1 + 4 * z), w[-1])
        inside = (w >= a) & (w <= b)
        if a < b and np.any(inside) and np.max(v[inside]) >= 0.5 * best:
            brackets.append((a, b))
    brackets = [(a, b) for a, b in brackets if a < b]
    for val, wv in (_zoom(fn, brackets) if brackets else []):
        if val > best:
            best, wbest = val, wv
    return best, wbest
