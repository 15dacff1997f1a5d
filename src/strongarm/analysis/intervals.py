"""Every stable interval of one parameter, on both sides of its configured value (issue 12 item 11).

:func:`strongarm.analysis.exact.stable_interval` gives the interval containing the configured
value, and nothing when that value is unstable.  :func:`stable_intervals` lists all of them
up to a stated bound, each end with its kind and crossing frequency:

* ``Delta`` affine in ``p`` or ``1/p`` and free of delays (``K_h`` of Part II, ``K_A`` of Gadi
  et al.): the parameter values where a root lies on the imaginary axis are the real solutions
  of ``Im(a(jw) conj b(jw)) = 0``, ``p = -a(jw)/b(jw)`` (Part II eq. 13's root locus crossing
  the axis), together with the values where the degree drops.  They cut the domain into
  pieces on which the number of right-half-plane roots is constant; each piece is classified
  by the roots of ``Delta`` at an interior point.  The list is complete over the whole domain.
* with delays and ``Delta`` affine in the parameter: the same, with the crossing frequencies
  located on a frequency grid and refined by Brent's method (two crossings closer than a grid
  step could merge); the pieces are classified by the spectral method, within
  ``p0 / max_ratio .. p0 max_ratio`` (``max_ratio`` at most 100, at most 24 pieces).
* otherwise: the rightmost real part is sampled in geometric steps over
  ``p0 / max_ratio .. p0 max_ratio`` and each sign change refined by Brent's method; a window
  narrower than one step could be missed (the notes say so).

End kinds: ``"real_root"`` (a real root through ``s = 0``, frequency 0), ``"complex_pair"``
(a pair through ``+-jw``), ``"degree_drop"`` (roots through infinity), ``"domain"`` (the
parameter's domain limit), ``"search_bound"`` (where the search stopped), ``"unbounded"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from .exact import (
    SEARCH_ERRORS,
    _exact_candidates,
    _margin,
    force_poles,
    has_active_delays,
    parametric,
    stability,
)

__all__ = ["StableWindow", "StableIntervals", "stable_intervals", "END_KINDS"]

END_KINDS = ("real_root", "complex_pair", "degree_drop", "domain", "search_bound", "unbounded")

#: At most this many pieces are classified with delays (each is a spectral eigenvalue problem).
MAX_DELAYED_PIECES = 24

#: With delays the search range is at most ``p0 / 100 .. 100 p0``.
MAX_DELAYED_RATIO = 1e2


@dataclass(frozen=True)
class StableWindow:
    """One interval of the parameter on which the system is stable.

    Attributes
    ----------
    lo, hi : float or None
        Ends (``None``: unbounded).
    lo_kind, hi_kind : str
        One of :data:`END_KINDS`.
    lo_frequency_rad_s, hi_frequency_rad_s : float or None
        Frequency (rad/s) of the imaginary-axis root at a crossing end (0 for a real root
        at ``s = 0``, ``inf`` for a degree drop); ``None`` at a domain limit or search bound.
    closed : tuple of bool
        Whether each end belongs to the interval (a domain limit at which the system is stable).
    contains_value : bool
        The configured value lies in it.
    """

    lo: float | None
    hi: float | None
    lo_kind: str
    hi_kind: str
    lo_frequency_rad_s: float | None = None
    hi_frequency_rad_s: float | None = None
    closed: tuple = (False, False)
    contains_value: bool = False


@dataclass(frozen=True)
class StableIntervals:
    """All stable intervals of ``parameter`` within ``search_range``.

    Attributes
    ----------
    parameter : str
    value : float
        The configured value.
    stable_at_value : bool
    intervals : list of StableWindow
        Sorted, disjoint.
    search_range : tuple of (float or None, float or None)
        The parameter range that was examined (``None``: unbounded, examined exactly).
    exact : bool
        The list is exact over ``search_range`` (delay-free, ``Delta`` affine in ``p`` or ``1/p``).
    method : str
    tolerance : float
        Relative accuracy of the ends.
    notes : list of str
    """

    parameter: str
    value: float
    stable_at_value: bool
    intervals: list
    search_range: tuple
    exact: bool
    method: str
    tolerance: float
    notes: list = field(default_factory=list)


def _kind_of(w) -> str:
    if w is None:
        return "search_bound"
    if math.isinf(w):
        return "degree_drop"
    return "real_root" if w == 0 else "complex_pair"


def _stable_at(make, p) -> bool | None:
    try:
        return bool(stability(make(p)).stable)
    except SEARCH_ERRORS:
        return None


def _interior(a, b, p0):
    """A point strictly inside ``(a, b)`` (either may be infinite)."""
    if math.isinf(a) and math.isinf(b):
        return p0
    if math.isinf(b):
        return a + max(1.0, abs(a))
    if math.isinf(a):
        return b - max(1.0, abs(b))
    if a > 0 and b / a > 4.0:
        return math.sqrt(a * b)
    if b < 0 and a / b > 4.0:
        return -math.sqrt(a * b)
    return 0.5 * (a + b)


def _window(lo, hi, p0, lo_open, stable_fn, lo_kind, hi_kind, lo_w, hi_w) -> StableWindow:
    closed_lo = lo_kind == "domain" and not lo_open and lo is not None and bool(stable_fn(lo))
    closed_hi = hi_kind == "domain" and hi is not None and bool(stable_fn(hi))
    inside = ((lo is None or lo < p0 or (closed_lo and lo == p0)) and (hi is None or p0 < hi or (closed_hi and hi == p0)))
    return StableWindow(lo, hi, lo_kind, hi_kind, lo_w, hi_w, (closed_lo, closed_hi), inside)


def _from_pieces(breaks, kinds, freqs, verdicts, p0, lo_open, stable_fn, outer):
    """Windows from the pieces between ``breaks`` (with the outer ends ``outer``) and their
    verdicts; consecutive stable pieces stay apart (a root touches the axis between them)."""
    out = []
    edges = [outer[0]] + list(breaks) + [outer[1]]
    ekinds = [outer[2]] + list(kinds) + [outer[3]]
    efreqs = [None] + list(freqs) + [None]
    for i, ok in enumerate(verdicts):
        if not ok:
            continue
        lo, hi = edges[i], edges[i + 1]
        lo = None if (lo is not None and math.isinf(lo)) else lo
        hi = None if (hi is not None and math.isinf(hi)) else hi
        out.append(_window(lo, hi, p0, lo_open, stable_fn, ekinds[i], ekinds[i + 1], efreqs[i], efreqs[i + 1]))
    return out


def _outer(lo_dom, hi_dom, lo_s, hi_s):
    """``(lo, hi, lo_kind, hi_kind)`` of the examined range."""
    if lo_s is None:
        lo, lk = (lo_dom, "domain") if math.isfinite(lo_dom) else (-math.inf, "unbounded")
    else:
        lo, lk = (lo_dom, "domain") if lo_s <= lo_dom else (lo_s, "search_bound")
    if hi_s is None:
        hi, hk = (hi_dom, "domain") if math.isfinite(hi_dom) else (math.inf, "unbounded")
    else:
        hi, hk = (hi_dom, "domain") if hi_s >= hi_dom else (hi_s, "search_bound")
    return lo, hi, lk, hk


def _search_range(p0, lo_dom, hi_dom, max_ratio):
    scale = abs(p0) if p0 != 0 else 1.0
    if p0 > 0 and lo_dom >= 0:
        lo = p0 / max_ratio
    else:
        lo = p0 - scale * max_ratio
    return max(lo, lo_dom), min(p0 + scale * max_ratio if p0 <= 0 else p0 * max_ratio, hi_dom)


def stable_intervals(cfg, path: str, max_ratio: float = 1e3) -> StableIntervals:
    """All intervals of ``path`` on which the coupled system is stable (module docstring).

    Parameters
    ----------
    cfg : LoadedConfig
    path : str
        Dotted config path of a scalar parameter.
    max_ratio : float
        Where the list is not exact: how far to look, as a ratio to the configured value
        (``p0 / max_ratio .. p0 max_ratio``; ``p0 -+ |p0| max_ratio`` for a parameter that may
        be negative).
    """
    from ..config import get_path, param_domain

    lo_dom, hi_dom, lo_open = param_domain(cfg, path)
    p0 = float(get_path(cfg.raw, path))
    make = parametric(cfg, path)
    base = stability(make(p0))
    delayed = has_active_delays(make(p0))
    notes: list[str] = []
    cache: dict = {}

    def stable_fn(p):
        if p not in cache:
            cache[p] = _stable_at(make, p)
        return cache[p]

    if delayed and max_ratio > MAX_DELAYED_RATIO:
        max_ratio = MAX_DELAYED_RATIO
        notes.append(f"with delays each test point is a spectral eigenvalue problem: the search range is "
                     f"x{MAX_DELAYED_RATIO:g} either side of the configured value")
    got = None
    # the affine parts a, b are taken at the configured value; at an extreme one (K_h = 1e200) a is lost
    # to rounding, which the check below sees: then at p = 1, the parameter's natural unit
    refs = [p0] + ([1.0] if (lo_dom <= 1.0 <= hi_dom and p0 != 1.0) else [])
    for ref in refs:
        got = _exact_pieces(make, ref, p0, lo_dom, hi_dom, lo_open, delayed, max_ratio, stable_fn, bool(base.stable))
        if got is None or got[-1]:
            break
        notes.append(f"the crossing values found from {path} = {ref:g} do not explain the verdict at the "
                     "configured value (rounding at an extreme value)")
        got = None
    if got is not None:
        wins, lo, hi, lk, hk, more, how, _ = got
        notes += more
        exact = not delayed
        method = (f"Delta affine in {how}: imaginary-axis crossing values from Im(a(jw) conj b(jw)) = 0 and degree "
                  "drops cut the domain; each piece classified by the roots at an interior point")
        tol = 1e-12 if exact else 1e-10
        if delayed:
            notes.append("with delays the crossing frequencies were located on a frequency grid and refined by Brent's "
                         "method (two crossings closer than a grid step could merge); pieces classified by the "
                         f"spectral method within {path} = {lo:g} .. {hi:g}")
        search = (None if lk in ("domain", "unbounded") else lo, None if hk in ("domain", "unbounded") else hi)
    else:
        step = 0.05 if delayed else 0.02
        lo_s, hi_s = _search_range(p0, lo_dom, hi_dom, max_ratio)
        lo, hi, lk, hk = _outer(lo_dom, hi_dom, lo_s, hi_s)
        wins = _scan_all(make, p0, lo, hi, lk, hk, lo_open, step, stable_fn)
        exact = False
        method = ("rightmost real part sampled in geometric steps of "
                  f"{100 * step:g} %, sign changes refined by Brent's method (rtol 1e-10)")
        tol = 1e-10
        notes.append(f"Delta is not affine in {path} (nor in its reciprocal): stability was sampled in steps of "
                     f"{100 * step:g} % over {lo:g} .. {hi:g}; a stable or unstable window narrower than one step "
                     "could be missed")
        search = (None if lk in ("domain", "unbounded") else lo, None if hk in ("domain", "unbounded") else hi)
    for side, k in (("lower", lk), ("upper", hk)):
        if k == "search_bound":
            notes.append(f"the {side} end of the search is a bound ({lo if side == 'lower' else hi:g}), not a "
                         "property of the system: beyond it nothing was examined")
    if not wins:
        notes.append(f"no stable value of {path} was found" + ("" if search == (None, None) else
                     f" in {search[0] if search[0] is not None else '-inf'} .. {search[1] if search[1] is not None else 'inf'}"))
    return StableIntervals(path, p0, bool(base.stable), wins, search, exact, method, tol, notes)


def _exact_pieces(make, ref, p0, lo_dom, hi_dom, lo_open, delayed, max_ratio, stable_fn, stable0):
    """The windows from the crossing values of ``Delta = a + p b`` (``a``, ``b`` taken around ``ref``).

    Returns ``None`` when ``Delta`` is not affine in ``p`` or ``1/p``, else ``(windows, lo, hi,
    lo_kind, hi_kind, notes, how, consistent)``; ``consistent`` is false when the piece holding
    ``p0`` is classified unlike the verdict ``stable0`` at ``p0`` itself (candidates incomplete).
    """
    cands, how = _exact_candidates(make, ref, lo_dom, hi_dom)
    if cands is None:
        return None
    notes = []
    if delayed:
        lo_s, hi_s = _search_range(p0, lo_dom, hi_dom, max_ratio)
    else:
        lo_s = hi_s = None
    lo, hi, lk, hk = _outer(lo_dom, hi_dom, lo_s, hi_s)
    snap = 1e-12  # a crossing this close to a finite end is that end
    lo_in = lo + snap * max(1.0, abs(lo)) if math.isfinite(lo) else lo
    hi_in = hi - snap * max(1.0, abs(hi)) if math.isfinite(hi) else hi
    pts = sorted((c for c in cands if lo_in < c[0] < hi_in), key=lambda c: (c[0], c[2] != "crossing", c[1]))
    breaks, kinds, freqs = [], [], []
    for p, w, kind in pts:  # one break per distinct value (the first: a crossing before a degree drop)
        if breaks and abs(p - breaks[-1]) <= 1e-10 * max(1.0, abs(p)):
            continue
        breaks.append(p)
        kinds.append("degree_drop" if kind == "degree_drop" else _kind_of(w))
        freqs.append(w)
    if delayed and len(breaks) + 1 > MAX_DELAYED_PIECES:
        # keep the pieces nearest the configured value (in log distance for positive values)
        dist = lambda p: abs(math.log(p / p0)) if (p > 0 and p0 > 0) else abs(p - p0)
        keep = sorted(range(len(breaks)), key=lambda i: dist(breaks[i]))[: MAX_DELAYED_PIECES - 1]
        i0, i1 = min(keep), max(keep)
        notes.append(f"{len(breaks)} crossing values in the searched range; the {i1 - i0 + 1} nearest the "
                     "configured value were classified, the list stops at the outermost of them")
        if i0 > 0:
            lo, lk = breaks[i0 - 1], "search_bound"
        if i1 < len(breaks) - 1:
            hi, hk = breaks[i1 + 1], "search_bound"
        breaks, kinds, freqs = breaks[i0:i1 + 1], kinds[i0:i1 + 1], freqs[i0:i1 + 1]
    edges = [lo] + breaks + [hi]
    verdicts = [stable_fn(_interior(edges[i], edges[i + 1], p0)) for i in range(len(edges) - 1)]
    if any(v is None for v in verdicts):
        notes.append("the model refused the parameter at some test points; those pieces are not listed as stable")
    holding = [i for i in range(len(edges) - 1) if edges[i] < p0 < edges[i + 1]]
    consistent = not holding or verdicts[holding[0]] == stable0
    wins = _from_pieces(breaks, kinds, freqs, [bool(v) for v in verdicts], p0, lo_open, stable_fn, (lo, hi, lk, hk))
    return wins, lo, hi, lk, hk, notes, how, consistent


def _scan_points(p0, lo, hi, step):
    """Sample points over ``[lo, hi]``: geometric in ``|p|`` on each side of 0, through ``p0``."""
    scale = abs(p0) if p0 != 0 else 1.0
    pts = [p0]
    r = 1.0 + step
    tiny = scale * 1e-12
    if hi > 0:
        a = max(lo, tiny) if lo < tiny else lo
        start = max(a, tiny)
        n = int(math.ceil(math.log(hi / start) / math.log(r))) + 1 if hi > start else 1
        pts += list(np.geomspace(start, hi, max(n, 2)))
    if lo < 0:
        b = min(hi, -tiny)
        n = int(math.ceil(math.log(lo / b) / math.log(r))) + 1 if lo < b else 1
        pts += list(-np.geomspace(-b, -lo, max(n, 2)))
    if lo <= 0 <= hi:
        pts.append(0.0)
    pts += [lo, hi]
    return sorted(set(float(p) for p in pts if lo <= p <= hi and math.isfinite(p)))


def _scan_all(make, p0, lo, hi, lk, hk, lo_open, step, stable_fn):
    pts = _scan_points(p0, lo, hi, step)
    if lo_open and lk == "domain":
        pts = [p for p in pts if p > lo]

    def margin(p):
        try:
            return _margin(make, p)
        except SEARCH_ERRORS:
            return None

    m = [margin(p) for p in pts]

    def frequency(pc):
        sysc = make(pc)
        r = [stability(sysc).rightmost_root] if has_active_delays(sysc) else force_poles(sysc)
        w = float(abs(complex(r[0]).imag))
        return 0.0 if w <= 1e-9 * max(1.0, abs(complex(r[0]))) else w

    def cross(a, b, inside):
        """The crossing between ``a`` and ``b`` (``inside`` is the stable one of the two); where the
        model refuses a value on the way, the stable sample is reported as a search bound."""
        try:
            pc = brentq(lambda p: _margin(make, p), a, b, xtol=1e-300, rtol=1e-10)
            w = frequency(pc)
            return pc, _kind_of(w), w
        except SEARCH_ERRORS:
            return inside, "search_bound", None

    wins = []
    i = 0
    n = len(pts)
    while i < n:
        if m[i] is None or m[i] >= 0:
            i += 1
            continue
        j = i
        while j + 1 < n and m[j + 1] is not None and m[j + 1] < 0:
            j += 1
        if i == 0:
            a, ak, aw = (pts[0], lk, None) if lk != "unbounded" else (None, lk, None)
        elif m[i - 1] is None:
            a, ak, aw = pts[i], "search_bound", None
        else:
            a, ak, aw = cross(pts[i - 1], pts[i], pts[i])
        if j == n - 1:
            b, bk, bw = (pts[-1], hk, None) if hk != "unbounded" else (None, hk, None)
        elif m[j + 1] is None:
            b, bk, bw = pts[j], "search_bound", None
        else:
            b, bk, bw = cross(pts[j], pts[j + 1], pts[j])
        wins.append(_window(a, b, p0, lo_open, stable_fn, ak, bk, aw, bw))
        i = j + 1
    return wins
