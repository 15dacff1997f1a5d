"""Static balance at t = 0: the state a run with ``initial = "equilibrium"`` starts from.

Unknowns: the plant state ``x``, the continuous-controller state ``xc``, the
digital controller state ``xd``, the delayed channels ``Sd`` (a constant
history), the command ``u`` (when the controller is cut out of the plant) and
the value ``phi`` of the nonlinear load ``f_nl`` (gravity ``-m g l cos y``, Part I
Fig. 4b, or the one-sided contact).  Equations::

    x' = 0,  xc' = 0,  xd = Ad xd + Bd m,  Sd = S[delayed channels],
    u = C xc + D m  (or Cd xd + Dd m),     phi = f_nl(y_e, v_e)

Every equation but the last is affine in the unknowns (the model is linear
apart from ``f_nl`` and the command limits), so the balance is solved without
Newton steps: the affine part is taken exactly (evaluated at the unit vectors),
row and column scaled and solved by SVD, which gives the whole solution set
``w = w_p + N t`` (``N``: the free directions, e.g. a position integrator).
On that set ``(y_e, phi)`` moves on a point, a line or a plane, and the scalar
relation ``phi = f_nl(y_e)`` is solved on it in closed form (contact: piecewise
linear) or by Brent's method on each monotone piece of
``alpha + beta y + m g l cos y`` (gravity; the pieces end where
``sin y = beta / (m g l)``), to 1e-14 relative in ``y``.  Of all solutions the
one with ``y_e`` nearest the configured operating point is taken (``y0`` of a
lifted mass, else 0); of two equally near, the one where the load acts as a
restoring spring (``d f_nl / dy <= 0``).  Command limits: when the unlimited
balance needs a command beyond a limit, the command is held at the limit and
the balance solved again.

The result is checked: the full (nonlinear, limited) residual must be below
``EQ_RTOL`` of the size of the terms of each equation; otherwise, or when no
solution exists (a weight heavier than the device can hold still), a
:class:`~strongarm.errors.ModelError` names ``simulation.initial``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from ..errors import ModelError

__all__ = ["EQ_RTOL", "Equilibrium", "equilibrium"]

#: Largest residual of the static balance, relative to the size of the terms of each equation.
EQ_RTOL = 1e-8
_RANK_RTOL = 1e-10  # singular values below this (after scaling) are free directions
_MAX_PIECES = 20000  # monotone pieces of the gravity equation searched on each side of y0


@dataclass
class Equilibrium:
    """The balance of every sample of a run (leading dimension N).

    Attributes
    ----------
    x, xc, xd, Sd : numpy.ndarray
        Plant, continuous-controller, digital-controller states and delayed channels.
    u : numpy.ndarray or None
        The command (N, 1) when the controller is outside the plant.
    y : numpy.ndarray
        ``y_e`` at the balance (N,).
    residual : numpy.ndarray
        Largest relative residual of each sample (N,).
    notes : list of str
    """

    x: np.ndarray
    xc: np.ndarray
    xd: np.ndarray
    Sd: np.ndarray
    u: np.ndarray | None
    y: np.ndarray
    residual: np.ndarray
    notes: list = field(default_factory=list)


def _mv(M, v):
    if M.ndim == 2:
        return v @ M.T
    return np.einsum("nab,nb->na", M, v)


class _Affine:
    """The affine part of the balance for every sample: ``F(w) = F0 + J w``, and the
    functionals ``y(w)``, ``v(w)``, ``ucmd(w)``."""

    def __init__(self, pl, Rk, digital):
        self.pl, self.Rk, self.dig = pl, Rk, digital
        self.N, self.n, self.nc = pl.N, pl.n, pl.nc
        self.nd = digital.Ad.shape[0] if digital is not None else 0
        self.nD = len(pl.cidx)
        self.nz = self.n + self.nc + self.nd + self.nD
        self.nu = 1 if pl.i_u else 0
        self.nphi = 1 if (pl.Lr_nl is not None and pl.nl is not None) else 0
        self.nw = self.nz + self.nu + self.nphi

    def split(self, w):
        n, nc, nd, nz = self.n, self.nc, self.nd, self.nz
        return (w[:, :n], w[:, n : n + nc], w[:, n + nc : n + nc + nd], w[:, n + nc + nd : nz],
                w[:, nz : nz + self.nu], w[:, nz + self.nu :])

    def signals(self, w):
        """``(S, xdot, meas)`` with the load ``phi`` and the command ``u`` taken from ``w``."""
        pl = self.pl
        x, _, _, Sd, u, phi = self.split(w)
        S = _mv(pl.Lx, x)
        xd = _mv(pl.Ax, x)
        if self.nD:
            S = S + _mv(pl.Ld, Sd)
            xd = xd + _mv(pl.Bd, Sd)
        if self.Rk is not None and pl.Lr_k is not None:
            S = S + _mv(pl.Lr_k, self.Rk)
            xd = xd + _mv(pl.Br_k, self.Rk)
        if self.nphi:
            S = S + _mv(pl.Lr_nl, phi)
            xd = xd + _mv(pl.Br_nl, phi)
        if self.nu:
            S = S + _mv(pl.Lr_u, u)
            xd = xd + _mv(pl.Br_u, u)
        return S, xd, S[:, pl.meas_idx]

    def ucmd(self, w, meas):
        pl = self.pl
        _, xc, xdg, _, _, _ = self.split(w)
        if self.dig is not None:
            return xdg @ self.dig.Cd.T + meas @ self.dig.Dd.T
        return _mv(pl.cC, xc) + _mv(pl.cD, meas)

    def evaluate(self, w, u_fixed=None):
        """Rows of the affine balance, and ``y``, ``phi``."""
        pl = self.pl
        S, xdot, meas = self.signals(w)
        _, xc, xdg, Sd, u, phi = self.split(w)
        parts = [xdot]
        if self.nc:
            parts.append(_mv(pl.cA, xc) + _mv(pl.cB, meas))
        if self.nd:
            parts.append(xdg @ (self.dig.Ad - np.eye(self.nd)).T + meas @ self.dig.Bd.T)
        if self.nD:
            parts.append(Sd - S[:, pl.cidx])
        if self.nu:
            parts.append(u - (self.ucmd(w, meas) if u_fixed is None else u_fixed))
        return np.concatenate(parts, axis=1), S[:, pl.iy], S[:, pl.iv]

    def matrices(self, u_fixed=None):
        """``F0 (N, m)``, ``J (N, m, nw)``, ``y0 (N,)``, ``gy (N, nw)`` (exact: the map is affine)."""
        N, nw = self.N, self.nw
        zero = np.zeros((N, nw))
        F0, y0, _ = self.evaluate(zero, u_fixed)
        J = np.empty((N, F0.shape[1], nw))
        gy = np.empty((N, nw))
        for j in range(nw):
            e = zero.copy()
            e[:, j] = 1.0
            Fj, yj, _ = self.evaluate(e, u_fixed)
            # u - u_fixed: the fixed value is a constant, not a coefficient
            J[:, :, j] = Fj - F0
            gy[:, j] = yj - y0
        return F0, J, y0, gy


def _scaled_svd(A):
    """Row and column scaling (powers of two) of each ``A[n]`` (shape (N, m, k)), and the SVD of
    the scaled matrices: ``(Dr, Dc, U, s, Vt)``, all stacked over the samples."""
    N, m, k = A.shape
    Dr = np.ones((N, m))
    Dc = np.ones((N, k))
    B = A.copy()

    def pow2(v):
        return np.where(v > 0, 2.0 ** -np.round(np.log2(np.where(v > 0, v, 1.0))), 1.0)

    for _ in range(3):
        r = pow2(np.max(np.abs(B), axis=2))
        B = B * r[:, :, None]
        Dr = Dr * r
        c = pow2(np.max(np.abs(B), axis=1))
        B = B * c[:, None, :]
        Dc = Dc * c
    U, s, Vt = np.linalg.svd(B)
    return Dr, Dc, U, s, Vt


def _load_fn(nl):
    """``f_nl(y)`` at rest (``v = 0``) and its slope."""
    if nl["kind"] == "gravity":
        mgl = nl["mgl"]
        return (lambda y: -mgl * math.cos(y)), (lambda y: mgl * math.sin(y))
    K, yc = nl["K"], nl["y_c"]
    return (lambda y: -K * (y - yc) if y > yc else 0.0), (lambda y: -K if y > yc else 0.0)


def _pick(cands, target, slope):
    """The candidate nearest ``target``; of equally near ones, the restoring one (slope <= 0)."""
    if not cands:
        return None
    d = min(abs(c - target) for c in cands)
    near = [c for c in cands if abs(c - target) <= d + 1e-12 * max(1.0, abs(target), d)]
    rest = [c for c in near if slope(c) <= 0]
    return min(rest or near)


def _solve_on_line(nl, alpha, beta, target):
    """All ``y`` with ``alpha + beta y = f_nl(y)`` (at rest), the one nearest ``target``; None if none.

    ``beta = 0`` and ``alpha`` given: the load is fixed by the linear balance and ``y`` is free."""
    f, slope = _load_fn(nl)
    if nl["kind"] == "contact":
        K, yc = nl["K"], nl["y_c"]
        cands = []
        if beta == 0.0:
            if abs(alpha) <= 1e-12 * K * max(1.0, abs(yc)):
                cands.append(min(target, yc))  # out of contact: any y <= y_c
        elif -alpha / beta <= yc:
            cands.append(-alpha / beta)
        if beta + K != 0.0:
            yk = (K * yc - alpha) / (beta + K)
            if yk > yc:
                cands.append(yk)
        elif abs(alpha - K * yc) <= 1e-12 * max(1.0, abs(alpha)):
            cands.append(max(target, yc))
        return _pick(cands, target, slope)
    mgl = nl["mgl"]
    if beta == 0.0:
        c = -alpha / mgl
        if abs(c) > 1.0 + 1e-12:
            return None
        a = math.acos(max(-1.0, min(1.0, c)))
        k = round((target - a) / (2 * math.pi))
        cands = [a + 2 * math.pi * kk for kk in (k - 1, k, k + 1)]
        k = round((target + a) / (2 * math.pi))
        cands += [-a + 2 * math.pi * kk for kk in (k - 1, k, k + 1)]
        return _pick(cands, target, slope)

    def h(y):
        return alpha + beta * y + mgl * math.cos(y)

    lo, hi = sorted(((-mgl - alpha) / beta, (mgl - alpha) / beta))
    if abs(beta) >= mgl:  # h is monotone on [lo, hi] and changes sign there
        return brentq(h, lo, hi, xtol=1e-300, rtol=1e-14, maxiter=400)
    # h is monotone between the points where h' = beta - mgl sin y = 0; search the pieces in a
    # window around the operating point that doubles until it holds the nearest root
    a = math.asin(beta / mgl)
    t0 = min(max(target, lo), hi)
    R = 4 * math.pi
    while True:
        wl, wr = max(lo, t0 - R), min(hi, t0 + R)
        k0, k1 = math.floor(wl / (2 * math.pi)) - 1, math.ceil(wr / (2 * math.pi)) + 1
        crit = [b + 2 * math.pi * k for k in range(k0, k1 + 1) for b in (a, math.pi - a)]
        pts = [wl] + sorted(p for p in crit if wl < p < wr) + [wr]
        found = []
        for p, q in zip(pts[:-1], pts[1:]):
            hp, hq = h(p), h(q)
            if hp == 0.0:
                found.append(p)
            elif hp * hq < 0:
                found.append(brentq(h, p, q, xtol=1e-300, rtol=1e-14, maxiter=400))
        if h(wr) == 0.0:
            found.append(wr)
        reach = min(target - wl if wl > lo else math.inf, wr - target if wr < hi else math.inf)
        if found and min(abs(y - target) for y in found) <= reach:
            return _pick(found, target, slope)
        if (wl <= lo and wr >= hi) or R > _MAX_PIECES * math.pi:
            return _pick(found, target, slope)
        R *= 2


def _nullspace(s, Vt, tol=_RANK_RTOL):
    smax = s[0] if s.size else 0.0
    r = int(np.count_nonzero(s > tol * max(smax, 1e-300)))
    return r, Vt[r:].T


def _solve_sample(F0, svd, y0c, gy, iphi, nl, target):
    """One sample (``svd``: its scaled SVD of the balance matrix): ``(w, column scale)``, or
    ``(None, why)`` when there is no balance."""
    b = -F0
    Dr, Dc, U, s, Vt = svd
    r, Nsp = _nullspace(s, Vt)
    # particular (minimum-norm in the scaled unknowns) solution
    Ub = (U.T @ (Dr * b))[:r]
    wp_s = Vt[:r].T @ (Ub / s[:r])
    gy_s = gy * Dc
    if iphi is None:
        # linear: a free position is put at the operating point
        if Nsp.shape[1]:
            m = gy_s @ Nsp
            if np.max(np.abs(m)) > 1e-9 * max(np.max(np.abs(gy_s)), 1e-300):
                t = m * ((target - (y0c + gy_s @ wp_s)) / (m @ m))
                wp_s = wp_s + Nsp @ t
        return Dc * wp_s, Dc
    ephi_s = np.zeros_like(gy_s)
    ephi_s[iphi] = Dc[iphi]
    yp, php = y0c + gy_s @ wp_s, ephi_s @ wp_s
    k = Nsp.shape[1]
    if k == 0:
        return Dc * wp_s, Dc  # the balance fixes everything: the residual check decides
    M = np.vstack([gy_s @ Nsp, ephi_s @ Nsp])
    ny = np.max(np.abs(gy_s)) or 1.0
    nph = np.max(np.abs(ephi_s)) or 1.0
    Mn = M / np.array([[ny], [nph]])
    sm = np.linalg.svd(Mn, compute_uv=False)
    rank = int(np.count_nonzero(sm > 1e-9 * max(sm[0], 1e-300))) if sm.size else 0
    f, _ = _load_fn(nl)
    if rank == 0:
        return Dc * wp_s, Dc
    if rank == 2:
        y_t = target
        goal = np.array([y_t - yp, f(y_t) - php])
    else:
        # (y, phi) = (yp, php) + d s on a line
        Um, _, _ = np.linalg.svd(Mn)
        d = Um[:, 0] * np.array([ny, nph])
        dy, dph = d
        if abs(dy) * nph <= 1e-12 * abs(dph) * ny:
            y_t = yp  # y fixed by the linear balance; the load follows
        else:
            beta = dph / dy
            if abs(beta) * ny <= 1e-12 * nph * max(1.0, abs(yp)):
                beta = 0.0
            alpha = php - beta * yp
            y_t = _solve_on_line(nl, alpha, beta, target)
            if y_t is None:
                return None, _no_solution(nl, alpha, beta)
        goal = np.array([y_t - yp, f(y_t) - php])
        if abs(dy) * nph <= 1e-12 * abs(dph) * ny:
            goal[0] = 0.0
    t = np.linalg.lstsq(M, goal, rcond=None)[0]
    return Dc * (wp_s + Nsp @ t), Dc


def _no_solution(nl, alpha, beta):
    if nl["kind"] == "gravity" and beta == 0.0:
        return (f"no static equilibrium at t = 0: holding the load still needs a gravity torque of {abs(alpha):.6g} "
                f"but m g l = {nl['mgl']:.6g} at most; start from rest (simulation.initial = \"rest\") or change the "
                "load or the initial inputs")
    return (f"no static equilibrium at t = 0 with the {nl['kind']} load; start from rest "
            "(simulation.initial = \"rest\") or change the load or the initial inputs")


def _full_residual(pl, Rk, digital, z, nd):
    """The balance with the real load ``f_nl`` and the limited command: ``(rows, u)``."""
    N, n, nc = pl.N, pl.n, pl.nc
    x, xc, xd, Sd = z[:, :n], z[:, n : n + nc], z[:, n + nc : n + nc + nd], z[:, n + nc + nd :]
    u0 = np.zeros((N, 1)) if pl.i_u else None
    u = u0
    parts = []
    if digital is not None:
        S0, _, _, _ = pl.evaluate(x, xc, Sd, Rk, u0)
        meas = S0[:, pl.meas_idx]
        ucmd = xd @ digital.Cd.T + meas @ digital.Dd.T
        Dm = pl.Lr_u[..., pl.meas_idx, 0] if pl.Lr_u is not None else None
        if Dm is not None and np.any(Dm != 0.0):
            # a measured signal that responds instantly to the held command contains it at rest:
            # u = limit((Cd xd + Dd m0) / (1 - Dd Dm)), m = m0 + Dm u (the affine rows say the same)
            bd = Dm @ digital.Dd[0]
            bd = bd[..., None] if np.ndim(bd) else bd
            u = pl.limit(ucmd / (1.0 - bd), None, 0.0)
            meas = meas + Dm * u
        else:
            u = pl.limit(ucmd, None, 0.0)
    S, xdot, xcdot, ucur = pl.evaluate(x, xc, Sd, Rk, u)
    parts.append(xdot)
    if nc:
        parts.append(xcdot)
    if digital is not None and nd:
        parts.append(xd @ (digital.Ad - np.eye(nd)).T + meas @ digital.Bd.T)
    if pl.cidx:
        parts.append(Sd - S[:, pl.cidx])
    return np.concatenate(parts, axis=1), ucur


def equilibrium(pl, Rk0: np.ndarray, digital, target: float = 0.0) -> Equilibrium:
    """Static balance of every sample for the inputs at t = 0 (see the module docstring).

    ``target``: the operating point ``y0`` (rad or m) that picks the branch of a periodic or
    piecewise load.  Raises :class:`ModelError` (field ``simulation.initial``) when a sample has
    no balance, or when the balance found leaves a residual above ``EQ_RTOL``.
    """
    N = pl.N
    Rk = np.broadcast_to(Rk0, (N, len(Rk0))) if Rk0.size else None
    aff = _Affine(pl, Rk, digital)
    nl = pl.nl if aff.nphi else None
    iphi = aff.nz + aff.nu if aff.nphi else None
    L = pl.m.limits
    W = np.zeros((N, aff.nw))
    Dcs = np.ones((N, aff.nw))
    notes = []
    for fixed in (None, "limit"):
        if fixed is None:
            F0, J, y0c, gy = aff.matrices()
            todo = range(N)
        else:
            # samples whose command is beyond a limit: hold it at the limit and solve again
            if not (aff.nu and L.active):
                break
            _, _, meas = aff.signals(W)
            uc = aff.ucmd(W, meas)[:, 0]
            over = [j for j in range(N) if uc[j] > L.hi or uc[j] < L.lo]
            if not over:
                break
            ufix = np.clip(uc, L.lo, L.hi)[:, None]
            F0, J, y0c, gy = aff.matrices(u_fixed=ufix)
            # the command row is now u - u_fixed: drop the dependence on ucmd
            todo = over
            notes.append("the balance at t = 0 needs a command beyond its limit: the command starts at the limit")
        svd = _scaled_svd(J)
        for j in todo:
            w, dc = _solve_sample(F0[j], tuple(a[j] for a in svd), y0c[j], gy[j], iphi, nl, target)
            if w is None:
                raise ModelError(dc + (f" (sample {j})" if N > 1 else ""), "simulation.initial")
            W[j], Dcs[j] = w, dc
    x, xc, xd, Sd, u, _ = aff.split(W)
    z = W[:, : aff.nz]
    rows, ucur = _full_residual(pl, Rk, digital, z, aff.nd)
    # a backward error per row: the residual against the size of the row's terms at the balance
    # plus the row's size for unknowns of the solution's magnitude (in the balanced unknowns)
    F0, J, _, _ = aff.matrices()
    wmax = np.max(np.abs(W / Dcs), axis=1) if aff.nw else np.zeros(N)
    scale = (np.abs(F0) + np.einsum("nab,nb->na", np.abs(J), np.abs(W))
             + np.einsum("nab,nb->na", np.abs(J), Dcs) * wmax[:, None])
    scale = scale[:, : rows.shape[1]]
    rel = np.abs(rows) / np.maximum(scale, 1e-300)
    rel = np.where(np.abs(rows) == 0, 0.0, rel)
    worst = np.max(rel, axis=1) if rel.size else np.zeros(N)
    if np.any(~np.isfinite(worst)) or np.any(worst > EQ_RTOL):
        j = int(np.argmax(np.where(np.isfinite(worst), worst, np.inf)))
        raise ModelError(
            f"no static equilibrium at t = 0 was found{f' for sample {j}' if N > 1 else ''}: the balance leaves a "
            f"residual of {worst[j]:.3g} of its terms (tolerance {EQ_RTOL:g}); the inputs at t = 0 cannot be held "
            "still (e.g. a constant force on a free integrator); start from rest (simulation.initial = \"rest\")",
            "simulation.initial")
    y = pl.evaluate(x, xc, Sd, Rk, ucur)[0][:, pl.iy]
    if nl is not None and nl["kind"] == "gravity" and N == 1:
        notes.append(
            f"initial state: static balance at y_e = {y[0]:.6g} rad, the solution nearest the operating point "
            f"y0 = {target:g} rad (residual {worst[0]:.1g} of the terms)")
    return Equilibrium(x, xc, xd, Sd, ucur if aff.nu else None, y, worst, notes)
