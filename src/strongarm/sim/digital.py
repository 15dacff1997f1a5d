"""Discretisation of a continuous controller for the digital implementation.

The controller (``u_e = H1 f_eh + H2 f_en``, or the force augmenting law)
is realised in continuous state space and discretised at the sample time
``Ts``:

* ``"zoh"``: exact for a zero-order-held input, ``[Ad Bd; 0 I] = expm([A B; 0 0] Ts)``;
* ``"tustin"``: the bilinear map ``s = (2/T) (z - 1)/(z + 1)``, with
  prewarping at ``w_p`` when given (``T = 2 tan(w_p Ts / 2) / w_p`` so the
  frequency response matches the continuous one exactly at ``w_p``).

The discrete controller runs, at each sample ``k``, in this order (the same
order as the C runtime, which the equality tests rely on)::

    u[k]   = Cd x[k] + Dd m[k]
    x[k+1] = Ad x[k] + Bd m[k]

The measurement ``m[k]`` is taken at the sample instant before ``u[k]`` is
applied: a measured signal that responds instantly to the command (the arm's
inertia on a velocity-controlled extender's acceleration) sees the command
held from sample ``k - 1``, so the sampled loop is causal whatever ``Dd``
(the simulator, the sampled-loop analysis and the C runtime alike).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from ..errors import ModelError

__all__ = ["DiscreteController", "discretize"]


@dataclass(frozen=True)
class DiscreteController:
    """A discrete state-space controller ``x[k+1] = Ad x + Bd m``, ``u = Cd x + Dd m``.

    Attributes
    ----------
    Ad, Bd, Cd, Dd : numpy.ndarray
    Ts : float
        Sample time, s.
    method : str
    prewarp_rad_s : float or None
    inputs : tuple of str
        Names of the measured signals ``m`` in order.
    output : str
        Name of the command.
    """

    Ad: np.ndarray
    Bd: np.ndarray
    Cd: np.ndarray
    Dd: np.ndarray
    Ts: float
    method: str
    prewarp_rad_s: float | None
    inputs: tuple
    output: str

    def step(self, x: np.ndarray, m: np.ndarray):
        """One sample: returns ``(u, x_next)`` (works on batches: leading dimension N)."""
        u = x @ self.Cd.T + m @ self.Dd.T
        x1 = x @ self.Ad.T + m @ self.Bd.T
        return u, x1


def discretize(A, B, C, D, Ts: float, method: str = "zoh", prewarp_rad_s: float | None = None,
               inputs=(), output: str = "u") -> DiscreteController:
    """Discretise a continuous state-space controller (see the module docstring)."""
    A, B, C, D = (np.atleast_2d(np.asarray(M, float)) for M in (A, B, C, D))
    n = A.shape[0] if A.size else 0
    if not (Ts > 0 and math.isfinite(Ts)):
        raise ModelError(f"must be > 0, got {Ts}", "simulation.Ts")
    if n == 0:
        return DiscreteController(np.zeros((0, 0)), np.zeros((0, B.shape[1] if B.ndim == 2 else D.shape[1])),
                                  np.zeros((D.shape[0], 0)), D, Ts, method, prewarp_rad_s, tuple(inputs), output)
    m = B.shape[1]
    if method == "zoh":
        M = np.zeros((n + m, n + m))
        M[:n, :n] = A * Ts
        M[:n, n:] = B * Ts
        E = expm(M)
        Ad, Bd = E[:n, :n], E[:n, n:]
        Cd, Dd = C, D
    elif method == "tustin":
        T = Ts
        if prewarp_rad_s is not None:
            w = float(prewarp_rad_s)
            if not (0 < w < math.pi / Ts):
                raise ModelError(f"must be between 0 and the Nyquist frequency {math.pi / Ts:g} rad/s", "simulation.prewarp_rad_s")
            T = 2.0 * math.tan(w * Ts / 2.0) / w
        I = np.eye(n)
        Minv = np.linalg.inv(I - A * (T / 2.0))
        Ad = Minv @ (I + A * (T / 2.0))
        Bd = Minv @ B * T
        # output map with the standard bilinear state: x_c = (Ad + I)/2 x_d + ... ; use the
        # symmetric form: u = C (I - A T/2)^-1 x + (D + C (I - A T/2)^-1 B T/2) m
        Cd = C @ Minv
        Dd = D + C @ Minv @ B * (T / 2.0)
    else:
        raise ModelError(f"unknown discretisation {method!r} (zoh or tustin)", "simulation.discretization")
    return DiscreteController(Ad, Bd, Cd, Dd, Ts, method, prewarp_rad_s, tuple(inputs), output)
