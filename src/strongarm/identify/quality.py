"""Fit quality: VAF, NRMSE (MATLAB ``compare``'s figure) and residual whiteness.

* ``VAF = 100 (1 - ||e||^2 / ||y||^2)`` % for a complex frequency response
  (``e = y - y_hat``, both weighted as in the fit), and
  ``100 (1 - var(e) / var(y))`` % for a real time signal;
* ``NRMSE = ||e|| / ||y - mean(y)||`` (``compare``'s fit is ``100 (1 - NRMSE)`` %);
* whiteness: the Ljung-Box statistic of the residual's autocorrelation over
  ``m`` lags, against chi-square with ``m`` (real) or ``2 m`` (complex: real and
  imaginary parts) degrees of freedom.  Across frequency bins a model error
  shows as correlated residuals; white residuals say the misfit is noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

__all__ = ["Whiteness", "vaf_pct", "nrmse", "whiteness"]


@dataclass(frozen=True)
class Whiteness:
    """Ljung-Box test of a residual sequence.

    Attributes
    ----------
    lags : int
    statistic : float
        ``Q``.
    p_value : float
        Probability of a ``Q`` this large for white residuals.
    white : bool
        ``p_value >= 0.01``.
    max_abs_autocorrelation : float
        Largest ``|rho_k|`` over the lags.
    """

    lags: int
    statistic: float
    p_value: float
    white: bool
    max_abs_autocorrelation: float


def vaf_pct(y, y_hat, weights=None) -> float:
    """Variance accounted for, percent (complex: relative to ``||y||^2``; real: to ``var(y)``)."""
    y = np.asarray(y)
    e = y - np.asarray(y_hat)
    wt = 1.0 if weights is None else np.asarray(weights)
    if np.iscomplexobj(y) or np.iscomplexobj(e):
        den = np.sum(np.abs(wt * y) ** 2)
        return float(100.0 * (1.0 - np.sum(np.abs(wt * e) ** 2) / den)) if den > 0 else float("nan")
    vy = np.var(wt * y)
    return float(100.0 * (1.0 - np.var(wt * e) / vy)) if vy > 0 else float("nan")


def nrmse(y, y_hat, weights=None) -> float:
    """``||e|| / ||y - mean(y)||`` (weighted as in the fit)."""
    y = np.asarray(y)
    wt = 1.0 if weights is None else np.asarray(weights)
    e = wt * (y - np.asarray(y_hat))
    yw = wt * y
    den = np.linalg.norm(yw - yw.mean())
    return float(np.linalg.norm(e) / den) if den > 0 else float("nan")


def whiteness(residual, lags: int | None = None) -> Whiteness:
    """Ljung-Box whiteness test of ``residual`` (real or complex), ``lags`` default ``min(20, n // 5)``."""
    r = np.asarray(residual)
    n = r.size
    m = int(lags) if lags is not None else max(1, min(20, n // 5))
    m = max(1, min(m, n - 1))
    r = r - r.mean()
    c0 = float(np.vdot(r, r).real)
    if c0 == 0 or n < 3:
        return Whiteness(m, 0.0, 1.0, True, 0.0)
    rho = np.array([np.vdot(r[:-k], r[k:]) / c0 for k in range(1, m + 1)])
    k = np.arange(1, m + 1)
    if np.iscomplexobj(r):
        Q = float(2 * n * (n + 2) * np.sum(np.abs(rho) ** 2 / (n - k)))
        dof = 2 * m
    else:
        Q = float(n * (n + 2) * np.sum(rho.real**2 / (n - k)))
        dof = m
    p = float(chi2.sf(Q, dof))
    return Whiteness(m, Q, p, p >= 0.01, float(np.max(np.abs(rho))))
