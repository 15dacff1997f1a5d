"""Stability of retarded time-delay systems: critical delays, switches, two-delay maps.

The characteristic function is a :class:`~strongarm.delay.QPoly`
``P(s) = sum_k p_k(s) exp(-s sum_j n_kj d_j)`` with named delays (the
servo-reflex human of Gadi et al. has ``d1`` on position and ``d2`` on
velocity feedback, eqs 3-14).  Four independent tools answer "up to which
delays does the device stay stable":

:func:`single_delay`
    All delays tied to one delay ``d`` (``delay_map`` gives the multiples).
    Exact: with ``z = exp(-j w d)`` the crossing frequencies are the positive
    real roots of a polynomial in ``u = w^2`` -- ``|A(jw)|^2 - |B(jw)|^2`` for
    ``P = A + B e^{-sd}``, and the Walton-Marshall / Schur-Cohn elimination
    ``b_m = a_0(-s) a_m(s) - a_N(s) a_{N-m}(-s)`` repeated ``N`` times for
    ``P = sum_{m<=N} a_m(s) e^{-s m d}`` -- then the phase condition gives the
    delays ``d_k = (psi + 2 pi k) / w`` with ``psi = -arg z mod 2 pi``.  Every
    crossing is refined by Newton on ``P(jw)`` in ``(w, psi)``, its direction
    is the sign of ``Re ds/dd = Re(-P_d / P_s)``, and the number of unstable
    roots is carried from ``d = 0`` through every switch.
:func:`rekasius_single_delay`
    The Rekasius substitution ``e^{-sd} = (1 - Ts)/(1 + Ts)`` (Gadi eqs 24-34;
    Olgac and Sipahi's direct method): the real ``T`` where the substituted
    polynomial has imaginary roots are the real zeros of the resultant of its
    even and odd parts (equivalently the Hurwitz determinant ``Delta_{n-1}``
    the paper reaches through the Routh array), and
    ``d = (2/w) (arctan(T w) + l pi)``.
:func:`two_delay_map`
    ``P = a0(s) + a1(s) e^{-s d1} + a2(s) e^{-s d2}``: the stability crossing
    curves of Gu, Niculescu and Chen (2005), followed along the crossing set
    ``Omega = {w : |a1| + |a2| >= |a0|, ||a1| - |a2|| <= |a0|}`` by the two
    triangle solutions, with the crossing direction at every point and the
    stable region containing the origin.
:func:`stable_square`
    The largest square ``[0, d]^2`` of stable independent delays of a map: the
    smallest unequal-delay loss of stability, which can lie far below the
    equal-delay critical delay.
:func:`rightmost_roots` / :func:`stability_grid`
    Independent spectral check (Chebyshev collocation of the infinitesimal
    generator refined by Newton on ``P``); see :mod:`._spectral`.

Units: seconds for delays, rad/s for frequencies.  Every computation runs on
the time-scaled problem ``s = rho sigma`` (``rho`` = geometric mean of the
root moduli of the delay-free part) so the printed coefficients of Gadi et al.
(1e5..1e11) are handled like any other; results are scaled back.

Wiring (for the CLI and reports): ``single_delay(P)`` gives
``critical_delay_s``, ``crossing_frequency_rad_s`` and ``switches``
(``delay_s``, ``frequency_rad_s``, ``direction``); ``rightmost_roots(P,
delays).rightmost`` the rightmost root at the configured delays;
``TwoDelayMap.rows()`` the curve CSV (``curve, d1_s, d2_s, w_rad_s, n1, n2``)
and ``TwoDelayMap.region`` the stable polygon; ``critical_delay_sweep`` /
``two_delay_sweep`` take ``progress(done, total)`` for a progress bar.  Every
result is a frozen dataclass; nothing prints.

Two printed formulas are corrected here (documented in the functions): the
phase of ``e^{-jwd} = -A/B`` gives ``d = (-arg(-A/B) mod 2 pi + 2 pi k)/w``
(the sign of the argument matters: ``x' = -a x(t - d)`` has ``A = s``,
``B = a`` and ``d = pi/(2a)``, not ``3 pi/(2a)``); and Gadi et al. eq. 25
prints ``d = (2/w) arctan(Tw) + l pi`` where the substitution gives
``d = (2/w)(arctan(Tw) + l pi)`` -- the paper's ``d|_{l=1} = 3.3015`` and
``d|_{l=-1} = -2.9817`` are ``0.1599 +- pi``, the next crossing is 0.7221 s.
"""

from __future__ import annotations

from .._spectral import RightmostRoots, StabilityGrid, rightmost_roots, stability_grid
from ._terms import _zero_delay_state
from .rekasius import RekasiusCrossing, RekasiusResult, rekasius_single_delay
from .single import SingleDelayResult, Switch, single_delay
from .sweeps import CriticalDelaySweep, TwoDelaySweep, critical_delay_sweep, stability_grid_tiled, two_delay_sweep
from .unequal import StableSquare, stable_square
from .two import MAX_MAP_POINTS, MAX_POINTS_PER_CURVE, CrossingCurve, TwoDelayMap, two_delay_map

__all__ = [
    "Switch",
    "SingleDelayResult",
    "single_delay",
    "RekasiusCrossing",
    "RekasiusResult",
    "rekasius_single_delay",
    "CrossingCurve",
    "TwoDelayMap",
    "two_delay_map",
    "StableSquare",
    "stable_square",
    "RightmostRoots",
    "rightmost_roots",
    "StabilityGrid",
    "stability_grid",
    "stability_grid_tiled",
    "CriticalDelaySweep",
    "critical_delay_sweep",
    "TwoDelaySweep",
    "two_delay_sweep",
]
