"""Order selection for black-box transfer functions: AIC, BIC and held-out validation.

Every order ``tf:NZ/NP`` with ``1 <= NP <= max_np`` and ``0 <= NZ <= NP`` is fitted
to the estimation bins; with ``m = 2 N`` real residuals and ``k`` parameters::

    AIC = m ln(RSS/m) + 2 k          BIC = m ln(RSS/m) + k ln m

and each fit is scored on held-out data (the odd bins when no separate
validation response is given — bins interleave, so this checks interpolation,
not a new experiment; give ``validation`` from another part of the recording
for a real holdout).  The order with the smallest BIC is chosen.  A fitted order
is flagged as **over-fit** when a smaller order has a smaller BIC and predicts
the held-out data as well (its holdout NRMSE within 2 %), or when one of its
pole-zero pairs nearly cancels (distance below 2 % of the pole's modulus).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from .data import FrequencyData
from .fit import FitResult, fit, weights_for
from .models import make_model
from .quality import nrmse

__all__ = ["OrderRow", "OrderSelection", "select_order", "overfit_reasons", "tf_roots"]


@dataclass(frozen=True)
class OrderRow:
    """One candidate order.

    Attributes
    ----------
    nz, np : int
    n_params : int
    rss : float
    aic, bic : float
    holdout_nrmse : float
    stable : bool
        Every fitted pole in the open left half-plane.
    """

    nz: int
    np: int
    n_params: int
    rss: float
    aic: float
    bic: float
    holdout_nrmse: float
    stable: bool


@dataclass
class OrderSelection:
    """The table of candidate orders and the choice.

    Attributes
    ----------
    rows : list of OrderRow
    chosen : tuple of int
        ``(nz, np)`` with the smallest BIC.
    criterion : str
    notes : list of str
    """

    rows: list
    chosen: tuple
    criterion: str = "bic"
    notes: list = field(default_factory=list)
    fits: dict = field(default_factory=dict)

    def row(self, nz: int, np_: int) -> OrderRow:
        for r in self.rows:
            if (r.nz, r.np) == (nz, np_):
                return r
        raise KeyError((nz, np_))


def tf_roots(result: FitResult) -> tuple[np.ndarray, np.ndarray]:
    """``(zeros, poles)`` of a fitted ``tf:`` model, in rad/s."""
    o = result.model_obj.options
    nb = o["nz"] + 1
    num = np.array([result.parameters[f"num[{i}]"].value for i in range(nb)])
    den = np.r_[1.0, [result.parameters[f"den[{i}]"].value for i in range(1, o["np"] + 1)]]
    z = np.roots(num) if num.size > 1 and np.any(num[:-1] != 0) else np.zeros(0, complex)
    return z, np.roots(den)


def _criteria(rss: float, m: int, k: int) -> tuple[float, float]:
    rss = max(rss, 1e-300)
    base = m * math.log(rss / m)
    return base + 2 * k, base + k * math.log(m)


def _holdout(result: FitResult, val: FrequencyData) -> float:
    wt, _, _ = weights_for(val)
    return nrmse(val.H, result.response(val.w), wt)


def select_order(data: FrequencyData, max_np: int, delay: bool = False, delay_max: float = 0.2,
                 validation: FrequencyData | None = None, max_nz: int | None = None, seed: int = 0) -> OrderSelection:
    """Fit every order up to ``max_np`` poles and choose by BIC (see the module docstring)."""
    if not (isinstance(max_np, int) and 1 <= max_np <= 12):
        raise InputError(f"must be an integer in 1..12, got {max_np!r}", "--select-order")
    if validation is None:
        idx = np.arange(data.n_bins)
        est, val = data.subset(idx % 2 == 0), data.subset(idx % 2 == 1)
        notes = ["holdout: the odd bins (interleaved with the estimation bins; checks interpolation only)"]
    else:
        est, val = data, validation
        notes = ["holdout: the validation response given"]
    rows, fits = [], {}
    m = 2 * est.n_bins
    for npl in range(1, max_np + 1):
        for nz in range(0, min(npl, npl if max_nz is None else max_nz) + 1):
            k = nz + 1 + npl + (1 if delay else 0)
            if k >= m:
                continue
            model = make_model(f"tf:{nz}/{npl}", est, delay=delay, delay_max=delay_max)
            r = fit(model, est, n_starts=2, seed=seed, profile="never")  # criteria only: no intervals needed
            z, p = tf_roots(r)
            aic, bic = _criteria(r.cost, m, k)
            rows.append(OrderRow(nz, npl, k, r.cost, aic, bic, _holdout(r, val), bool(np.all(p.real < 0))))
            fits[(nz, npl)] = r
    if not rows:
        raise InputError(f"{data.n_bins} bins are too few for any order up to {max_np}", "--select-order")
    best = min(rows, key=lambda r: r.bic)
    return OrderSelection(rows=rows, chosen=(best.nz, best.np), notes=notes, fits=fits)


def overfit_reasons(sel: OrderSelection, nz: int, np_: int, result: FitResult | None = None) -> list[str]:
    """Why ``tf:nz/np`` is over-fit (empty when it is not; see the module docstring)."""
    out = []
    try:
        me = sel.row(nz, np_)
    except KeyError:
        me = None
    if me is not None:
        for r in sel.rows:
            if r.n_params < me.n_params and r.bic < me.bic and r.holdout_nrmse <= me.holdout_nrmse * 1.02 + 1e-12:
                out.append(f"tf:{r.nz}/{r.np} has fewer parameters, a smaller BIC ({r.bic:.4g} < {me.bic:.4g}) and "
                           f"predicts the held-out data as well (NRMSE {r.holdout_nrmse:.3g} vs {me.holdout_nrmse:.3g})")
                break
    if result is not None:
        z, p = tf_roots(result)
        for pole in p:
            if z.size:
                dist = np.abs(z - pole).min()
                if dist < 0.02 * max(abs(pole), 1e-12):
                    out.append(f"a pole at {pole:.4g} rad/s and a zero {dist:.3g} away nearly cancel")
                    break
    return out
