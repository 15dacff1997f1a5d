"""Two independent delays: stability crossing curves (Gu, Niculescu and Chen 2005).

``P = a0(s) + a1(s) e^{-s d1} + a2(s) e^{-s d2}``: the crossing set, the
triangle branches followed over each of its intervals, clipped to the box,
with the crossing direction at every point.  See :func:`two_delay_map`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ... import _poly
from ...delay import QPoly
from ...errors import AnalysisError, ModelError, NotSupportedError
from .._spectral import abs2_in_u, check_qpoly, check_retarded, scale_polys
from ._terms import TWO_PI, _strip_persistent, _zero_delay_state
from .region import COLUMNS, RegionCounts, column_counts, curve_segments, path_counts


@dataclass(frozen=True, eq=False)
class CrossingCurve:
    """One polyline of a stability crossing curve, clipped to the box.

    Attributes
    ----------
    points : ndarray, shape (M, 3)
        Columns ``d1`` (s), ``d2`` (s), ``w`` (rad/s): at each point
        ``P(+-jw; d1, d2) = 0``.  Equally spaced in arc length (in box-
        normalised coordinates).
    normals : ndarray, shape (M, 2)
        Unit vector along ``grad Re s`` in the ``(d1, d2)`` plane: crossing the
        curve along it moves the pair ``+-jw`` into the right half-plane.
    unstable_side : int
        +1 if the normals point to the left of the direction of traversal
        everywhere, -1 to the right, 0 if it changes (a degenerate point).
    interval_rad_s : (float, float)
        The interval of the crossing set the curve belongs to.
    k : (int, int)
        The branch offsets ``(k1, k2)`` (multiples of ``2 pi / w``).
    closed : bool
        The polyline is a closed loop inside the box.
    """

    points: np.ndarray
    normals: np.ndarray
    unstable_side: int
    interval_rad_s: tuple
    k: tuple
    closed: bool
    _trace: tuple = field(default=(), repr=False)  # (family, k1, k2, t of each point), scaled units

    def at_parameter(self, t):
        """``(d1, d2, w)`` (s, s, rad/s) on the exact curve at branch parameters ``t``
        (between those of neighbouring points); for refining a point of the polyline."""
        fam, k1, k2, _tq, rho = self._trace
        d1, d2, w = fam.point(np.asarray(t, dtype=float), k1, k2)
        return d1 / rho, d2 / rho, w * rho


@dataclass(frozen=True, eq=False)
class TwoDelayMap:
    """Stability crossing curves in the ``(d1, d2)`` plane.

    Attributes
    ----------
    names : (str, str)
    d1_max, d2_max : float
        The box ``[0, d1_max] x [0, d2_max]`` (s).
    curves : tuple of CrossingCurve
    crossing_set_rad_s : tuple of (float, float)
        Intervals of the crossing set ``Omega`` (rad/s).
    unstable_at_origin : int
        Unstable roots at ``d1 = d2 = 0``.
    stable_at_origin : bool
    region : RegionCounts or None
        The number of unstable roots on every interval of ``d2`` between two
        crossings, on columns of ``d1`` (:func:`.region.column_counts`): the
        stable set wherever it lies (connected to the origin or not).  Exact
        in ``d2``, sampled in ``d1`` at the column width.
    persistent_roots_rad_s : tuple of complex
    scale_rad_s : float
    notes : tuple of str
    """

    names: tuple
    d1_max: float
    d2_max: float
    curves: tuple
    crossing_set_rad_s: tuple
    unstable_at_origin: int
    stable_at_origin: bool
    region: RegionCounts | None
    persistent_roots_rad_s: tuple
    scale_rad_s: float
    notes: tuple = ()
    zero_root_pinned: bool = False
    _segments: tuple = field(default=(), repr=False)

    # ------------------------------------------------------------------ queries
    def unstable_count(self, d1, d2) -> np.ndarray:
        """Number of roots with ``Re s > 0`` at ``(d1, d2)`` (vectorised).

        Counted from the origin along the straight segment to the point: every
        crossing curve met adds 2 if the segment goes to the curve's unstable
        side, subtracts 2 otherwise.  Exact for points farther from a curve
        than the polyline's chord error; undefined on a curve.
        """
        d1 = np.asarray(d1, dtype=float)
        d2 = np.asarray(d2, dtype=float)
        b1, b2 = np.broadcast_arrays(d1, d2)
        if np.any((b1 < 0) | (b2 < 0) | (b1 > self.d1_max * (1 + 1e-12)) | (b2 > self.d2_max * (1 + 1e-12))):
            raise AnalysisError("query points must lie in the box of the map", "d1, d2")
        q = np.stack([b1.ravel(), b2.ravel()], axis=1)
        return path_counts(q, self.unstable_at_origin, self._segments).reshape(b1.shape)

    def stable(self, d1, d2) -> np.ndarray:
        """True where every root has ``Re s < 0`` (vectorised; see :meth:`unstable_count`)."""
        if self.persistent_roots_rad_s or self.zero_root_pinned:
            return np.zeros(np.broadcast(np.asarray(d1), np.asarray(d2)).shape, dtype=bool)
        return self.unstable_count(d1, d2) == 0

    def rows(self) -> np.ndarray:
        """All curve points as rows ``[curve, d1_s, d2_s, w_rad_s, n1, n2]`` (for CSV)."""
        parts = []
        for i, c in enumerate(self.curves):
            parts.append(np.column_stack([np.full(len(c.points), i), c.points, c.normals]))
        return np.vstack(parts) if parts else np.zeros((0, 6))



def _two_terms(P: QPoly, names) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    check_qpoly(P)
    if isinstance(names, str) or len(tuple(names)) != 2:
        raise ModelError(f"names must be a pair of delay names, got {names!r}", "names")
    names = tuple(names)
    if names[0] == names[1]:
        raise ModelError(f"the two delay names must differ, got {names!r}", "names")
    used = P.delay_names_used()
    extra = [nm for nm in used if nm not in names]
    if extra:
        raise NotSupportedError(
            f"P has delays {extra} besides {names}; fix them (QPoly.substitute) first", "names"
        )
    for nm in names:
        if nm not in used:
            raise NotSupportedError(
                f"delay {nm!r} does not appear in P: one delay only, use single_delay", "names"
            )
    idx = [P.names.index(nm) for nm in names]
    a: dict[tuple[int, int], np.ndarray] = {}
    for e, c in P.terms.items():
        k = (e[idx[0]], e[idx[1]])
        if k not in ((0, 0), (1, 0), (0, 1)):
            raise NotSupportedError(
                f"term with exp(-s ({k[0]} {names[0]} + {k[1]} {names[1]})): two_delay_map handles "
                f"P = a0(s) + a1(s) exp(-s {names[0]}) + a2(s) exp(-s {names[1]}) only",
                "P",
            )
        a[k] = _poly.add(a[k], c) if k in a else c
    a0 = a.get((0, 0), np.zeros(1))
    a1, a2 = a[(1, 0)], a[(0, 1)]
    check_retarded(a0, [a1, a2])
    return a0, a1, a2


def _crossing_set(a0, a1, a2) -> tuple[list[tuple[float, float]], list[str]]:
    """Intervals of Omega (scaled units) from the real roots of the Heron polynomial."""
    A0, A1, A2 = abs2_in_u(a0), abs2_in_u(a1), abs2_in_u(a2)
    t = _poly.sub(_poly.sub(A0, A1), A2)
    h = _poly.sub(_poly.mul(t, t), 4.0 * _poly.mul(A1, A2))
    h = h / np.max(np.abs(h))
    notes = []
    us = []
    if _poly.degree(h) >= 1:
        for u in _poly.roots(h):
            if u.real > 0 and abs(u.imag) <= 1e-7 * abs(u):
                us.append(u.real)
    us = sorted(us)
    # merge numerically equal roots
    pts: list[float] = []
    for u in us:
        if not pts or u - pts[-1] > 1e-10 * u:
            pts.append(u)
    # polish each end on the triangle side that degenerates there, evaluated
    # directly (the expanded Heron polynomial loses digits to cancellation)
    pts = [_polish_end(a0, a1, a2, math.sqrt(u)) ** 2 for u in pts]
    for u in pts:
        m = [abs(_poly.polyval(c, 1j * math.sqrt(u))) for c in (a0, a1, a2)]
        if min(m[1], m[2]) <= 1e-12 * sum(m):
            raise NotSupportedError(
                "a1(jw) or a2(jw) vanishes on the crossing set (at an end of it): the crossing set "
                "then contains whole lines d1 = const or d2 = const, which two_delay_map does not handle",
                "P",
            )
    edges = [0.0] + pts
    out = []
    for i in range(len(edges)):
        lo = edges[i]
        hi = edges[i + 1] if i + 1 < len(edges) else None
        if hi is None:
            continue  # h -> +inf for retarded P
        mid = 0.5 * (lo + hi)
        if _poly.polyval(h, mid) < 0:
            if out and abs(out[-1][1] - math.sqrt(lo)) <= 1e-12 * max(1.0, math.sqrt(lo)):
                notes.append(f"touching intervals of the crossing set at w = {math.sqrt(lo):.6g} (scaled)")
                out[-1] = (out[-1][0], math.sqrt(hi))
            else:
                out.append((math.sqrt(lo), math.sqrt(hi)))
    return out, notes


def _abs_jw(c: list, x: float) -> float:
    """``|c(jx)|`` for one frequency (Horner in Python complex arithmetic: a scalar is cheaper so
    than through numpy)."""
    s = 1j * x
    v = 0j
    for ck in c:
        v = v * s + ck
    return abs(v)


def _polish_end(a0, a1, a2, w: float) -> float:
    cs = [[float(ck) for ck in c] for c in (a0, a1, a2)]

    def sides(x):
        m = [_abs_jw(c, x) for c in cs]
        return [m[0] - m[1] - m[2], m[1] - m[0] - m[2], m[2] - m[0] - m[1]], sum(m)

    f, tot = sides(w)
    k = int(np.argmin(np.abs(f)))
    g = lambda x: sides(x)[0][k]  # noqa: E731
    h = 1e-7 * w
    lo, hi = w - h, w + h
    glo, ghi = g(lo), g(hi)
    if glo * ghi > 0:
        return w
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        gm = g(mid)
        if gm == 0:
            return mid
        if (gm > 0) == (glo > 0):
            lo, glo = mid, gm
        else:
            hi = mid
        if hi - lo <= 2e-16 * w:
            break
    return 0.5 * (lo + hi)


def _even_odd(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients (highest first, in ``x = -w^2``) of ``Re a(jw)`` and of ``Im a(jw) / w``.

    ``a(jw) = sum_k c_k (jw)^k``: the even powers give ``sum c_{2i} x^i``, the odd ones
    ``w sum c_{2i+1} x^i`` -- exact rearrangement, real arithmetic only.
    """
    low = np.asarray(c, dtype=float)[::-1]  # lowest power first
    return low[0::2][::-1].copy(), low[1::2][::-1].copy()


class _JwValues:
    """``a0, a1, a2`` at ``s = jw``, vectorised over ``w`` (real Horner on their even and odd
    parts in ``x = -w^2``, all three polynomials in one pass)."""

    def __init__(self, polys):
        eo = [_even_odd(c) for c in polys]
        ne = max(len(e) for e, _ in eo)
        no = max(len(o) for _, o in eo)
        self.E = np.zeros((3, ne))
        self.O = np.zeros((3, max(no, 1)))
        for i, (e, o) in enumerate(eo):
            self.E[i, ne - len(e):] = e
            if len(o):
                self.O[i, self.O.shape[1] - len(o):] = o

    def __call__(self, w):
        """``(re, im)``, each ``(3,) + w.shape``: real and imaginary parts of ``a_i(jw)``."""
        w = np.asarray(w, dtype=float)
        shape, w = w.shape, w.ravel()
        x = -(w * w)
        re = np.empty((3, w.size))
        re[:] = self.E[:, :1]
        for k in range(1, self.E.shape[1]):
            re *= x
            re += self.E[:, k:k + 1]
        im = np.empty((3, w.size))
        im[:] = self.O[:, :1]
        for k in range(1, self.O.shape[1]):
            im *= x
            im += self.O[:, k:k + 1]
        im *= w
        return re.reshape((3,) + shape), im.reshape((3,) + shape)


#: Largest number of parameters :meth:`_Family.at` evaluates in one pass.
EVAL_CHUNK = 4096


class _Family:
    """The two triangle branches over one interval of the crossing set (scaled units)."""

    def __init__(self, polys, wl, wr, n_base=2048):
        self.a0, self.a1, self.a2 = polys
        self._jw = _JwValues(polys)
        self.wl, self.wr = float(wl), float(wr)
        self.open = self.wl == 0.0
        if self.open:
            x = np.linspace(0.0, 1.0, n_base)[1:-1]
            t = np.pi * (1.0 - np.cos(np.pi * x))
            g = np.geomspace(1e-9, 1e-2, 200) * 2 * np.pi
            t = np.unique(np.concatenate([g, t, 2 * np.pi - g]))
        else:
            t = np.linspace(0.0, 2 * np.pi, n_base)
        self.t = t
        w, al1, al2 = self._raw(t)
        self.al1 = np.unwrap(al1)
        self.al2 = np.unwrap(al2)
        self.w = w
        self.m = (
            int(round((self.al1[-1] - self.al1[0]) / TWO_PI)) if not self.open else 0,
            int(round((self.al2[-1] - self.al2[0]) / TWO_PI)) if not self.open else 0,
        )

    def _raw(self, t):
        t = np.asarray(t, dtype=float)
        # (1 - cos t)/2 written as sin^2(t/2): exact near t = 0, where 1 - cos t rounds to 0 (w = 0)
        w = self.wl + (self.wr - self.wl) * np.sin(0.5 * t) ** 2
        sig = np.where(np.mod(t, TWO_PI) <= np.pi, 1.0, -1.0)
        (x0, x1, x2), (y0, y1, y2) = self._jw(w)
        # q_i = a_i / a0 = (x_i + j y_i) conj(a0) / |a0|^2 (scaled units: no overflow in the squares)
        with np.errstate(divide="ignore", invalid="ignore"):
            n0 = x0 * x0 + y0 * y0
            r1s = (x1 * x1 + y1 * y1) / n0
            r2s = (x2 * x2 + y2 * y2) / n0
            r1 = np.sqrt(r1s)
            c1 = np.clip((r2s - 1.0 - r1s) / (2.0 * r1), -1.0, 1.0)
        arg1 = np.arctan2(y1 * x0 - x1 * y0, x1 * x0 + y1 * y0)
        arg2 = np.arctan2(y2 * x0 - x2 * y0, x2 * x0 + y2 * y0)
        phi1 = sig * np.arccos(c1)
        # the third side closes the triangle: 1 + r1 e^{j phi1} + r2 e^{j phi2} = 0.
        # Taking phi2 from the closure (not from its own arccos) keeps the
        # residual at rounding level where the triangle degenerates and arccos
        # turns a 1e-16 error in the cosine into 1e-8 in the angle.
        # (cos phi1 = c1, sin phi1 = sig sqrt((1 - c1)(1 + c1)).)
        phi2 = np.arctan2(-r1 * sig * np.sqrt((1.0 - c1) * (1.0 + c1)), -1.0 - r1 * c1)
        return w, arg1 - phi1, arg2 - phi2

    def at(self, t):
        """w, alpha1, alpha2 on the continuous (unwrapped) branch at parameters t."""
        t = np.asarray(t, dtype=float)
        if t.size <= EVAL_CHUNK:
            return self._at(t)
        # in chunks: the many temporaries of one evaluation then stay in cache (twice as fast)
        flat = t.ravel()
        out = np.empty((3, flat.size))
        for i in range(0, flat.size, EVAL_CHUNK):
            out[:, i:i + EVAL_CHUNK] = self._at(flat[i:i + EVAL_CHUNK])
        return tuple(o.reshape(t.shape) for o in out)

    def _at(self, t):
        if self.open:
            tt = t
            shift1 = shift2 = 0.0
        else:
            k = np.floor(t / TWO_PI)
            tt = t - k * TWO_PI
            shift1, shift2 = k * TWO_PI * self.m[0], k * TWO_PI * self.m[1]
        w, r1, r2 = self._raw(tt)
        g1 = np.interp(tt, self.t, self.al1)
        g2 = np.interp(tt, self.t, self.al2)
        a1 = r1 + TWO_PI * np.round((g1 - r1) / TWO_PI) + shift1
        a2 = r2 + TWO_PI * np.round((g2 - r2) / TWO_PI) + shift2
        return w, a1, a2

    def point(self, t, k1, k2):
        w, a1, a2 = self.at(t)
        with np.errstate(divide="ignore", invalid="ignore"):
            return (a1 + TWO_PI * k1) / w, (a2 + TWO_PI * k2) / w, w


def _grad_re_s(polys, w, d1, d2):
    """Gradient of Re s with respect to (d1, d2) at s = jw (scaled units)."""
    a0, a1, a2 = polys
    s = 1j * np.asarray(w)
    e1 = np.exp(-s * d1)
    e2 = np.exp(-s * d2)
    v1 = _poly.polyval(a1, s)
    v2 = _poly.polyval(a2, s)
    Ps = (_poly.polyval(_poly.derivative(a0), s)
          + (_poly.polyval(_poly.derivative(a1), s) - d1 * v1) * e1
          + (_poly.polyval(_poly.derivative(a2), s) - d2 * v2) * e2)
    g1 = (s * v1 * e1 / Ps).real  # -P_d1 / P_s with P_d1 = -s a1 e1
    g2 = (s * v2 * e2 / Ps).real
    return np.stack([g1, g2], axis=-1)


#: Largest points per crossing curve of a two-delay map.
MAX_POINTS_PER_CURVE = 100_000
#: Largest number of points (branches x points per curve) a two-delay map may trace.
MAX_MAP_POINTS = 20_000_000


def two_delay_map(
    P: QPoly,
    names: Sequence[str] = ("d1", "d2"),
    d1_max: float | None = None,
    d2_max: float | None = None,
    points_per_curve: int = 500,
    *,
    region: bool = True,
    columns: int = COLUMNS,
    max_points: int = MAX_MAP_POINTS,
) -> TwoDelayMap:
    """Stability crossing curves of ``a0 + a1 e^{-s d1} + a2 e^{-s d2}`` in a box.

    Method (Gu, Niculescu and Chen, J. Math. Anal. Appl. 311, 2005): at
    ``s = jw`` the three terms ``a0``, ``a1 e^{-jw d1}``, ``a2 e^{-jw d2}``
    must close a triangle.  That is possible exactly on the crossing set
    ``Omega = {w > 0: |a1| + |a2| >= |a0|, ||a1| - |a2|| <= |a0|}``, found as
    the sign of the Heron polynomial
    ``(A0 - A1 - A2)^2 - 4 A1 A2 <= 0`` in ``u = w^2`` (``Ai = |a_i(jw)|^2``);
    its real roots are the interval ends.  On each interval the two
    orientations of the triangle give

    ``d1 = (arg(a1/a0) - phi1 + 2 pi k1) / w``,
    ``d2 = (arg(a2/a0) - phi2 + 2 pi k2) / w``,

    ``phi1 = +-arccos((|a2|^2 - |a0|^2 - |a1|^2) / (2 |a0| |a1|))`` and
    ``phi2 = arg(-1 - |a1/a0| e^{j phi1})`` (the closure of the triangle,
    ``= -+arccos((|a1|^2 - |a0|^2 - |a2|^2) / (2 |a0| |a2|))``, but exact to
    rounding where the triangle degenerates).

    Both orientations are traversed as one loop with
    ``w = wl + (wr - wl)(1 - cos t)/2`` (which removes the square-root
    behaviour at the interval ends), branches unwrapped continuously, every
    ``(k1, k2)`` that reaches the box kept, the pieces clipped exactly at the
    box by bisection and resampled uniformly in arc length.  The direction at
    each point is ``grad Re s = (Re(-P_d1/P_s), Re(-P_d2/P_s))``.

    Parameters
    ----------
    P : QPoly
    names : pair of str
        The two delays, in the order of the axes.
    d1_max, d2_max : float
        The box (s); both required.
    points_per_curve : int
        Points of every output polyline (>= 2).
    region : bool
        Also count the unstable roots on every region of the box
        (:class:`~.region.RegionCounts`, the shading of the map).
    columns : int
        Columns of ``d1`` for ``region`` (the count is exact along each).
    max_points : int
        The most points (branches in the box x ``points_per_curve``, estimated from the crossing
        set before any is traced) the map may trace; a larger box is refused
        (:class:`~strongarm.errors.ModelError` on ``d1_max``).  Default :data:`MAX_MAP_POINTS`;
        callers that answer while a person waits pass less (the designer).

    Raises
    ------
    NotSupportedError
        Other structures (a term in ``e^{-s(d1+d2)}``, ``e^{-2 s d1}``, a
        third delay, a missing delay), neutral or advanced ``P``.
    """
    if d1_max is None or d2_max is None:
        raise ModelError("d1_max and d2_max are required", "d1_max")
    D1p, D2p = float(d1_max), float(d2_max)
    for nm, v in (("d1_max", D1p), ("d2_max", D2p)):
        if not np.isfinite(v) or v <= 0:
            raise ModelError(f"must be a positive number, got {v}", nm)
    ppc = int(points_per_curve)
    if ppc < 2 or ppc > MAX_POINTS_PER_CURVE:
        raise ModelError(f"must be between 2 and {MAX_POINTS_PER_CURVE}, got {points_per_curve}", "points_per_curve")
    names = tuple(names)
    a0, a1, a2 = _two_terms(P, names)
    a0s, (a1s, a2s), rho = scale_polys(a0, [a1, a2])
    notes: list[str] = []
    sc, persistent = _strip_persistent({0: a0s, 1: a1s, 2: a2s}, notes, rho)
    polys = (sc[0], sc[1], sc[2])
    D1, D2 = D1p * rho, D2p * rho
    zero_pinned, _r0, _tol0, n0, axis0 = _zero_delay_state(polys)
    if zero_pinned:
        notes.append("P(0) = 0 for all delays: a root stays at s = 0; never asymptotically stable")
    stable0 = n0 == 0 and not axis0 and not persistent and not zero_pinned

    intervals, cs_notes = _crossing_set(*polys)
    notes.extend(cs_notes)
    # the box holds about (w D1 / 2 pi)(w D2 / 2 pi) branches per interval: refuse a box so large
    # that tracing them would not finish (rather than run out of memory)
    branches = sum((wr * D1 / TWO_PI + 2) * (wr * D2 / TWO_PI + 2) for wl, wr in intervals if math.isfinite(wr))
    if branches * ppc > max_points:
        raise ModelError(
            f"the box [0, {D1p:g}] x [0, {D2p:g}] s holds about {branches:.3g} crossing-curve branches "
            f"({branches * ppc:.3g} points at {ppc} per curve, more than {max_points:.3g}); shrink the box "
            "or the points per curve", "d1_max")
    curves: list[CrossingCurve] = []
    for wl, wr in intervals:
        fam = _Family(polys, wl, wr)
        curves.extend(_pieces(fam, polys, _clip_pieces(fam, _branch_pieces(fam, D1, D2), D1, D2), D1, D2, ppc, rho))
    segs = curve_segments(curves, D1p, D2p)
    counts = None
    if region:
        counts = _region_counts(n0, segs, D1p, D2p, columns, bool(persistent) or zero_pinned, stable0, notes)
    if not intervals:
        notes.append("empty crossing set: stability does not depend on the delays")
    return TwoDelayMap(
        names=names,
        d1_max=D1p,
        d2_max=D2p,
        curves=tuple(curves),
        crossing_set_rad_s=tuple((float(a * rho), float(b * rho)) for a, b in intervals),
        unstable_at_origin=n0,
        stable_at_origin=bool(stable0),
        region=counts,
        persistent_roots_rad_s=tuple(complex(p * rho) for p in persistent),
        scale_rad_s=float(rho),
        notes=tuple(notes),
        zero_root_pinned=bool(zero_pinned),
        _segments=segs,
    )


def _region_counts(n0, segs, D1, D2, columns, never_stable, stable0, notes) -> RegionCounts:
    """The counts of :func:`.region.column_counts`, with what they assume in ``notes``."""
    ncol = int(columns)
    if ncol < 1 or ncol > 100_000:
        raise ModelError(f"must be between 1 and 100000, got {columns}", "columns")
    rc = column_counts(n0, segs, D1, D2, ncol, never_stable)
    notes.append(
        f"stable set: unstable-root counts carried from the origin across the crossing curves by their "
        f"directions, exact in d2 on {ncol} columns of d1 (width {rc.width_s:.3g} s, sampled in d1)"
    )
    if not rc.consistent:
        notes.append("the root counts of the map are inconsistent (a negative count, or two paths to one point "
                     "disagree): a crossing curve was missed; check points with rightmost_roots")
    if not stable0 and not never_stable:
        notes.append(f"the origin is not stable ({n0} root{'s' if n0 != 1 else ''} in the right half-plane at d1 = d2 = 0)"
                     + ("; some regions of the box have no unstable root" if rc.stable_intervals() else ""))
    return rc


def _branch_pieces(fam: _Family, D1, D2) -> list[tuple[int, int, int, int, bool]]:
    """The runs of base-grid points of every branch ``(k1, k2)`` that lie in the box (scaled):
    ``(k1, k2, i0, i1, full_loop)``; a run through the seam of a closed family is joined."""
    tb, wb = fam.t, fam.w
    k1s = range(int(math.ceil(np.min(-fam.al1 / TWO_PI) - 1e-12)),
                int(math.floor(np.max((wb * D1 - fam.al1) / TWO_PI) + 1e-12)) + 1)
    k2s = range(int(math.ceil(np.min(-fam.al2 / TWO_PI) - 1e-12)),
                int(math.floor(np.max((wb * D2 - fam.al2) / TWO_PI) + 1e-12)) + 1)
    pieces: list[tuple[int, int, int, int, bool]] = []
    for k1 in k1s:
        for k2 in k2s:
            d1b = (fam.al1 + TWO_PI * k1) / wb
            d2b = (fam.al2 + TWO_PI * k2) / wb
            inside = (d1b >= 0) & (d1b <= D1) & (d2b >= 0) & (d2b <= D2)
            if not np.any(inside):
                continue
            runs = _runs(inside)
            wrap = (not fam.open) and fam.m == (0, 0) and inside[0] and inside[-1] and len(runs) > 1
            if wrap:
                first = runs.pop(0)
                last = runs.pop(-1)
                runs.append((last[0], first[1] + len(tb) - 1))
            full_loop = (not fam.open) and fam.m == (0, 0) and bool(np.all(inside))
            for i0, i1 in runs:
                pieces.append((k1, k2, i0, i1, full_loop))
    return pieces


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    idx = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    return [(int(a), int(b) - 1) for a, b in zip(idx[0::2], idx[1::2])]


#: A crossing curve's end on the box: the base-grid step that holds it is cut into
#: ``BOX_SPLIT`` equal parts ``BOX_PASSES`` times (32^9 = 2^45: the bracket of 45 halvings).
BOX_SPLIT, BOX_PASSES = 32, 9


def _bisect_box(fam: _Family, a, b, k1, k2, D1, D2):
    """The box crossing of the branches ``(k1, k2)`` between ``t = a`` (inside the box) and
    ``t = b`` (outside), to ``|b - a| / 2^45``; returns the inside end of the final bracket.

    Each pass evaluates :data:`BOX_SPLIT` - 1 equally spaced points of every bracket in one call of
    :meth:`_Family.point` and keeps the part between the last inside point before the first
    outside one and that point (a 32-way bisection: the first crossing seen from ``a``).
    """
    n = len(a)
    rows = np.arange(n)
    frac = np.arange(1, BOX_SPLIT) / BOX_SPLIT
    for _ in range(BOX_PASSES):
        m = a[:, None] + (b - a)[:, None] * frac
        d1, d2, _w = fam.point(m, k1[:, None], k2[:, None])
        out = np.maximum(np.maximum(-d1, d1 - D1), np.maximum(-d2, d2 - D2)) > 0
        j = np.where(out.any(axis=1), np.argmax(out, axis=1), BOX_SPLIT - 1)  # first outside (or b)
        ends = np.concatenate([a[:, None], m, b[:, None]], axis=1)
        a, b = ends[rows, j], ends[rows, j + 1]
    return a


def _clip_pieces(fam: _Family, pieces, D1, D2):
    """Parameter ranges of the pieces, each end moved to the exact box crossing.

    All ends are refined together (:func:`_bisect_box`, to 2^-45 of a base-grid step).  Ends at
    the family's own parameter limits are seams with the next ``(k1, k2)``, or
    ``w -> 0`` on an open interval, and are kept.
    """
    tb = fam.t
    nb = len(tb)

    def tval(i):
        # an index beyond the base grid wraps around the loop (closed families only)
        return tb[i] if i < nb else tb[i - (nb - 1)] + TWO_PI

    t_in, t_out, kk1, kk2, slot = [], [], [], [], []
    ranges = []
    for pi, (k1, k2, i0, i1, full) in enumerate(pieces):
        ranges.append([tval(i0), tval(i1)])
        if full:
            continue
        if i0 > 0:
            t_in.append(tval(i0)); t_out.append(tval(i0 - 1)); kk1.append(k1); kk2.append(k2); slot.append((pi, 0))
        last = nb - 1 if i1 < nb else 2 * (nb - 1)
        if i1 < last:
            t_in.append(tval(i1)); t_out.append(tval(i1 + 1)); kk1.append(k1); kk2.append(k2); slot.append((pi, 1))
    if t_in:
        a = _bisect_box(fam, np.array(t_in), np.array(t_out), np.array(kk1), np.array(kk2), D1, D2)
        for (pi, e), v in zip(slot, a):
            ranges[pi][e] = float(v)
    return [(k1, k2, ranges[pi][0], ranges[pi][1], full) for pi, (k1, k2, _i0, _i1, full) in enumerate(pieces)]


def _pieces(fam: _Family, polys, clipped, D1, D2, ppc, rho) -> list[CrossingCurve]:
    """The crossing curves of the clipped pieces ``(k1, k2, ta, tb, full_loop)`` of one family,
    every piece resampled to ``ppc`` points equally spaced in arc length (box-normalised
    coordinates, measured on ``max(8 ppc, 2000)`` points of the exact branch).  All pieces of the
    family are evaluated together (one pass of :meth:`_Family.point` for the dense points, one for
    the output points)."""
    if not clipped:
        return []
    k1 = np.array([c[0] for c in clipped], dtype=float)[:, None]
    k2 = np.array([c[1] for c in clipped], dtype=float)[:, None]
    ta = np.array([c[2] for c in clipped])
    tb_ = np.array([c[3] for c in clipped])
    nf = max(8 * ppc, 2000)
    tq = np.empty((len(clipped), ppc))
    for i in range(len(clipped)):  # piece by piece: the dense arrays stay in cache
        tf = np.linspace(ta[i], tb_[i], nf)
        d1, d2, _ = fam.point(tf, k1[i, 0], k2[i, 0])
        seg = np.hypot(np.diff(d1) / D1, np.diff(d2) / D2)
        seg = np.where(np.isfinite(seg), seg, 0.0)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        if cum[-1] > 0:
            tq[i] = np.interp(np.linspace(0.0, cum[-1], ppc), cum, tf)
        else:
            tq[i] = np.linspace(ta[i], tb_[i], ppc)
    d1, d2, w = fam.point(tq, k1, k2)
    if not (np.all(np.isfinite(d1)) and np.all(np.isfinite(d2))):
        raise AnalysisError("a crossing curve could not be evaluated (degenerate triangle)", "P")
    d1 = np.clip(d1, 0.0, D1)
    d2 = np.clip(d2, 0.0, D2)
    g = _grad_re_s(polys, w, d1, d2)  # (pieces, ppc, 2)
    nrm = g / np.maximum(np.linalg.norm(g, axis=2, keepdims=True), 1e-300)
    tan = np.gradient(np.stack([d1, d2], axis=2), axis=1)
    cross = tan[..., 0] * nrm[..., 1] - tan[..., 1] * nrm[..., 0]
    out = []
    for i, (kk1, kk2, _ta, _tb, full_loop) in enumerate(clipped):
        side = 1 if np.all(cross[i] > 0) else (-1 if np.all(cross[i] < 0) else 0)
        out.append(CrossingCurve(
            points=np.column_stack([d1[i] / rho, d2[i] / rho, w[i] * rho]),
            normals=nrm[i],
            unstable_side=side,
            interval_rad_s=(fam.wl * rho, fam.wr * rho),
            k=(int(kk1), int(kk2)),
            closed=bool(full_loop),
            _trace=(fam, int(kk1), int(kk2), tq[i], float(rho)),
        ))
    return out
