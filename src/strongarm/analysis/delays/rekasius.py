"""One delay by the Rekasius substitution (Gadi et al. eqs 24-34; Olgac and Sipahi).

``e^{-sd} = (1 - Ts)/(1 + Ts)`` turns ``P`` into a polynomial in ``s`` whose
coefficients are polynomials in ``T``; the real ``T`` where it has imaginary
roots are the real zeros of the resultant of its even and odd parts, and
``d = (2/w)(arctan(T w) + l pi)``.  See :func:`rekasius_single_delay`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ... import _poly
from ...delay import QPoly
from ._terms import TWO_PI, _single_scaled, _zero_delay_state


@dataclass(frozen=True)
class RekasiusCrossing:
    """One imaginary-axis crossing found by the Rekasius substitution.

    Attributes
    ----------
    T_s : float
        The Rekasius parameter ``T`` (s); ``inf`` for ``e^{-jwd} = -1``.
    frequency_rad_s : float
    delays_s : tuple of float
        ``d_l = (2/w)(arctan(T w) + l pi) >= 0`` for consecutive ``l`` up to
        the horizon.
    """

    T_s: float
    frequency_rad_s: float
    delays_s: tuple


@dataclass(frozen=True)
class RekasiusResult:
    """Rekasius-substitution analysis of one delay.

    Attributes
    ----------
    crossings : tuple of RekasiusCrossing
    spurious : tuple of (float, complex)
        Real zeros ``T`` of the resultant where the substituted polynomial has
        a pair of roots ``+-sigma`` symmetric about the imaginary axis that are
        *not* imaginary (Gadi et al.'s ``T = 2.44372``: a real pair
        ``+-5.0048``, not ``+-j 5.0048``), with one of the pair (rad/s).
    critical_delay_s, crossing_frequency_rad_s, T_critical_s : float or None
        The smallest positive crossing delay, for a system stable at ``d = 0``.
    stable_at_zero : bool
    resultant_degree : int
    notes : tuple of str
    """

    crossings: tuple
    spurious: tuple
    critical_delay_s: float | None
    crossing_frequency_rad_s: float | None
    T_critical_s: float | None
    stable_at_zero: bool
    resultant_degree: int
    notes: tuple = ()



def _binom_pm(m: int, N: int) -> np.ndarray:
    """Coefficients (lowest power first) of (1 - x)^m (1 + x)^(N - m)."""
    out = np.ones(1)
    for _ in range(m):
        out = np.convolve(out, [1.0, -1.0])
    for _ in range(N - m):
        out = np.convolve(out, [1.0, 1.0])
    return out


def _rekasius_table(sc: dict[int, np.ndarray]) -> np.ndarray:
    """C[i, j]: coefficient of sigma^i T^j in sum_m a_m(sigma) (1 - T sigma)^m (1 + T sigma)^(N - m)."""
    N = max(sc)
    n = max(len(c) - 1 for c in sc.values()) + N
    C = np.zeros((n + 1, N + 1))
    for m, c in sc.items():
        e = _binom_pm(m, N)
        low = c[::-1]
        for i, ci in enumerate(low):
            for j, ej in enumerate(e):
                C[i + j, j] += ci * ej
    return C


def _q_of_T(C: np.ndarray, T) -> np.ndarray:
    """Coefficients (lowest power of sigma first) of the substituted polynomial at T."""
    Tp = np.asarray(T, dtype=complex) ** np.arange(C.shape[1])
    return C @ Tp


def _sylvester_det(q_low: np.ndarray, n: int) -> complex:
    """Resultant of the even and odd parts (in v = sigma^2) of a degree-n polynomial."""
    E = q_low[0::2]  # E(v) = sum E_i v^i
    O = q_low[1::2]  # sigma O(v)
    dE, dO = n // 2, (n - 1) // 2
    E = np.concatenate([E, np.zeros(dE + 1 - len(E))])[: dE + 1]
    O = np.concatenate([O, np.zeros(dO + 1 - len(O))])[: dO + 1]
    size = dE + dO
    if size == 0:
        return complex(1.0)
    S = np.zeros((size, size), dtype=complex)
    Eh, Oh = E[::-1], O[::-1]  # highest first
    for r in range(dO):
        S[r, r:r + dE + 1] = Eh
    for r in range(dE):
        S[dO + r, r:r + dO + 1] = Oh
    return complex(np.linalg.det(S))


def _real_zeros_of_resultant(C: np.ndarray) -> list[float]:
    """Real zeros ``T`` (scaled) of the resultant of the even and odd parts of ``Q(s; T)``.

    Interpolated from its values on the unit circle (FFT), the real roots polished
    by the secant method on the exact determinant.  Returns ``(zeros, degree)``.
    """
    n = C.shape[0] - 1
    N = C.shape[1] - 1
    deg = N * (n // 2 + (n - 1) // 2)
    K = 1
    while K < 2 * (deg + 1):
        K *= 2
    radius = 1.0
    samples = np.array([
        _sylvester_det(_q_of_T(C, radius * np.exp(2j * np.pi * k / K)), n) for k in range(K)
    ])
    coef = np.fft.fft(samples) / K  # coefficient of (T/radius)^j
    coef = coef[: deg + 1] / radius ** np.arange(deg + 1)
    coef = coef.real
    coef = coef[::-1]  # highest first
    res_real = lambda T: _sylvester_det(_q_of_T(C, T), n).real  # noqa: E731
    Ts = []
    if np.any(coef):
        c = _poly.trim(coef / np.max(np.abs(coef)))
        if len(c) > 1:
            for T in _poly.roots(c):
                if abs(T.imag) <= 1e-6 * max(abs(T), 1e-9):
                    Ts.append(T.real)
    # polish on the exact determinant (secant)
    pol = []
    for T in Ts:
        h = 1e-7 * max(abs(T), 1e-3)
        x0, x1 = T - h, T + h
        f0, f1 = res_real(x0), res_real(x1)
        for _ in range(60):
            if f1 == f0:
                break
            x2 = x1 - f1 * (x1 - x0) / (f1 - f0)
            x0, f0, x1, f1 = x1, f1, x2, res_real(x2)
            if abs(x1 - x0) <= 1e-15 * max(abs(x1), 1e-12):
                break
        pol.append(x1 if np.isfinite(x1) and abs(x1 - T) <= 1e-3 * max(abs(T), 1.0) else T)
    return sorted(set(round(t, 14) for t in pol)), deg


def _crossings_and_spurious(C: np.ndarray, sc, pol, rho, notes):
    """Each real zero ``T``: an imaginary root pair ``+-jw`` (a crossing ``(T, w)``, scaled), or
    a symmetric non-imaginary pair (spurious, physical units); ``T = inf`` checked directly."""
    n = C.shape[0] - 1
    crossings: list[tuple[float, float]] = []  # (T, w) scaled
    spurious: list[tuple[float, complex]] = []
    for T in pol:
        if abs(T) > 1e8:
            continue  # the leading coefficient a0_lead T^N vanishes only at T = 0; huge T: T = inf, below
        q = _q_of_T(C, T).real[::-1]
        q = _poly.trim(q)
        if len(q) < 2:
            continue
        r = _poly.roots(q)
        found = False
        for z in r:
            if z.imag > 0 and abs(z.real) <= 1e-7 * abs(z):
                crossings.append((T, float(z.imag)))
                found = True
        if not found and abs(T) <= 1e-12:
            continue  # T = 0: the formal degree drops, the resultant vanishes trivially
        if not found:
            # the symmetric pair that makes the resultant vanish
            best = None
            for i in range(len(r)):
                for j in range(i + 1, len(r)):
                    sdev = abs(r[i] + r[j])
                    if best is None or sdev < best[0]:
                        best = (sdev, r[i] if r[i].real >= 0 else r[j])
            if best is not None:
                spurious.append((float(T / rho), complex(best[1] * rho)))
    # T = infinity: sum_m (-1)^m a_m(s) has an imaginary root
    qinf = np.zeros(1)
    for m, c in sc.items():
        qinf = _poly.add(qinf, c * (-1.0) ** m)
    if len(qinf) > 1:
        for z in _poly.roots(qinf):
            if z.imag > 0 and abs(z.real) <= 1e-7 * abs(z):
                crossings.append((math.inf, float(z.imag)))
                notes.append("a crossing with e^{-jwd} = -1 (T = inf)")
    return crossings, spurious


def rekasius_single_delay(
    P: QPoly,
    delay_map: Mapping[str, int] | None = None,
    horizon_s: float | None = None,
    *,
    max_l: int = 50,
) -> RekasiusResult:
    """Crossings of one delay by the Rekasius substitution (Gadi et al. eqs 24-34).

    With ``e^{-sd} = (1 - Ts)/(1 + Ts)`` (exact on ``s = jw`` for
    ``T = tan(w d / 2) / w``) the quasi-polynomial becomes the polynomial
    ``Q(s; T) = sum_m a_m(s) (1 - Ts)^m (1 + Ts)^(N - m)``.  ``Q`` has a
    root pair ``+-s0`` exactly when the resultant of its even and odd parts
    in ``v = s^2`` vanishes (Orlando: the same condition as the Hurwitz
    determinant ``Delta_{n-1} = 0`` that the paper's Routh row ``B11 = 0``
    expresses).  The resultant is a polynomial in ``T``, interpolated from
    its values on a circle and polished at each real zero.  A real zero gives
    a crossing when the pair is imaginary, ``s0 = j w``; then

    ``d = (2/w) (arctan(T w) + l pi)``, ``l = 0, 1, ...`` (``d >= 0``).

    (The paper's eq. 25 prints ``(2/w) arctan(T w) + l pi``; the
    substitution does not support it: ``e^{-jwd} = e^{-2j arctan(Tw)}``.)
    ``T = inf`` (``e^{-jwd} = -1``) is checked separately.

    Parameters
    ----------
    P, delay_map
        As in :func:`single_delay`.
    horizon_s : float, optional
        List delays up to this value (default: the first two of each
        crossing).
    max_l : int
        Largest ``l`` listed.
    """
    _terms, _dm, sc, rho, persistent, notes = _single_scaled(P, delay_map)
    C = _rekasius_table(sc)
    pol, deg = _real_zeros_of_resultant(C)
    crossings, spurious = _crossings_and_spurious(C, sc, pol, rho, notes)
    # zero-delay stability
    zero_pinned, _r0, _tol0, n0, on_axis0 = _zero_delay_state(sc.values())
    stable0 = not persistent and not zero_pinned and n0 == 0 and not on_axis0

    H = None if horizon_s is None else float(horizon_s) * rho
    out = []
    best = None
    for T, w in sorted(crossings, key=lambda x: x[1]):
        base = (2.0 / w) * (math.atan(T * w) if np.isfinite(T) else math.pi / 2)
        ds = []
        for l in range(0, max_l + 1):
            d = base + l * TWO_PI / w  # (2/w)(arctan(Tw) + l pi)
            if d < -1e-14:
                continue
            if H is None and len(ds) >= 2:
                break
            if H is not None and d > H:
                break
            ds.append(max(d, 0.0) / rho)
        out.append(RekasiusCrossing(T_s=float(T / rho), frequency_rad_s=float(w * rho), delays_s=tuple(ds)))
        pos = [d for d in ds if d > 0]
        if pos and (best is None or pos[0] < best[0]):
            best = (pos[0], w * rho, T / rho)
    if stable0 and best is not None:
        crit, wc, Tc = best
    else:
        crit = wc = Tc = None
        if not stable0:
            notes.append("not stable at d = 0: no critical delay")
    return RekasiusResult(
        crossings=tuple(out),
        spurious=tuple(spurious),
        critical_delay_s=None if crit is None else float(crit),
        crossing_frequency_rad_s=None if wc is None else float(wc),
        T_critical_s=None if Tc is None else float(Tc),
        stable_at_zero=stable0,
        resultant_degree=int(deg),
        notes=tuple(notes),
    )

