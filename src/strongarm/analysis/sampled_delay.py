"""The sampled-data plant with reflex delays, lifted to one sample period.

Between two samples the plant is the delay equation of
:mod:`strongarm.sim.assemble` (Gadi et al. eqs 3-7 for the servo-reflex arm)::

    S   = Lx x + Ld S_del + Lr u          (u: the zero-order-held command)
    x'  = Ax x + Bd S_del + Bu u,         S_del,j(t) = S_cj(t - tau_j)

It is not finite-dimensional: its state includes the history of the delayed
signals over the longest delay.  The history is kept on a sub-grid of step
``h = Ts / q`` (``h`` no longer than the shortest delay), as a delay line of
``z^-1`` states of sub-steps: each sub-step stores the value of each delayed
source signal at its start (right limit) and at its end (left limit), so the
jumps the held command puts in a signal at the sample instants are stored
exactly (a source without a jump, one in which neither the command nor a
delayed signal acts at once, keeps only its end values: its start value is the
end value of the sub-step before).  A delay splits as ``tau = (n + f) h``: the whole multiple ``n`` is a
tap of the line, the fractional part ``f`` interpolates linearly within the
stored sub-step.

Over each sub-step the delayed input ``S_del`` is taken linear between its
values at both ends and the plant is integrated exactly for that input
(``expm`` of the augmented first-order-hold matrix); the command is exactly
constant over the sample.  The one approximation is therefore the
piecewise-linear history between sub-grid points (error ``O(h^2)``), and the
result is computed at ``q`` and ``2 q``: the difference of the spectral radii
is the stated error estimate.

The measured signals are stored as sources too: the measurement at sample
``k`` is their value at the end of the last sub-step (the left limit, before
the new command is applied, as in the simulator and the C runtime).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from ..errors import NotSupportedError

__all__ = ["LiftedPlant", "lift_delayed_plant", "MAX_LINE"]

#: Largest number of delay-line states (the lifted loop's eigenvalues are dense).
MAX_LINE = 1500


@dataclass(frozen=True)
class LiftedPlant:
    """One sample period of the delayed plant: ``z[k+1] = F z[k] + Fu u[k]``, measurement
    ``m[k] = Em z[k]`` (left limit at the sample instant).

    Attributes
    ----------
    F : numpy.ndarray
        ``(nz, nz)``: the plant state ``x`` first, then the delay line.
    Fu : numpy.ndarray
        ``(nz,)``: the held command's effect over one sample.
    Em : numpy.ndarray
        ``(nm, nz)``: the measured signals at the sample instant.
    q : int
        Sub-steps per sample.
    h : float
        Sub-step, s.
    taps : dict
        Delay (s) -> (whole sub-steps ``n``, fraction ``f``).
    """

    F: np.ndarray
    Fu: np.ndarray
    Em: np.ndarray
    q: int
    h: float
    taps: dict


def lift_delayed_plant(P, ui: int, meas_idx: list, taus: np.ndarray, Ts: float, q: int) -> LiftedPlant:
    """Lift the delayed :class:`~strongarm.sim.assemble.LinearModel` ``P`` (command input column
    ``ui``, measured signals ``meas_idx``, delays ``taus`` of ``P.delayed`` in s) over one sample
    ``Ts`` with ``q`` sub-steps (see the module docstring)."""
    n = P.n
    h = Ts / q
    nD = len(P.delayed)
    src = [P.index(c.src, c.k) for c in P.delayed]
    if np.any(taus <= 0):
        raise NotSupportedError("a delayed channel with a zero delay", "Ts")
    # sources stored in the line: the delayed channels' current signals, then the measured ones
    sources = sorted(set(src) | set(meas_idx))
    spos = {s: i for i, s in enumerate(sources)}
    ns = len(sources)
    lag = taus / h
    whole = np.floor(lag + 1e-9).astype(int)
    frac = np.where(np.abs(lag - np.round(lag)) < 1e-9, 0.0, lag - whole)
    if np.any(whole < 1):
        raise NotSupportedError("internal: a sub-step longer than a delay", "Ts")
    depth = int(max(1, np.max(whole + (frac > 0)))) if nD else 1
    # a source with neither the command nor a delayed signal in its current value is continuous:
    # its start value in one sub-step is its end value in the sub-step before, stored once
    Lx, Ld, Lu = P.Lx, P.Ld, P.Lr[:, ui]
    jumps = {s: bool(Lu[s] != 0.0 or (nD and np.any(Ld[s] != 0.0))) for s in sources}
    index = {}
    for s in sources:
        for i in range(1, depth + 1 + (0 if jumps[s] else 1)):
            index[(i, s, 1)] = len(index)
        if jumps[s]:
            for i in range(1, depth + 1):
                index[(i, s, 0)] = len(index)
    nl = len(index)
    if nl > MAX_LINE:
        raise NotSupportedError(
            f"the delays ({float(np.max(taus)):g} s) span {depth} sub-steps of {h:g} s: a delay line of {nl} "
            f"states, more than {MAX_LINE}; analyse a slower rate or simulate with --Ts", "Ts")

    def pos(i, s, end):  # index in z of source s, i sub-steps ago, start (0) or end (1)
        if not end and not jumps[s]:
            return n + index[(i + 1, s, 1)]
        return n + index[(i, s, end)]

    nz = n + nl
    # S_del at the start (P0) and at the end (P1) of the current sub-step, as maps of z
    P0 = np.zeros((nD, nz))
    P1 = np.zeros((nD, nz))
    for j in range(nD):
        s, w, f = src[j], int(whole[j]), float(frac[j])
        if f == 0.0:
            P0[j, pos(w, s, 0)] = 1.0
            P1[j, pos(w, s, 1)] = 1.0
        else:
            # t - tau at the start lies in the sub-step w + 1 ago at theta = 1 - f, at the end in w ago
            P0[j, pos(w + 1, s, 0)] = f
            P0[j, pos(w + 1, s, 1)] = 1.0 - f
            P1[j, pos(w, s, 0)] = f
            P1[j, pos(w, s, 1)] = 1.0 - f
    Bu = P.Br[:, ui]
    # exact integration over h for an input linear in time: expm of the first-order-hold matrix
    m = nD + 1
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n] = P.Ax * h
    M[:n, n:n + nD] = P.Bd * h
    M[:n, n + nD] = Bu * h
    M[n:n + m, n + m:] = np.eye(m)
    E = expm(M)
    Phi = E[:n, :n]
    G0 = E[:n, n:n + nD]
    Gu = E[:n, n + nD]
    G1 = E[:n, n + m:n + m + nD]
    # one sub-step z -> T z + Tu u
    T = np.zeros((nz, nz))
    Tu = np.zeros(nz)
    T[:n, :n] = Phi
    T[:n] += G0 @ P0 + G1 @ (P1 - P0)
    Tu[:n] = Gu
    # shift the line: i -> i + 1
    for (i, src_, e), k in index.items():
        if i > 1:
            T[n + k, pos(i - 1, src_, e)] = 1.0
    xplus = T[:n].copy()  # x at the end of the sub-step, as a map of z (u column separately)
    for s in sources:
        r1 = pos(1, s, 1)
        if jumps[s]:
            r0 = pos(1, s, 0)
            T[r0, :n] += Lx[s]
            if nD:
                T[r0] += Ld[s] @ P0
            Tu[r0] = Lu[s]
        T[r1] += Lx[s] @ xplus
        if nD:
            T[r1] += Ld[s] @ P1
        Tu[r1] = Lx[s] @ Gu + Lu[s]
    # q sub-steps with the same held command
    F = np.eye(nz)
    Fu = np.zeros(nz)
    for _ in range(q):
        F = T @ F
        Fu = T @ Fu + Tu
    Em = np.zeros((len(meas_idx), nz))
    for a, s in enumerate(meas_idx):
        Em[a, pos(1, s, 1)] = 1.0
    taps = {float(t): (int(w), float(f)) for t, w, f in zip(taus, whole, frac)}
    return LiftedPlant(F, Fu, Em, q, h, taps)


def substeps(taus: np.ndarray, Ts: float) -> int:
    """The smallest ``q`` with ``Ts / q`` no longer than the shortest delay, and even multiples
    of it kept (``q`` is doubled for the error estimate)."""
    tmin = float(np.min(taus))
    return max(1, int(math.ceil(Ts / tmin - 1e-9)))
