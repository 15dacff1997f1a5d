"""The stable range of a factor on the loop's command (gain margins both ways).

A loop whose command is scaled by a factor ``k > 0`` is stable on a union of
intervals of ``k``.  :func:`factor_range` finds them for a stability margin
``m(k)`` (``< 0`` stable, continuous in ``k``: the spectral radius minus one
of a discrete loop, or the largest real part of a continuous one's
eigenvalues):

1. ``m`` is evaluated on a logarithmic grid of ``k`` from ``k_min`` to ``k_max``
   (``per_decade`` points a decade, ``k = 1`` one of them) and at ``k = 0``
   (the loop without its command: the plant alone);
2. every sign change between neighbouring grid points is a bracketed change of
   stability, located by Brent's method on ``log k`` to ``rtol`` relative;
3. the stable intervals are read from the located boundaries.  The first one
   starts at ``0`` when the loop is stable at ``k = 0`` and at ``k_min``; the
   last one is open (``None``) when the loop is stable at ``k_max``.

A margin may be NaN: undecided, the eigenvalue nearest the boundary lies within
round-off of it (at extreme factors the loop matrix's norm makes it inexact).
The search then keeps to the decided grid points around ``k = 1`` and says
where it stopped; ``k_min``/``k_max`` of the result are the decided range.

What is only sampled (the notes say so): a stability window (or an unstable
window) narrower than one grid step, ``10**(1/per_decade)``, can be missed
between two grid points of the same sign, and nothing is claimed beyond
``k_max`` or between ``0`` and ``k_min`` (there the verdicts at both ends are
compared; when they differ a boundary below ``k_min`` is reported as not
located).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

__all__ = ["FactorRange", "factor_range", "K_MIN", "K_MAX", "PER_DECADE", "RTOL"]

K_MIN = 1e-16
K_MAX = 1e16
PER_DECADE = 8
RTOL = 1e-11


@dataclass(frozen=True)
class FactorRange:
    """Where a loop with its command scaled by ``k`` is stable.

    Attributes
    ----------
    intervals : tuple of (float, float or None)
        Stable intervals of ``k`` (dimensionless), increasing.  A first lower end of ``0.0``: stable
        from ``k = 0`` (the plant alone) up; an upper end ``None``: stable up to ``k_max`` (the
        search bound, nothing claimed beyond).
    stable_at_one : bool
        The configured loop (``k = 1``) is stable.
    lower : float or None
        Lower gain margin: the factor below 1 under which the configured loop turns unstable
        (``0.0``: stable down to ``k = 0``; ``None`` when unstable at 1).
    upper : float or None
        Upper gain margin: the factor above 1 beyond which it turns unstable (``None``: stable up
        to ``k_max``, or unstable at 1).
    k_min, k_max : float
        Searched range of ``k``.
    per_decade : int
        Grid points per decade.
    rtol : float
        Relative tolerance of each located boundary.
    boundaries : tuple of float
        Every located change of stability, increasing.
    notes : list of str
    """

    intervals: tuple
    stable_at_one: bool
    lower: float | None
    upper: float | None
    k_min: float
    k_max: float
    per_decade: int
    rtol: float
    boundaries: tuple
    notes: list = field(default_factory=list)


def factor_range(margin, k_min: float = K_MIN, k_max: float = K_MAX, per_decade: int = PER_DECADE,
                 rtol: float = RTOL, what: str = "the command") -> FactorRange:
    """Stable intervals of the factor ``k`` for ``margin(k)`` (``< 0`` stable); see the module
    docstring for the method and what it samples."""
    lo_e = math.floor(math.log10(k_min) * per_decade)
    hi_e = math.ceil(math.log10(k_max) * per_decade)
    ks = 10.0 ** (np.arange(lo_e, hi_e + 1) / per_decade)
    ks[np.argmin(np.abs(np.log(ks)))] = 1.0
    vals = np.array([_safe(margin, float(k)) for k in ks])
    notes = []
    # a NaN margin is undecided (within round-off of the boundary): the search keeps to the
    # decided grid points around k = 1
    i1 = int(np.where(ks == 1.0)[0][0])
    if math.isnan(vals[i1]):
        vals[i1] = math.inf
        notes.append("at k = 1 the eigenvalue nearest the stability boundary is within round-off of it: "
                     "counted as unstable")
    lo_i, hi_i = i1, i1
    while lo_i > 0 and not math.isnan(vals[lo_i - 1]):
        lo_i -= 1
    while hi_i < len(ks) - 1 and not math.isnan(vals[hi_i + 1]):
        hi_i += 1
    for i, side in ((lo_i, "below"), (hi_i, "above")):
        if (side == "below" and i > 0) or (side == "above" and i < len(ks) - 1):
            notes.append(f"{side} k = {ks[i]:.3g} the eigenvalues nearest the stability boundary are within "
                         "round-off of it (the loop matrix's norm): not decided there, the search stops")
    truncated_low = lo_i > 0
    ks, vals = ks[lo_i:hi_i + 1], vals[lo_i:hi_i + 1]
    stab = vals < 0
    m0 = _safe(margin, 0.0)
    stable0 = (m0 < 0) and not truncated_low
    bounds = []
    for i in range(len(ks) - 1):
        if stab[i] != stab[i + 1]:
            a, b = math.log(ks[i]), math.log(ks[i + 1])
            f = lambda x: _finite(_safe(margin, math.exp(x)))
            try:
                x = brentq(f, a, b, xtol=rtol * 0.5, rtol=4 * np.finfo(float).eps, maxiter=300)
            except (ValueError, RuntimeError):
                x = 0.5 * (a + b)
            bounds.append(math.exp(x))
    intervals = []
    start = None
    if stab[0]:
        start = 0.0 if stable0 else float(ks[0])
        if truncated_low:
            pass
        elif not stable0:
            notes.append(f"the loop is unstable at k = 0 (the plant alone) but stable at k = {ks[0]:.3g}: a change "
                         f"of stability below {ks[0]:.3g} is not located")
    elif stable0 and not truncated_low:
        notes.append(f"the loop is stable at k = 0 (the plant alone) but unstable at k = {ks[0]:.3g}: a stable "
                     f"range below {ks[0]:.3g} is not located")
    j = 0
    for i in range(len(ks) - 1):
        if stab[i] != stab[i + 1]:
            kb = bounds[j]
            j += 1
            if stab[i]:
                intervals.append((start, kb))
                start = None
            else:
                start = kb
    if start is not None:
        intervals.append((start, None))
    i1 = int(np.where(ks == 1.0)[0][0])
    s1 = bool(stab[i1])
    lower = upper = None
    if s1:
        for a, b in intervals:
            if a <= 1.0 and (b is None or b >= 1.0):
                lower, upper = a, b
                break
    step = 10 ** (1.0 / per_decade)
    notes.append(
        f"stable range of the factor on {what}: searched from k = {ks[0]:.0e} to {ks[-1]:.0e} (and k = 0) on "
        f"{per_decade} points a decade, every change of stability located by Brent's method to {rtol:.0e} "
        f"relative; a window narrower than a factor {step:.3g} between grid points can be missed"
    )
    return FactorRange(tuple(intervals), s1, lower, upper, float(ks[0]), float(ks[-1]), per_decade, rtol,
                       tuple(bounds), notes)


def _safe(margin, k: float) -> float:
    """``margin(k)``; a non-finite or failed evaluation (an ill-posed loop at this ``k``) counts as
    unstable."""
    try:
        with np.errstate(all="ignore"):
            v = float(margin(k))
    except (np.linalg.LinAlgError, ValueError, FloatingPointError, ZeroDivisionError):
        return math.inf
    return v if (math.isfinite(v) or math.isnan(v)) else math.inf


def _finite(v: float) -> float:
    return v if math.isfinite(v) else 1e300  # undecided (NaN) or ill-posed: unstable
