"""Rightmost characteristic roots of a retarded quasi-polynomial (spectral method).

Private engine behind :func:`strongarm.analysis.delays.rightmost_roots` and
:func:`strongarm.analysis.delays.stability_grid`; the public names are
re-exported there.

Method
------
At fixed delays the quasi-polynomial is collected as

.. math:: P(s) = p_0(s) + \\sum_k p_k(s)\\, e^{-s \\tau_k},
          \\qquad \\deg p_k < n = \\deg p_0  \\quad\\text{(retarded)}.

1. **Time scaling.**  ``s = rho * sigma`` with ``rho`` the geometric mean of
   the root moduli of ``p_0`` (:func:`strongarm._poly.scale_factor`), every
   polynomial divided by ``lead(p_0) rho^n``.  The scaled ``p_0`` is monic with
   coefficients of order one, the scaled delays are ``delta_k = rho tau_k``.
   Gadi et al.'s coefficients span 1e5..1e11 in SI units; after scaling they
   span about three decades.
2. **Delay-equation realisation.**  ``P(s) / p_0(s) = 1 + sum_k G_k(s) e^{-s tau_k}``
   with ``G_k = p_k / p_0`` strictly proper.  In controllable canonical form
   ``x' = A x + b u``, ``z_k = c_k x``, ``u(t) = -sum_k z_k(t - tau_k)`` is a
   retarded delay equation whose delayed terms ``-b c_k`` have rank one: the
   only histories needed are the *scalar* signals ``z_k`` on ``[-tau_k, 0]``.
3. **Infinitesimal generator, Chebyshev collocation** (Breda, Maset and
   Vermiglio; TDS-CONTROL and DDE-BIFTOOL use the same idea).  Each history is
   the transport equation ``v_t = v_theta`` on ``[-tau_k, 0]`` with inflow
   ``v(0) = z_k``; it is collocated at the ``N_k`` Chebyshev extremal nodes
   other than ``theta = 0``.  The generator becomes a real matrix of size
   ``n + sum_k N_k`` (instead of ``n (N + 1)`` for the companion-form
   generator), and its eigenvalues are exactly the roots of
   ``p_0(s) + sum_k p_k(s) r_{N_k}(s tau_k)`` where ``r_N`` is the collocation
   approximant of ``e^{-mu}`` (the value at ``-tau`` of the degree-``N``
   polynomial ``psi`` with ``psi(0) = 1``, ``psi' = mu psi`` at the nodes).
4. **Size rule.**  Roots with ``Re s >= gamma`` lie in ``|s| <= R(gamma)``
   (:func:`half_plane_radius`).  ``N_k = ceil(Y/2 + 4 Y^(1/3) + 3)`` with
   ``Y = R tau_k`` makes ``|r_N(mu) - e^{-mu}| <= 1e-5`` on the closed half
   disc ``|mu| <= Y, Re mu >= 0`` (checked in ``tests/test_delays_spectral.py``;
   the leading ``Y/2`` is the classical count for Chebyshev interpolation of
   ``e^{i Y theta/2}``).
5. **Newton on P itself.**  Every eigenvalue in ``|s| <= 1.5 R`` is refined
   by Newton's method on the unscaled-structure ``P(s)`` (in scaled units) to
   machine precision, duplicates merged.
6. **Convergence check.**  The discretisation is repeated with
   ``N'_k = ceil(1.25 N_k) + 4``; the refined roots with ``Re s >= gamma``
   must agree.  The eigenvalue-to-root distance before refinement is
   reported as well.

The stable verdict: every root satisfies ``Re s < -margin`` where ``margin``
defaults to ``1e-9 rho`` (rad/s).  Roots with ``|Re s| <= margin`` are
reported as marginal (``stable`` is False, ``marginal`` True).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .. import _poly
from ..delay import QPoly
from ..errors import AnalysisError, ModelError, NotSupportedError

__all__ = [
    "RightmostRoots",
    "StabilityGrid",
    "rightmost_roots",
    "stability_grid",
    "half_plane_radius",
    "line_size",
    "collocation_approximant",
]

#: relative stable/unstable threshold, times the time scale rho (rad/s)
MARGIN_REL = 1e-9


# ---------------------------------------------------------------------------
# shared helpers (also used by the delays package)
# ---------------------------------------------------------------------------
def check_qpoly(P, field: str = "P") -> QPoly:
    if not isinstance(P, QPoly):
        raise ModelError(f"expected a QPoly, got {type(P).__name__}", field)
    if P.is_zero:
        raise ModelError("the quasi-polynomial is identically zero", field)
    return P


def check_retarded(p0: np.ndarray, delayed: Sequence[np.ndarray], field: str = "P") -> int:
    """Degree of ``p0``; raises unless every delayed term has lower degree."""
    n = _poly.degree(p0)
    if n < 0:
        raise AnalysisError(
            "the delay-free part p0(s) is zero: the characteristic function is not "
            "of retarded type (every term is delayed)",
            field,
        )
    for c in delayed:
        m = _poly.degree(c)
        if m > n:
            raise NotSupportedError(
                f"a delayed term has degree {m} > {n} = degree of the delay-free part "
                "(advanced type: no finite stability analysis)",
                field,
            )
        if m == n:
            raise NotSupportedError(
                f"a delayed term has the same degree {n} as the delay-free part: the "
                "system is of neutral type, which this analysis does not handle",
                field,
            )
    return n


def scale_polys(p0: np.ndarray, others: Sequence[np.ndarray], rho: float | None = None):
    """Scaled polynomials ``p(rho sigma) / (lead(p0) rho^n)`` and ``rho``."""
    p0 = _poly.trim(np.asarray(p0, dtype=float))
    n = len(p0) - 1
    if rho is None:
        rho = _poly.scale_factor(p0) if n > 0 else 1.0
        if not np.isfinite(rho) or rho <= 0:
            rho = 1.0
    norm = p0[0] * rho**n

    def sc(c):
        c = _poly.trim(np.asarray(c, dtype=float))
        k = len(c) - 1
        return c * rho ** np.arange(k, -1, -1) / norm

    return sc(p0), [sc(c) for c in others], float(rho)


def poly_neg(c: np.ndarray) -> np.ndarray:
    """Coefficients of ``p(-s)``."""
    n = len(c) - 1
    return c * (-1.0) ** (n - np.arange(n + 1))


def abs2_in_u(c: np.ndarray) -> np.ndarray:
    """``|p(j w)|^2`` as a polynomial in ``u = w^2`` (exact even/odd split)."""
    c = np.asarray(c, dtype=float)
    n = len(c) - 1
    # p(jw) = sum_k c_k (jw)^k = E(w) + j O(w); index = power of w
    re = np.zeros(n + 1)
    im = np.zeros(n + 1)
    for i, ck in enumerate(c):
        k = n - i
        sgn = 1.0 if k % 4 in (0, 1) else -1.0
        if k % 2 == 0:
            re[k] += sgn * ck
        else:
            im[k] += sgn * ck
    e = re[0::2]  # E = sum_i e_i u^i
    o = im[1::2]  # O = w sum_i o_i u^i
    E2 = np.convolve(e, e)
    out = np.zeros(max(len(E2), 2 * len(o)))
    out[: len(E2)] += E2
    if o.size:
        O2 = np.convolve(o, o)  # O^2 = u * O2(u)
        out[1: 1 + len(O2)] += O2
    return _poly.trim(out[::-1])  # highest first


def eval_qp(polys: Sequence[np.ndarray], deltas, s, deriv: bool = True, dpolys=None):
    """``P(s)`` and ``dP/ds`` for ``P = polys[0] + sum_k polys[k] exp(-s deltas[k-1])``.

    ``deltas`` is a sequence of floats or of arrays broadcastable with ``s``;
    ``dpolys`` optionally holds the derivatives of ``polys``.
    """
    s = np.asarray(s, dtype=complex)
    if deriv and dpolys is None:
        dpolys = [_poly.derivative(c) for c in polys]
    with np.errstate(over="ignore", invalid="ignore"):
        val = _poly.polyval(polys[0], s)
        der = _poly.polyval(dpolys[0], s) if deriv else None
        for i, (c, d) in enumerate(zip(polys[1:], deltas), start=1):
            e = np.exp(-s * d)
            pv = _poly.polyval(c, s)
            val = val + pv * e
            if deriv:
                der = der + (_poly.polyval(dpolys[i], s) - d * pv) * e
    return val, der


#: A Newton iterate whose last relative step is below this (but above the iteration's own
#: tolerance) has stalled at the rounding floor; it counts as converged if its residual is small.
STALL_TOL = 1e-9


def newton(polys, deltas, s0, maxit: int = 40, tol: float = 4e-15):
    """Vectorised Newton iteration on the quasi-polynomial; returns (s, converged).

    ``deltas`` entries are floats or arrays broadcastable with ``s0``; only
    the entries not yet converged are iterated.
    """
    s = np.array(s0, dtype=complex, copy=True)
    shape = s.shape
    s = s.ravel()
    dl = [np.broadcast_to(np.asarray(d, dtype=float), shape).ravel() for d in deltas]
    dpolys = [_poly.derivative(c) for c in polys]
    conv = np.zeros(s.shape, dtype=bool)
    last = np.full(s.shape, np.inf)  # size of each entry's last step, relative
    act = np.arange(s.size)
    for _ in range(maxit):
        if act.size == 0:
            break
        sa = s[act]
        f, df = eval_qp(polys, [d[act] for d in dl], sa, dpolys=dpolys)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(df != 0, f / df, 0.0)
        step = np.where(np.isfinite(step), step, 0.0)
        sa = sa - step
        s[act] = sa
        rel = np.abs(step) / np.maximum(np.abs(sa), 1.0)
        last[act] = rel
        done = rel <= tol
        conv[act[done]] = True
        act = act[~done]
    # a root of a close pair (small dP/ds) stalls at the rounding floor of P / P' above tol: the
    # residual test below decides, with the last step small enough to be that floor
    conv |= last <= STALL_TOL
    # final residual check: |P| small compared with the size of its terms
    f, _ = eval_qp(polys, dl, s, deriv=False)
    with np.errstate(over="ignore", invalid="ignore"):
        mag = np.abs(_poly.polyval(np.abs(polys[0]), np.abs(s)))
        for c, d in zip(polys[1:], dl):
            mag = mag + np.abs(_poly.polyval(np.abs(c), np.abs(s))) * np.exp(-(s.real) * d)
        ok = np.isfinite(s) & np.isfinite(f) & (np.abs(f) <= 1e-10 * np.maximum(mag, 1e-300))
    return s.reshape(shape), (conv & ok).reshape(shape)


# ---------------------------------------------------------------------------
# Chebyshev collocation of a delay line
# ---------------------------------------------------------------------------
@functools.lru_cache(maxsize=512)
def _cheb(N: int) -> np.ndarray:
    """Chebyshev differentiation matrix on x_j = cos(j pi / N), j = 0..N (read-only)."""
    x = np.cos(np.pi * np.arange(N + 1) / N)
    c = np.ones(N + 1)
    c[0] = c[-1] = 2.0
    c = c * (-1.0) ** np.arange(N + 1)
    dX = x[:, None] - x[None, :]
    D = np.outer(c, 1.0 / c) / (dX + np.eye(N + 1))
    D = D - np.diag(D.sum(axis=1))
    D.setflags(write=False)
    return D


def collocation_approximant(N: int, mu) -> np.ndarray:
    """The collocation approximant ``r_N(mu)`` of ``exp(-mu)`` (for tests and docs).

    ``r_N(mu) = psi(-1)`` where ``psi`` has degree ``N``, ``psi(0) = 1`` and
    ``psi'(theta_j) = mu psi(theta_j)`` at the Chebyshev extremal nodes
    ``theta_j = (cos(j pi/N) - 1)/2``, ``j = 1..N``.
    """
    D = 2.0 * _cheb(int(N))
    mu = np.atleast_1d(np.asarray(mu, dtype=complex))
    out = np.empty(mu.shape, dtype=complex)
    Dsub = D[1:, 1:]
    rhs = -D[1:, 0]
    eye = np.eye(N)
    for i, m in enumerate(mu.ravel()):
        out.ravel()[i] = np.linalg.solve(Dsub - m * eye, rhs)[-1]
    return out


def line_size(Y: float) -> int:
    """Chebyshev nodes for a delay line with ``Y = R * tau`` (radius times delay)."""
    Y = max(float(Y), 0.0)
    return int(math.ceil(Y / 2.0 + 4.0 * Y ** (1.0 / 3.0) + 3.0))


def _generator(p0: np.ndarray, pks: Sequence[np.ndarray], deltas: np.ndarray, Ns: Sequence[int]) -> np.ndarray:
    """Discretised generators for a batch of delay values (scaled units), shape ``(B, m, m)``.

    ``p0`` monic of degree n >= 1; ``deltas`` of shape ``(B, K)``, one column
    per ``pks[k]``, discretised by ``Ns[k]`` Chebyshev nodes.  A line with
    ``Ns[k] = 0`` (a delay equal to zero) merges its polynomial into ``p0``
    (``deg p_k < n`` keeps ``p0`` monic).
    """
    deltas = np.asarray(deltas, dtype=float)
    B = deltas.shape[0]
    n = len(p0) - 1
    lines = [(k, N) for k, N in enumerate(Ns) if N > 0]
    m = n + sum(N for _, N in lines)
    M = np.zeros((B, m, m))
    for k, N in enumerate(Ns):
        if N == 0:
            p0 = _poly.add(p0, pks[k])
    if n > 1:
        M[:, np.arange(n - 1), np.arange(1, n)] = 1.0
    M[:, n - 1, :n] = -p0[::-1][:n]
    off = n
    for k, N in lines:
        c = pks[k]
        ck = np.zeros(n)
        ck[: len(c)] = c[::-1]
        Dx = _cheb(N)
        scale = 2.0 / deltas[:, k]
        M[:, off:off + N, :n] = (scale[:, None] * Dx[1:, 0])[:, :, None] * ck
        M[:, off:off + N, off:off + N] = scale[:, None, None] * Dx[1:, 1:][None]
        M[:, n - 1, off + N - 1] -= 1.0
        off += N
    return M


# ---------------------------------------------------------------------------
# root-region bound
# ---------------------------------------------------------------------------
def _cauchy_radius(p0, pks, weights) -> float:
    n = len(p0) - 1
    maj = np.abs(p0[::-1]).astype(float)  # lowest first
    maj = maj.copy()
    for c, w in zip(pks, weights):
        a = np.abs(c[::-1]) * w
        maj[: len(a)] += a
    poly = -maj[:n]
    poly = np.concatenate([poly, [abs(p0[0])]])[::-1]  # highest first
    if not np.any(poly[1:]):
        return 0.0
    r = np.roots(poly)
    r = r[np.abs(r.imag) <= 1e-9 * np.maximum(np.abs(r), 1)].real
    r = r[r > 0]
    return float(r.max() * (1 + 1e-12)) if r.size else 0.0


def half_plane_radius(p0, pks, deltas, gamma: float = 0.0) -> tuple[float, str]:
    """A radius ``R`` with every root ``Re s >= gamma`` of ``P`` in ``|s| <= R``.

    Scaled units.  Roots satisfy ``|p0(s)| <= sum_k |p_k(s)| e^{-gamma delta_k}``.
    The Cauchy bound on that majorant is always valid.  When ``p0`` has no
    root in ``Re s >= gamma`` the function ``g = sum_k w_k |p_k / p0|`` is
    subharmonic on that half-plane and tends to 0 at infinity, so if
    ``g < 1`` on the boundary of ``{Re s > gamma, |s - gamma| > r}`` (an arc
    and two half-lines, sampled densely with a 5 % safety factor) there is no
    root outside ``|s - gamma| <= r``; the smallest such ``r`` on a geometric
    ladder is used.  Returns ``(R, method)``.
    """
    p0 = np.asarray(p0, dtype=float)
    weights = [math.exp(-gamma * d) for d in deltas]
    Rc = _cauchy_radius(p0, pks, weights)
    if not pks or Rc == 0.0:
        return Rc, "cauchy"
    r0 = _poly.roots(p0) if len(p0) > 1 else np.zeros(0)
    if r0.size and np.max(r0.real) >= gamma:
        return Rc, "cauchy"
    # boundary samples
    def g(s):
        den = np.abs(_poly.polyval(p0, s))
        num = np.zeros(s.shape)
        for c, w in zip(pks, weights):
            num = num + w * np.abs(_poly.polyval(c, s))
        return num / den

    span = Rc + abs(gamma)
    line_w = np.geomspace(1e-3 * span, span, 4000)
    gl = g(gamma + 1j * line_w)  # g(conj) = g for real coefficients
    ladder = np.geomspace(1e-3 * span, span, 60)
    phi = np.linspace(-np.pi / 2, np.pi / 2, 721)
    for r in ladder:
        if np.any(gl[line_w >= r] >= 1 / 1.05):
            continue
        if np.max(g(gamma + r * np.exp(1j * phi))) < 1 / 1.05:
            return float(min(r + abs(gamma), Rc)), "subharmonic"
    return Rc, "cauchy"


# ---------------------------------------------------------------------------
# results
# ---------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class RightmostRoots:
    """Rightmost characteristic roots at fixed delays (spectral method + Newton).

    Attributes
    ----------
    roots : tuple of complex
        The ``count`` rightmost roots (rad/s), sorted by decreasing real part,
        conjugate pairs both listed, each refined by Newton on ``P``.
    stable : bool
        Every root has ``Re s < -margin``.
    marginal : bool
        The rightmost real part is within ``margin`` of zero.
    max_real : float
        Real part of the rightmost root (1/s); ``-inf`` if ``P`` has no root.
    margin : float
        The threshold of the verdict (1/s).
    complete_right_of : float
        Every root with ``Re s >= complete_right_of`` is in ``all_roots``
        (guaranteed by the root-region bound up to the size rule).
    all_roots : tuple of complex
        Every refined root found inside ``|s| <= radius_rad_s``.
    radius_rad_s : float
        Radius of the disc the discretisation resolves.
    sizes : tuple of int
        Chebyshev nodes per delay line.
    delays_s : tuple of float
        The distinct total delays of the terms (s).
    converged : bool
        The second, larger discretisation gave the same roots (or ``verify``
        was off and every refined root was within 1 % of its eigenvalue).
    eig_error : float
        Largest relative distance between a discretised eigenvalue and its
        refined root, over the roots with ``Re s >= complete_right_of``.
    scale_rad_s : float
        The time scale ``rho`` used.
    notes : tuple of str
    """

    roots: tuple
    stable: bool
    marginal: bool
    max_real: float
    margin: float
    complete_right_of: float
    all_roots: tuple
    radius_rad_s: float
    sizes: tuple
    delays_s: tuple
    converged: bool
    eig_error: float
    scale_rad_s: float
    notes: tuple = ()

    @property
    def rightmost(self) -> complex | None:
        return self.roots[0] if self.roots else None


#: A delay longer than this (s) is called implausible for a human reflex in size errors (reflex
#: latencies are tens to a few hundred milliseconds).
PLAUSIBLE_REFLEX_S = 1.0


def too_large(need: int, max_size: int, radius_rad_s: float, delays, tau_max_s: float, fn: str) -> AnalysisError:
    """The error for a generator larger than ``max_size``: names the longest delay, says when it is
    implausibly long for a reflex (a value in ms read as s), and the size a call would need."""
    named = {k: float(v) for k, v in (delays or {}).items() if np.isfinite(float(v))}
    name = max(named, key=named.get) if named else None
    longest = named[name] if name else tau_max_s
    size = (f"resolving every root with Re s >= 0 (|s| <= {radius_rad_s:.4g} rad/s) at delays up to "
            f"{tau_max_s:.4g} s needs a spectral discretisation of size {need}, above the limit {max_size}")
    if longest > PLAUSIBLE_REFLEX_S:
        msg = (f"{longest:.6g} s is implausibly long for a reflex delay (delays are in seconds: 30 ms is "
               f"0.03): {size}; give the delay in seconds, or, for a delay truly this long, call "
               f"{fn}(..., max_size={need}) from Python (the command line keeps the limit)")
    else:
        msg = f"{size}; call {fn}(..., max_size={need}) from Python (the command line keeps the limit)"
    return AnalysisError(msg, name or "delays")


#: A delay shorter than this fraction of the model's time scale (1 / its frequency scale) is
#: named as the likely cause when the spectral method fails.
TINY_DELAY = 1e-6


def _tiny_delay(delays, rho: float) -> AnalysisError | None:
    """The error for a failure of the spectral method when a delay is far shorter than the
    model's time scale ``1/rho`` (s): the discretisation cannot resolve it (1e-300 s, a value in
    the wrong units); None when no delay is."""
    named = {k: float(v) for k, v in (delays or {}).items() if 0 < float(v) < TINY_DELAY / rho}
    if not named:
        return None
    name = min(named, key=named.get)
    return AnalysisError(f"{named[name]:.3g} s is too short against the model's time scale ({1 / rho:.3g} s) for the "
                         "spectral method to resolve its roots; give 0 for no delay", name)


def _prepare(P: QPoly, delays: Mapping[str, float] | None, field: str = "P"):
    check_qpoly(P, field)
    coll = P.collect(delays)
    taus = sorted(coll)
    p0 = coll.get(0.0, np.zeros(1))
    others = [(t, coll[t]) for t in taus if t > 0]
    n = check_retarded(p0, [c for _, c in others], field)
    return p0, others, n


def _merge(roots: np.ndarray, tol: float = 1e-8) -> np.ndarray:
    if roots.size == 0:
        return roots
    r = roots[np.argsort(-roots.real, kind="stable")]
    keep = []
    for z in r:
        if not any(abs(z - y) <= tol * max(abs(z), 1.0) for y in keep):
            keep.append(z)
    return np.asarray(keep, dtype=complex)


def _refined(p0s, pks_s, deltas, Ns, R):
    """Eigenvalues of the discretisation refined by Newton; scaled units.

    Returns ``(roots, err, unrefined)``: the distinct refined roots, the
    distance from each to its nearest eigenvalue (relative), and the
    eigenvalues whose Newton iteration failed and that are not close to a
    refined root (roots the listing would otherwise lose without a word).
    """
    M = _generator(p0s, pks_s, np.asarray(deltas, dtype=float)[None, :], Ns)[0]
    lam = np.linalg.eigvals(M)
    lam = lam[np.abs(lam) <= 1.5 * R]
    polys = [p0s] + list(pks_s)
    s, ok = newton(polys, deltas, lam)
    roots = _merge(s[ok])
    good = lam[ok]
    # distance eigenvalue -> refined root, per root
    err = np.array([np.min(np.abs(good - z)) / max(abs(z), 1.0) for z in roots]) if roots.size else np.zeros(0)
    bad = lam[~ok]
    if roots.size and bad.size:
        near = np.array([np.min(np.abs(roots - z)) <= 1e-3 * max(abs(z), 1.0) for z in bad])
        bad = bad[~near]
    return roots, err, bad


def _unmatched(a: np.ndarray, b: np.ndarray, tol: float = 1e-7) -> np.ndarray:
    """The entries of ``a`` with no entry of ``b`` within ``tol`` (relative)."""
    if b.size == 0:
        return a
    return np.asarray([z for z in a if np.min(np.abs(b - z)) > tol * max(abs(z), 1.0)], dtype=complex)


def rightmost_roots(
    P: QPoly,
    delays: Mapping[str, float] | None = None,
    count: int = 6,
    *,
    margin: float | None = None,
    radius: float | None = None,
    verify: bool = True,
    max_size: int = 1200,
) -> RightmostRoots:
    """Rightmost characteristic roots of a retarded quasi-polynomial at given delays.

    Parameters
    ----------
    P : QPoly
        The characteristic quasi-polynomial.
    delays : mapping of str to float
        A value (s) for every delay name of ``P``.
    count : int
        Number of rightmost roots to return (conjugates count separately).
    margin : float, optional
        Stable verdict threshold (1/s): stable iff every root has
        ``Re s < -margin``.  Default ``1e-9 * rho`` with ``rho`` the time scale.
    radius : float, optional
        Resolve at least the disc ``|s| <= radius`` (rad/s).  By default the
        disc is the root-region bound for ``Re s >= gamma`` where ``gamma`` is
        lowered until it is left of the ``count``-th root.
    verify : bool
        Repeat with a 25 % larger discretisation and compare (default True).
    max_size : int
        Largest generator size allowed.  If the disc containing every root
        with ``Re s >= -margin`` needs more, :class:`AnalysisError` is raised
        (no unproven verdict); if only the listing of ``count`` roots would,
        the listing is limited, ``complete_right_of`` says how far it is
        complete, and ``notes`` says so.

    Raises
    ------
    NotSupportedError
        For neutral or advanced quasi-polynomials.
    """
    count = int(count)
    if count < 1:
        raise AnalysisError(f"count must be >= 1, got {count}", "count")
    p0, others, n = _prepare(P, delays)
    taus = [t for t, _ in others]
    p0s, pks_s, rho = scale_polys(p0, [c for _, c in others])
    deltas = [rho * t for t in taus]
    mg = MARGIN_REL * rho if margin is None else float(margin)
    if not np.isfinite(mg) or mg < 0:
        raise AnalysisError(f"margin must be finite and >= 0, got {margin}", "margin")
    notes: list[str] = []

    if n == 0:
        # non-zero constant, no delayed terms (check_retarded forbids delayed ones)
        return RightmostRoots((), True, False, -math.inf, mg, -math.inf, (), 0.0, (), (), True, 0.0, rho,
                              ("P is a non-zero constant: no roots",))
    if not others:
        r = _poly.roots(p0)
        r = r[np.argsort(-r.real, kind="stable")]
        mr = float(r[0].real)
        return RightmostRoots(
            tuple(complex(z) for z in r[:count]), mr < -mg, abs(mr) <= mg, mr, mg, -math.inf,
            tuple(complex(z) for z in r), float(np.max(np.abs(r))), (), (), True, 0.0, rho,
            ("no delay at these values: polynomial roots",),
        )

    gamma = -mg / rho
    R, how = half_plane_radius(p0s, pks_s, deltas, gamma)
    base = max(_poly.roots(p0s).__abs__().max(), 1.0) * 1.25
    R = max(R, base)
    if radius is not None:
        R = max(R, float(radius) / rho)
    complete = gamma
    capped = False
    R_min = R  # the verdict needs at least this disc
    need = n + sum(line_size(R_min * d) for d in deltas)
    if need > max_size:
        raise too_large(need, max_size, R_min * rho, delays, max(taus), "rightmost_roots")
    for _attempt in range(16):
        Ns = [line_size(R * d) for d in deltas]
        if n + sum(Ns) > max_size:
            # shrink the disc for the listing to what the size budget allows,
            # never below the one the verdict needs
            while n + sum(Ns) > max_size and R > R_min:
                R = max(0.9 * R, R_min)
                Ns = [line_size(R * d) for d in deltas]
            capped = True
        roots, err, unref = _refined(p0s, pks_s, deltas, Ns, R)
        if capped:
            notes.append(f"generator size capped at {max_size}: resolved radius {R * rho:.4g} rad/s")
            complete = gamma
            break
        if roots.size < count:
            R *= 2.0
            continue
        g_c = float(roots[count - 1].real)
        if g_c >= gamma:
            complete = gamma
            break
        # make sure the listed roots are the rightmost: bound for Re s >= g_c
        R2, how2 = half_plane_radius(p0s, pks_s, deltas, g_c)
        if R2 <= R * (1 + 1e-9):
            complete = g_c
            break
        R = R2
        how = how2
    def doubtful(roots, unref, roots2, unref2):
        """Roots one discretisation has and the other has not, or that did not refine, in the
        listed band (a root near its border may appear in one set only: compared inside it)."""
        lo = complete + 1e-6
        a, b = roots[roots.real >= lo], roots2[roots2.real >= lo]
        extra = [_unmatched(a, b), _unmatched(b, a), unref[unref.real >= lo], unref2[unref2.real >= lo]]
        return np.concatenate(extra) if any(e.size for e in extra) else np.zeros(0, complex)

    bad = unref[unref.real >= complete + 1e-6]
    if verify:
        # the listing is checked against a 25 % larger discretisation; where they disagree
        # (a cluster of roots, a root that did not refine) both are enlarged, up to max_size
        for factor in (1.0, 2.0, 4.0):
            Nsf = Ns if factor == 1.0 else [int(math.ceil(factor * N)) + 4 for N in Ns]
            Ns2 = [int(math.ceil(1.25 * N)) + 4 for N in Nsf]
            if n + sum(Ns2) > max_size:
                break
            if factor != 1.0:
                roots, err, unref = _refined(p0s, pks_s, deltas, Nsf, R)
                Ns = Nsf
            roots2, _, unref2 = _refined(p0s, pks_s, deltas, Ns2, R)
            bad = doubtful(roots, unref, roots2, unref2)
            if bad.size == 0:
                break
    in_region = roots.real >= complete - 1e-12
    eig_error = float(np.max(err[in_region])) if np.any(in_region) else 0.0
    converged = eig_error <= 1e-2 and bad.size == 0
    if bad.size:
        worst = float(np.max(bad.real))
        if worst >= gamma:
            raise _tiny_delay(delays, rho) or AnalysisError(
                f"the spectral method could not settle the roots near Re s = {worst * rho:.4g} 1/s "
                "(discretisations of different sizes disagree, or a root did not refine): the stability "
                f"verdict is not established at size {n + sum(Ns)} (limit max_size = {max_size}; from Python, "
                f"rightmost_roots(..., max_size={4 * max_size}) tries larger discretisations)", "max_size")
        complete = max(complete, worst + 1e-6 * max(1.0, abs(worst)))
        notes.append(
            f"the discretisations disagree on roots near Re s = {worst * rho:.4g} 1/s: the listing is "
            f"complete only right of Re s = {complete * rho:.4g} (the verdict does not depend on them)")
    if roots.size == 0:
        raise _tiny_delay(delays, rho) or AnalysisError("the spectral method found no root; increase radius", "radius")
    mr = float(roots[0].real)
    # conjugate-symmetric tidy: tiny imaginary parts of real roots
    roots = np.where(np.abs(roots.imag) <= 1e-12 * np.maximum(np.abs(roots), 1), roots.real + 0j, roots)
    out = roots * rho
    return RightmostRoots(
        roots=tuple(complex(z) for z in out[:count]),
        stable=bool(mr * rho < -mg),
        marginal=bool(abs(mr * rho) <= mg),
        max_real=mr * rho,
        margin=mg,
        complete_right_of=complete * rho,
        all_roots=tuple(complex(z) for z in out),
        radius_rad_s=R * rho,
        sizes=tuple(Ns),
        delays_s=tuple(taus),
        converged=bool(converged),
        eig_error=eig_error,
        scale_rad_s=rho,
        notes=tuple(notes) + ((f"root region bound: {how}",) if how else ()),
    )


# ---------------------------------------------------------------------------
# stability on a grid of two delays
# ---------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class StabilityGrid:
    """Stable/unstable verdict on a grid of two delays by rightmost roots.

    Attributes
    ----------
    names : tuple of str
        The two delay names (rows follow ``names[0]``, columns ``names[1]``).
    d1_s, d2_s : ndarray
        Grid values (s).
    stable : ndarray of bool, shape (len(d1_s), len(d2_s))
    max_real : ndarray of float
        Real part of the rightmost root (1/s) at each point.
    margin : float
    radius_rad_s : float
        Resolved radius (the bound for roots with ``Re s >= -margin``).
    rechecked : int
        Points recomputed with doubled sizes because a refined root strayed
        more than 1 % from its eigenvalue.
    notes : tuple of str
    """

    names: tuple
    d1_s: np.ndarray
    d2_s: np.ndarray
    stable: np.ndarray
    max_real: np.ndarray
    margin: float
    radius_rad_s: float
    rechecked: int
    notes: tuple = ()


def _grid_terms(P: QPoly, names):
    """P = sum_e p_e(s) exp(-s (e1 d1 + e2 d2)) as lists (exponents, polys)."""
    check_qpoly(P)
    if len(names) != 2 or names[0] == names[1]:
        raise AnalysisError(f"names must be two distinct delay names, got {names!r}", "names")
    extra = [nm for nm in P.delay_names_used() if nm not in names]
    if extra:
        raise AnalysisError(f"P uses delays {extra} not in names={tuple(names)}", "names")
    idx = [P.names.index(nm) if nm in P.names else None for nm in names]
    exps, polys = [], []
    for e, c in P.terms.items():
        k = tuple(e[i] if i is not None else 0 for i in idx)
        exps.append(k)
        polys.append(c)
    return exps, polys


def stability_grid(
    P: QPoly,
    d1_values,
    d2_values,
    names: Sequence[str] = ("d1", "d2"),
    *,
    margin: float | None = None,
    progress: Callable[[int, int], None] | None = None,
    max_size: int = 1200,
) -> StabilityGrid:
    """Stable/unstable verdict by rightmost roots on a ``(d1, d2)`` grid.

    The root-region bound for ``Re s >= -margin`` does not depend on the
    delays, so one radius serves the whole grid; the delay-line sizes follow
    the rule of :func:`rightmost_roots` per point, points with the same sizes
    are solved as one batch (``numpy.linalg.eigvals`` on a stack), and every
    eigenvalue in the resolved disc is refined by Newton on ``P``.  A point
    whose refined roots stray more than 1 % from their eigenvalues is redone
    with doubled sizes (counted in ``rechecked``).

    Parameters
    ----------
    P : QPoly
    d1_values, d2_values : array_like
        Grid values (s) of ``names[0]`` and ``names[1]``; non-negative.
    names : pair of str
    margin : float, optional
        As in :func:`rightmost_roots`.
    progress : callable, optional
        Called as ``progress(done, total)`` after each batch.
    max_size : int
        Largest generator size allowed (:class:`AnalysisError` beyond).

    ``max_real`` is the rightmost real part among the roots in the resolved
    disc: exact whenever it is ``>= -margin`` (every such root lies in the
    disc); for stable points a root further left but outside the disc could be
    the true rightmost one.
    """
    names = tuple(names)
    exps, polys = _grid_terms(P, names)
    d1 = np.asarray(d1_values, dtype=float).ravel()
    d2 = np.asarray(d2_values, dtype=float).ravel()
    for nm, v in zip(names, (d1, d2)):
        if v.size == 0 or not np.all(np.isfinite(v)) or np.any(v < 0):
            raise ModelError(f"grid values of {nm!r} must be finite and >= 0", "delays")
    p0 = np.zeros(1)
    for e, c in zip(exps, polys):
        if e == (0, 0):
            p0 = _poly.add(p0, c)
    delayed_idx = [i for i, e in enumerate(exps) if e != (0, 0)]
    check_retarded(p0, [polys[i] for i in delayed_idx])
    p0s, pks_all, rho = scale_polys(p0, [polys[i] for i in delayed_idx])
    E = np.array([exps[i] for i in delayed_idx], dtype=float).reshape(-1, 2)
    mg = MARGIN_REL * rho if margin is None else float(margin)
    # radius bound independent of delays (weights exp(margin * delta) ~ 1 for tiny margins);
    # use the largest delays in the grid for the weights
    big = [rho * float(E[k] @ [d1.max(), d2.max()]) for k in range(len(E))]
    R, how = half_plane_radius(p0s, pks_all, big, -mg / rho)
    n = len(p0s) - 1
    D1, D2 = np.meshgrid(d1, d2, indexing="ij")
    flat1, flat2 = D1.ravel(), D2.ravel()
    taus = np.outer(flat1, E[:, 0]) + np.outer(flat2, E[:, 1]) if len(E) else np.zeros((flat1.size, 0))
    deltas = rho * taus  # (npts, K)
    # zero delays merge into p0: handle by giving that line zero length -> use polynomial part
    sizes = np.vectorize(lambda y: line_size(y) if y > 0 else 0)(R * deltas) if len(E) else np.zeros((flat1.size, 0), int)
    if sizes.size and n + int(sizes.sum(axis=1).max()) > max_size:
        worst = int(np.argmax(sizes.sum(axis=1)))
        raise too_large(n + int(sizes.sum(axis=1).max()), max_size, R * rho,
                        {names[0]: float(flat1[worst]), names[1]: float(flat2[worst])},
                        float(taus[worst].max()), "stability_grid")
    max_real = np.full(flat1.size, np.nan)
    keys = {}
    for i in range(flat1.size):
        keys.setdefault(tuple(sizes[i]), []).append(i)
    total, done = flat1.size, 0
    pending = []
    for key, idx in keys.items():
        idx = np.asarray(idx)
        mr, bad = _grid_batch(p0s, pks_all, deltas[idx], key, R)
        max_real[idx] = mr
        pending.extend(idx[bad].tolist())
        done += idx.size
        if progress is not None:
            progress(done, total)
    for i in pending:
        key = tuple(2 * k for k in sizes[i])
        mr, bad = _grid_batch(p0s, pks_all, deltas[[i]], key, 2 * R)
        max_real[i] = mr[0]
    stable = max_real < -mg / rho
    notes = [f"root region bound: {how}"]
    if pending:
        notes.append(f"{len(pending)} points recomputed with doubled sizes")
    return StabilityGrid(
        names=names,
        d1_s=d1,
        d2_s=d2,
        stable=stable.reshape(D1.shape),
        max_real=(max_real * rho).reshape(D1.shape),
        margin=mg,
        radius_rad_s=R * rho,
        rechecked=len(pending),
        notes=tuple(notes),
    )


def _grid_batch(p0s, pks_all, deltas, key, R):
    """Rightmost real part (scaled) for a batch of points sharing line sizes."""
    B = deltas.shape[0]
    M = _generator(p0s, pks_all, deltas, key)
    lam_all = np.linalg.eigvals(M)  # (B, m)
    polys = [p0s] + list(pks_all)
    # refine the rightmost few eigenvalues inside the resolved disc (the verdict
    # depends on the rightmost root only; inside the disc the eigenvalues are
    # accurate, so the rightmost root is the refinement of one of these)
    key = np.where(np.abs(lam_all) <= 1.5 * R, lam_all.real, -np.inf)
    kk = min(8, lam_all.shape[1])
    top = np.argsort(-key, axis=1)[:, :kk]
    lam = np.take_along_axis(lam_all, top, axis=1)
    inside = np.isfinite(np.take_along_axis(key, top, axis=1))
    dl = [deltas[:, k][:, None] for k in range(deltas.shape[1])]
    s0 = np.where(inside, lam, 0.0)
    s, ok = newton(polys, dl, s0)
    ok &= inside
    re = np.where(ok, s.real, -np.inf)
    mr = re.max(axis=1)
    # convergence indicator: the rightmost refined root must be close to an eigenvalue
    j = np.argmax(re, axis=1)
    sr = s[np.arange(B), j]
    dist = np.min(np.abs(lam_all - sr[:, None]), axis=1) / np.maximum(np.abs(sr), 1.0)
    strayed = ok & (np.abs(s - lam) > 1e-2 * np.maximum(np.abs(s), 1.0)) & (s.real > -0.05 * R)
    bad = (dist > 1e-2) | strayed.any(axis=1) | ~np.isfinite(mr)
    return mr, bad
