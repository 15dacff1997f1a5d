"""One delay: critical delay, crossing frequencies and stability switches.

All named delays are tied to multiples of one delay ``d``.  With
``z = exp(-j w d)`` the crossing frequencies are the positive real roots of a
polynomial in ``u = w^2`` (``|A|^2 - |B|^2`` for two terms, the
Walton-Marshall / Schur-Cohn elimination otherwise); the phase condition
gives the delays, Newton on ``P(jw)`` refines each crossing, and the
direction is ``sign Re ds/dd``.  See :func:`single_delay`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ... import _poly
from ...delay import QPoly
from ...errors import AnalysisError
from .._spectral import abs2_in_u, poly_neg, rightmost_roots
from ._terms import TWO_PI, _single_scaled, _zero_delay_state


@dataclass(frozen=True)
class Switch:
    """Roots reaching the imaginary axis at one delay.

    Attributes
    ----------
    delay_s : float
        The delay ``d`` (s).
    frequency_rad_s : float
        The crossing frequency ``w`` (rad/s); the roots are ``+-j w``.
    direction : str
        ``"destabilizing"`` (roots move into the right half-plane as ``d``
        grows), ``"stabilizing"``, or ``"touching"`` (a tangential or multiple
        root that reaches the axis and returns; decided spectrally).
    count : int
        Number of roots crossing (2 for a simple conjugate pair, 0 when touching).
    index : int
        ``k`` in ``d_k = (psi + 2 pi k) / w``.
    sensitivity : float
        ``Re(ds/dd)`` at the crossing (1/s^2); ``nan`` when decided by the
        spectral fallback (tangential or multiple crossing).
    """

    delay_s: float
    frequency_rad_s: float
    direction: str
    count: int = 2
    index: int = 0
    sensitivity: float = float("nan")


@dataclass(frozen=True)
class SingleDelayResult:
    """Stability against one delay ``d`` (all named delays tied to multiples of it).

    Attributes
    ----------
    stable_at_zero : bool
        Asymptotically stable for ``d -> 0+`` (no root with ``Re s >= 0``).
    unstable_at_zero : int or None
        Number of roots with ``Re s > 0`` for small ``d > 0`` (None when a
        root is pinned at ``s = 0`` for every ``d``, see ``persistent_roots``).
    critical_delay_s : float or None
        Smallest ``d > 0`` at which roots reach the imaginary axis, for a
        system stable at ``d = 0``: the system is stable on
        ``[0, critical_delay_s)``.  None if stable for all delays, or if not
        stable at zero delay (then see ``stable_intervals``).
    crossing_frequency_rad_s : float or None
        Frequency at the critical delay.
    crossing_frequencies_rad_s : tuple of float
        Every crossing frequency (ascending).
    switches : tuple of Switch
        Every crossing up to ``horizon_s``, sorted by delay.
    stable_intervals : tuple of (float, float or None)
        Open intervals of ``d`` (s) with every root in ``Re s < 0``; ``None`` as
        upper end means "for every larger delay" (only when proven).
    unstable_counts : tuple of (float, float or None, int) or None
        Every interval between switches with its number of unstable roots.
    stable_for_all_delays : bool
    horizon_s : float
        Delays were examined on ``[0, horizon_s]``.
    complete : bool
        ``stable_intervals`` is the complete list for all ``d >= 0`` (the
        horizon reaches past the last delay at which stability could return:
        for ``P = A + B e^{-sd}`` the count of unstable roots grows at least
        like ``(sum of destabilizing w - sum of stabilizing w) d / pi``).
    persistent_roots_rad_s : tuple of complex
        Roots on the imaginary axis for every ``d`` (``s = 0`` when
        ``P(0) = 0``, or common imaginary factors of all terms); the system is
        then never asymptotically stable.
    delay_map : dict
        Multiple of ``d`` for each named delay.
    scale_rad_s : float
        Time scale ``rho`` used internally.
    verified : bool or None
        With ``verify=True``: the count in every interval was confirmed by
        :func:`rightmost_roots` at its midpoint.
    notes : tuple of str
    """

    stable_at_zero: bool
    unstable_at_zero: int | None
    critical_delay_s: float | None
    crossing_frequency_rad_s: float | None
    crossing_frequencies_rad_s: tuple
    switches: tuple
    stable_intervals: tuple
    unstable_counts: tuple | None
    stable_for_all_delays: bool
    horizon_s: float
    complete: bool
    persistent_roots_rad_s: tuple
    delay_map: dict
    scale_rad_s: float
    verified: bool | None = None
    notes: tuple = ()

    def is_stable(self, d: float) -> bool:
        """Stable at delay ``d`` (s) according to ``stable_intervals``."""
        d = float(d)
        if d > self.horizon_s and not self.complete:
            raise AnalysisError(f"d = {d} lies beyond the horizon {self.horizon_s:.6g} s", "d")
        for lo, hi in self.stable_intervals:
            if (lo < d or (lo == 0.0 and d == 0.0 and self.stable_at_zero)) and (hi is None or d < hi):
                return True
        return False



def _crossing_polynomial(sc: dict[int, np.ndarray]) -> np.ndarray:
    """Polynomial in ``u = w^2`` whose positive roots contain every crossing frequency."""
    N = max(sc)
    if N == 1 and len(sc) == 2:
        return _poly.sub(abs2_in_u(sc[0]), abs2_in_u(sc[1]))
    a = [sc.get(m, np.zeros(1)) for m in range(N + 1)]
    while len(a) > 1:
        K = len(a) - 1
        a0m = poly_neg(a[0])
        aK = a[K]
        new = []
        for m in range(K):
            new.append(_poly.sub(_poly.mul(a0m, a[m]), _poly.mul(aK, poly_neg(a[K - m]))))
        # normalise to avoid overflow
        big = max(np.max(np.abs(c)) for c in new)
        if big == 0:
            raise AnalysisError("the crossing-frequency elimination degenerated (all terms cancel)", "P")
        a = [c / big for c in new]
    b = a[0]
    # b(s) is even: keep even powers, s^(2i) -> (-1)^i u^i
    n = len(b) - 1
    pw = n - np.arange(n + 1)
    coeffs = {}
    for c, p in zip(b, pw):
        if p % 2 == 0:
            coeffs[p // 2] = c * (-1.0) ** (p // 2)
    deg = max(coeffs)
    return _poly.trim(np.array([coeffs.get(i, 0.0) for i in range(deg, -1, -1)]))


def _f_wpsi(sc, w, psi):
    """f(w, psi) = sum_m a_m(jw) e^{-j m psi} and its partial derivatives."""
    s = 1j * w
    f = 0j
    fw = 0j
    fp = 0j
    for m, c in sc.items():
        z = np.exp(-1j * m * psi)
        v = _poly.polyval(c, s)
        f += v * z
        fw += 1j * _poly.polyval(_poly.derivative(c), s) * z
        fp += -1j * m * v * z
    return f, fw, fp


def _refine_wpsi(sc, w, psi, iters: int = 30):
    mag = lambda w_: sum(_poly.polyval(np.abs(c), abs(w_)) for c in sc.values())  # noqa: E731
    for _ in range(iters):
        f, fw, fp = _f_wpsi(sc, w, psi)
        J = np.array([[fw.real, fp.real], [fw.imag, fp.imag]])
        try:
            dw, dp = np.linalg.solve(J, [-f.real, -f.imag])
        except np.linalg.LinAlgError:
            break
        w += dw
        psi += dp
        if abs(dw) <= 1e-15 * abs(w) and abs(dp) <= 1e-15:
            break
    f, _, _ = _f_wpsi(sc, w, psi)
    ok = w > 0 and abs(f) <= 1e-9 * mag(w)
    return w, psi % TWO_PI, ok


def _sensitivity(sc, w, delta):
    """ds/dd and |P_s| relative size at s = jw, delay delta (scaled units)."""
    s = 1j * w
    Ps = 0j
    Pd = 0j
    size = 0.0
    for m, c in sc.items():
        e = np.exp(-s * m * delta)
        v = _poly.polyval(c, s)
        dv = _poly.polyval(_poly.derivative(c), s)
        Ps += (dv - m * delta * v) * e
        Pd += -s * m * v * e
        size += abs(dv) + m * delta * abs(v)
    return -Pd / Ps if Ps != 0 else complex("nan"), abs(Ps) / max(size, 1e-300)


def _count_rhp(P_single: QPoly, d: float) -> int:
    rr = rightmost_roots(P_single, {"d": d}, count=1, verify=False)
    return int(sum(1 for z in rr.all_roots if z.real > rr.margin))


# ===========================================================================
# single delay: the steps
# ===========================================================================
def _degenerate(ds: complex, rel: float) -> bool:
    """A tangential or multiple crossing: the sign of ``Re ds/dd`` decides nothing."""
    return not np.isfinite(ds.real) or rel < 1e-9 or abs(ds.real) <= 1e-9 * abs(ds)


def _zero_delay(sc, rho, notes):
    """Roots at ``d = 0``: ``(zero_pinned, n0, on_axis0)``; notes a root pinned at ``s = 0``."""
    zero_pinned, _r0, _tol0, n0, on_axis0 = _zero_delay_state(sc.values())
    if zero_pinned:
        notes.append("P(0) = 0 for every delay: a root stays at s = 0; never asymptotically stable")
        dsum = sum((_poly.polyval(_poly.derivative(c), 0.0)) for c in sc.values())
        msum = sum(m * c[-1] for m, c in sc.items())
        if msum != 0 and dsum / msum > 0:
            notes.append(
                f"at d = {dsum / msum / rho:.6g} s the root at s = 0 is double: a real root "
                "passes through s = 0 there"
            )
    return zero_pinned, n0, on_axis0


def _crossings(sc) -> tuple[list[tuple[float, float]], list[float]]:
    """Every crossing ``(w, psi)`` (scaled, sorted) and the distinct crossing frequencies.

    ``w`` from the positive real roots of :func:`_crossing_polynomial`, ``psi``
    from the unimodular roots ``z`` of ``sum_m a_m(jw) z^m``, both refined by
    :func:`_refine_wpsi`.
    """
    N = max(sc)
    F = _crossing_polynomial(sc)
    F = F / np.max(np.abs(F))
    cand = []
    if _poly.degree(F) >= 1:
        for u in _poly.roots(F):
            if u.real > 0 and abs(u.imag) <= 1e-6 * abs(u):
                cand.append(math.sqrt(u.real))
    crossings: list[tuple[float, float]] = []
    for w in sorted(cand):
        s = 1j * w
        zc = np.array([_poly.polyval(sc.get(m, np.zeros(1)), s) for m in range(N, -1, -1)])
        zc = np.trim_zeros(zc, "f") if np.any(zc) else zc
        if len(zc) < 2:
            continue
        for z in np.roots(zc):
            if abs(abs(z) - 1.0) > 1e-5:
                continue
            psi = (-np.angle(z)) % TWO_PI
            w2, psi2, ok = _refine_wpsi(sc, w, psi)
            if not ok:
                continue
            if min(psi2, TWO_PI - psi2) <= 1e-9:
                psi2 = 0.0
            if any(abs(w2 - a) <= 1e-9 * w2 and min(abs(psi2 - b), TWO_PI - abs(psi2 - b)) <= 1e-7
                   for a, b in crossings):
                continue
            crossings.append((w2, psi2))
    crossings.sort()
    freqs: list[float] = []
    for w, _ in crossings:
        if not freqs or abs(w - freqs[-1]) > 1e-10 * w:
            freqs.append(w)
    return crossings, freqs


def _proof_delay(sc, crossings, n0) -> float | None:
    """Delay (scaled) beyond which stability cannot return, or None (two terms only).

    For ``P = A + B e^{-sd}`` the directions do not depend on ``d`` and the
    count of unstable roots is at least
    ``n0 - 2 nst + (d (Wd - Ws) - (Pd - Ps)) / pi`` (sums of destabilizing /
    stabilizing frequencies and phases).
    """
    if not crossings or max(sc) != 1:
        return None
    Wd = Ws = Pd = Psum = 0.0
    nst = 0
    degenerate = False
    for w, psi in crossings:
        ds, rel = _sensitivity(sc, w, psi / w if psi > 0 else (TWO_PI / w))
        if _degenerate(ds, rel):
            degenerate = True  # tangential/multiple: no proof from the densities
        if ds.real > 0:
            Wd += w
            Pd += psi
        else:
            Ws += w
            Psum += psi
            nst += 1
    if Wd > Ws and not degenerate:
        return max(0.0, ((Pd - Psum) / math.pi - n0 + 2 * nst) * math.pi / (Wd - Ws)) * (1 + 1e-9)
    return None


def _horizon(sc, crossings, n0, horizon_s, rho, notes) -> tuple[float, bool]:
    """The horizon (scaled) and whether it proves the list of intervals complete."""
    if horizon_s is not None:
        H = float(horizon_s)
        if not np.isfinite(H) or H <= 0:
            raise AnalysisError(f"must be a positive number, got {horizon_s}", "horizon_s")
        Hs = H * rho
    else:
        Hs = None
    Dstar = _proof_delay(sc, crossings, n0)
    if Hs is not None:
        return Hs, (not crossings) or (Dstar is not None and Hs >= Dstar)
    if not crossings:
        return 0.0, True
    first = [psi / w if psi > 0 else 0.0 for w, psi in crossings]
    if Dstar is not None:
        # past the proof point, plus half the shortest crossing period
        return max(Dstar, max(first)) + 0.5 * min(TWO_PI / w for w, _ in crossings), True
    notes.append("the horizon does not prove that stability cannot return beyond it")
    return max(first) + 10 * max(TWO_PI / w for w, _ in crossings), False


class _LazySingle:
    """The one-delay quasi-polynomial ``sum_m a_m(s) e^{-s m d}``, built on first use."""

    def __init__(self, terms):
        self.terms = terms
        self.P = None

    def __call__(self) -> QPoly:
        if self.P is None:
            self.P = QPoly({(m,): c for m, c in self.terms.items()}, names=("d",))
        return self.P


def _switches(sc, crossings, Hs, rho, n0, single_qp, max_switches, notes):
    """Every switch up to ``Hs`` with its change of the unstable count: ``(switches, changes)``.

    The direction is the sign of ``Re ds/dd``; a tangential or multiple crossing
    is decided by counting roots spectrally on both sides.
    """
    events = []  # (delta, w, k)
    for w, psi in crossings:
        k = 0
        while True:
            delta = (psi + TWO_PI * k) / w
            if delta > Hs * (1 + 1e-12):
                break
            events.append((delta, w, k))
            k += 1
            if len(events) > max_switches:
                raise AnalysisError(
                    f"more than {max_switches} switches up to the horizon; give a shorter horizon_s",
                    "horizon_s",
                )
    events.sort()
    switches: list[Switch] = []
    changes: list[tuple[float, int]] = []
    for delta, w, k in events:
        ds, rel = _sensitivity(sc, w, delta)
        re = ds.real
        if _degenerate(ds, rel):
            d_phys = delta / rho
            eps = 1e-6 * max(d_phys, 1e-6 / rho)
            before = _count_rhp(single_qp(), max(d_phys - eps, 0.0))
            after = _count_rhp(single_qp(), d_phys + eps)
            change = after - before if delta > 0 else None
            if change is None:
                change = after - n0
            sens = float("nan")
            notes.append(f"crossing at d = {d_phys:.6g} s, w = {w * rho:.6g} rad/s decided spectrally")
            direction = "destabilizing" if change > 0 else ("stabilizing" if change < 0 else "touching")
            cnt = abs(change)
        else:
            direction = "destabilizing" if re > 0 else "stabilizing"
            cnt = 2
            change = cnt if re > 0 else -cnt
            sens = float(re * rho * rho)
        if delta == 0.0 and direction == "stabilizing":
            change = 0  # axis roots at d = 0 moving left: not counted in n0
        elif delta == 0.0:
            change = cnt
        switches.append(Switch(float(delta / rho), float(w * rho), direction, int(cnt), int(k), sens))
        changes.append((delta, change))
    return switches, changes


def _interval_counts(changes, n0, Hs, has_crossings, zero_pinned):
    """``[(lo, hi, n_unstable)]`` (scaled) between consecutive switches; the last ``hi`` is
    the horizon (None when nothing ever changes)."""
    counts = []
    n_cur = n0 + sum(ch for dl, ch in changes if dl == 0.0)
    lo = 0.0
    grouped: list[tuple[float, int]] = []
    for dl, ch in changes:
        if dl == 0.0:
            continue
        if grouped and abs(dl - grouped[-1][0]) <= 1e-12 * dl:
            grouped[-1] = (grouped[-1][0], grouped[-1][1] + ch)
        else:
            grouped.append((dl, ch))
    for dl, ch in grouped:
        counts.append((lo, dl, n_cur))
        n_cur += ch
        if n_cur < 0 and not zero_pinned:
            raise AnalysisError(
                "inconsistent root count (negative) while following the switches; "
                "the crossing computation failed for this P",
                "P",
            )
        lo = dl
    # beyond the horizon further switches occur (if there are crossings at all)
    counts.append((lo, None if not has_crossings else max(Hs, lo), n_cur))
    return counts


def _stable_intervals(counts, rho, notes):
    """The intervals (s) with no unstable root."""
    out = []
    for i, (lo_, hi_, c) in enumerate(counts):
        if c != 0 or (hi_ is not None and hi_ <= lo_):
            continue
        if hi_ is None:
            out.append((float(lo_ / rho), None))
        else:
            out.append((float(lo_ / rho), float(hi_ / rho)))
            if i == len(counts) - 1:
                notes.append("stable at the horizon: the last stable interval may continue beyond it")
    return out


def _verify_counts(unstable_counts, rho, single_qp, notes) -> bool:
    """Confirm each interval's count by :func:`rightmost_roots` at its midpoint."""
    verified = True
    for lo_, hi_, c in unstable_counts:
        hi_eff = hi_ if hi_ is not None else lo_ + 10.0 / rho
        if hi_eff - lo_ <= 1e-9 * max(hi_eff, 1.0 / rho):
            continue
        mid = 0.5 * (lo_ + hi_eff)
        if _count_rhp(single_qp(), mid) != c:
            verified = False
            notes.append(f"spectral count at d = {mid:.6g} s disagrees with {c}")
    return verified


# ===========================================================================
# single delay
# ===========================================================================
def single_delay(
    P: QPoly,
    delay_map: Mapping[str, int] | None = None,
    horizon_s: float | None = None,
    *,
    verify: bool = False,
    max_switches: int = 2000,
) -> SingleDelayResult:
    """Critical delay, crossing frequencies and stability switches for one delay.

    Parameters
    ----------
    P : QPoly
        Retarded characteristic quasi-polynomial.
    delay_map : mapping of str to int, optional
        Multiple of the common delay ``d`` for each named delay of ``P``
        (``{"d1": 1, "d2": 1}``: both equal to ``d``; ``{"d1": 2, "d2": 1}``:
        ``d1 = 2 d``; 0 sets a delay to zero).  Default: every name -> 1.
    horizon_s : float, optional
        Examine ``0 <= d <= horizon_s``.  Default: far enough to prove that
        stability cannot return (``complete``) when the structure allows it,
        otherwise ten crossing periods past the last first crossing.
    verify : bool
        Confirm the unstable-root count of every interval by
        :func:`rightmost_roots` at its midpoint (slower).
    max_switches : int
        Refuse horizons that would list more switches than this.

    Returns
    -------
    SingleDelayResult

    Raises
    ------
    AnalysisError
        Delay-free ``P``; an inconsistent root count (never silently).
    NotSupportedError
        Neutral or advanced ``P``.

    Notes
    -----
    The phase condition is ``e^{-j w d} = z`` with ``z`` a unimodular root of
    ``sum_m a_m(jw) z^m``; for two terms ``z = -A(jw)/B(jw)`` and
    ``d_k = (-arg(-A/B) mod 2 pi + 2 pi k) / w``.  ``B(jw) = 0`` at a crossing
    forces ``A(jw) = 0``: a factor common to every term, removed first and
    reported in ``persistent_roots_rad_s``.
    """
    terms, dm, sc, rho, persistent, notes = _single_scaled(P, delay_map)
    zero_pinned, n0, on_axis0 = _zero_delay(sc, rho, notes)
    crossings, freqs = _crossings(sc)
    single_qp = _LazySingle(terms)  # for spectral fallbacks
    Hs, complete = _horizon(sc, crossings, n0, horizon_s, rho, notes)
    try:
        switches, changes = _switches(sc, crossings, Hs, rho, n0, single_qp, max_switches, notes)
    except AnalysisError as e:
        if horizon_s is not None:
            raise
        # the horizon was not the caller's: say what made it hold so many switches
        w = max((c[0] for c in crossings), default=0.0) * rho
        raise AnalysisError(
            f"more than {max_switches} stability switches up to the delay {Hs / rho:.4g} s the study needs (crossing "
            f"frequencies up to {w:.4g} rad/s: a parameter far outside its physical range?)", "delays") from e
    counts = _interval_counts(changes, n0, Hs, bool(crossings), zero_pinned)

    stable_possible = not persistent and not zero_pinned
    stable_at_zero = stable_possible and n0 == 0 and not on_axis0
    stable_intervals = _stable_intervals(counts, rho, notes) if stable_possible else []
    unstable_counts = None if zero_pinned else tuple(
        (float(lo_ / rho), (None if hi_ is None else float(hi_ / rho)), int(c)) for lo_, hi_, c in counts
    )
    critical = wcrit = None
    if stable_at_zero:
        pos = [sw for sw in switches if sw.delay_s > 0]
        if pos:
            critical, wcrit = pos[0].delay_s, pos[0].frequency_rad_s
    if not stable_at_zero and stable_possible:
        if on_axis0:
            notes.append("roots on the imaginary axis at d = 0")
        else:
            notes.append(f"unstable at d = 0 ({n0} roots in the right half-plane)")
        if not stable_intervals:
            notes.append("no delay makes it stable" + ("" if complete else " up to the horizon"))
    if not crossings:
        notes.append("no real crossing frequency: the stability does not change with the delay")
    verified = None
    if verify and unstable_counts is not None:
        verified = _verify_counts(unstable_counts, rho, single_qp, notes)

    return SingleDelayResult(
        stable_at_zero=bool(stable_at_zero),
        unstable_at_zero=n0 if not zero_pinned else None,
        critical_delay_s=critical,
        crossing_frequency_rad_s=wcrit,
        crossing_frequencies_rad_s=tuple(float(w * rho) for w in freqs),
        switches=tuple(switches),
        stable_intervals=tuple(stable_intervals),
        unstable_counts=unstable_counts,
        stable_for_all_delays=bool(stable_at_zero and not crossings),
        horizon_s=float(Hs / rho),
        complete=bool(complete),
        persistent_roots_rad_s=tuple(complex(p * rho) for p in persistent),
        delay_map=dict(dm),
        scale_rad_s=float(rho),
        verified=verified,
        notes=tuple(notes),
    )
