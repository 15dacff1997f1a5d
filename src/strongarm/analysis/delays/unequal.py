"""The smallest unequal-delay loss of stability: the largest stable square of a two-delay map.

With two independent delays the first crossing along ``d1 = d2`` (the
critical delay of :func:`~.single.single_delay`) can lie far beyond the
nearest crossing off the diagonal.  The quantity a designer needs is the
largest ``d`` such that every ``0 <= d1, d2 <= d`` is stable:

``d_sq = min over the stability crossing curves of max(d1, d2)``

(a point of a crossing curve has roots ``+-jw`` on the imaginary axis, so no
square reaching it is asymptotically stable; a square free of curves keeps the
origin's count, zero).  The polyline's best point is refined on the curve's own
parametrisation (bounded Brent on ``max(d1, d2)``, to ``xtol`` in the branch
parameter).
Units: seconds, rad/s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from ...errors import AnalysisError
from .two import TwoDelayMap

__all__ = ["StableSquare", "stable_square"]


@dataclass(frozen=True)
class StableSquare:
    """Largest square ``[0, d]^2`` of stable delays of a two-delay map.

    Attributes
    ----------
    d_s : float or None
        Every ``d1, d2 <= d_s`` is stable (s); None when no crossing curve lies in
        the box (then stable in the whole box, at least).
    point_s : (float, float) or None
        The delays ``(d1, d2)`` (s) of the nearest crossing, ``max(d1, d2) = d_s``.
    frequency_rad_s : float or None
        The crossing frequency there.
    box_s : (float, float)
        The map's box (s); the answer holds when ``d_s`` is below both sides.
    notes : tuple of str
    """

    d_s: float | None
    point_s: tuple | None
    frequency_rad_s: float | None
    box_s: tuple
    notes: tuple = ()


def stable_square(m: TwoDelayMap, xtol: float = 1e-12) -> StableSquare:
    """The largest stable square of ``m`` (see the module docstring).

    Raises :class:`AnalysisError` when the origin of the map is not stable (no
    stable square exists).
    """
    if not m.stable_at_origin:
        raise AnalysisError("the map's origin is not stable: no stable square of delays", "P")
    notes = []
    best = None
    for c in m.curves:
        f = np.maximum(c.points[:, 0], c.points[:, 1])
        i = int(np.argmin(f))
        cand = (float(f[i]), float(c.points[i, 0]), float(c.points[i, 1]), float(c.points[i, 2]))
        if c._trace:
            tq = c._trace[3]
            lo, hi = tq[max(i - 1, 0)], tq[min(i + 1, len(tq) - 1)]
            if hi > lo:
                g = lambda t: float(np.maximum(*c.at_parameter(t)[:2]))  # noqa: E731
                r = minimize_scalar(g, bounds=(lo, hi), method="bounded", options={"xatol": xtol * max(1.0, abs(hi))})
                if r.fun < cand[0]:
                    a, b, w = c.at_parameter(r.x)
                    cand = (float(r.fun), float(a), float(b), float(w))
        if best is None or cand[0] < best[0]:
            best = cand
    box = (m.d1_max, m.d2_max)
    if best is None:
        notes.append(f"no crossing curve in the box [0, {box[0]:.6g}] x [0, {box[1]:.6g}] s: stable in all of it")
        return StableSquare(None, None, None, box, tuple(notes))
    d, a, b, w = best
    if d > min(box) * (1 + 1e-12):
        notes.append(f"the nearest crossing lies beyond the smaller side of the box ({min(box):.6g} s): "
                     f"stable for every d1, d2 <= {min(box):.6g} s at least")
    notes.append("the largest square [0, d]^2 of stable delays: the nearest point of a crossing curve in "
                 "max(d1, d2), refined on the curve's parametrisation")
    return StableSquare(float(d), (a, b), w, box, tuple(notes))
