"""Time-domain comparison (MATLAB ``compare``): the fitted model driven by the recorded input.

The prediction is ``y_hat = IFFT(sign H(j w_k) U_k)`` on a grid zero-padded to at
least twice the record (so the circular convolution is the linear one for
impulse responses shorter than the record); means are removed from input and
output first (an offset is not part of a frequency-response model).  This works
for any model with a frequency response — delays inside loops (the
servo-reflex arm) and improper impedances included — at the price of edge
effects over the first impulse-response length, which the notes mention.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .data import TimeData
from .fit import FitResult
from .quality import nrmse, vaf_pct

__all__ = ["Comparison", "compare"]


@dataclass(frozen=True)
class Comparison:
    """Measured and predicted output.

    Attributes
    ----------
    t : numpy.ndarray
    y, y_hat : numpy.ndarray
        Measured and predicted output (means removed).
    vaf_pct, nrmse, fit_pct : float
        ``fit_pct = 100 (1 - nrmse)`` is ``compare``'s figure.
    output : str
    notes : list of str
    """

    t: np.ndarray
    y: np.ndarray
    y_hat: np.ndarray
    vaf_pct: float
    nrmse: float
    fit_pct: float
    output: str
    notes: list = field(default_factory=list)


def compare(result: FitResult, data: TimeData, input_col: str, output_col: str, sign: float = 1.0) -> Comparison:
    """Drive the fitted model with ``data[input_col]`` and compare with ``data[output_col]``."""
    u = data.column(input_col, "input")
    y = data.column(output_col, "output")
    u = u - u.mean()
    y = y - y.mean()
    n = u.size
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    U = np.fft.rfft(u, nfft)
    w = 2 * np.pi * np.fft.rfftfreq(nfft, data.dt)
    notes = []
    Hw = np.zeros(w.size, complex)
    with np.errstate(all="ignore"):
        Hw[1:] = result.response(w[1:])
        h0 = result.response(np.array([1e-12 * max(w[1], 1.0)]))[0]
    Hw[0] = h0 if np.isfinite(h0) else 0.0
    if not np.isfinite(h0):
        notes.append("the model has no finite DC gain: the prediction has no mean")
    bad = ~np.isfinite(Hw)
    if bad.any():
        Hw[bad] = 0.0
        notes.append(f"{int(bad.sum())} frequencies with a non-finite response were left out of the prediction")
    y_hat = np.fft.irfft(sign * Hw * U, nfft)[:n]
    notes.append("prediction by zero-padded FFT filtering of the recorded input (edge effects over the first "
                 "impulse-response length)")
    v = vaf_pct(y, y_hat)
    e = nrmse(y, y_hat)
    return Comparison(t=data.t, y=y, y_hat=y_hat, vaf_pct=v, nrmse=e, fit_pct=100.0 * (1.0 - e), output=output_col,
                      notes=notes)
