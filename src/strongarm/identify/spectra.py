"""Frequency responses from time series: Welch H1 with coherence, and the instrumented estimate.

The recording is cut into segments of ``nperseg`` samples (overlap ``noverlap``),
each detrended (mean removed), windowed and Fourier transformed — Welch's method,
as :func:`scipy.signal.csd` does it (a test checks the two agree).  Per bin:

* **H1** (open loop, input ``x`` measured without noise): ``H1 = S_xy / S_xx``,
  coherence ``gamma^2 = |S_xy|^2 / (S_xx S_yy)``;
* **instrumented** (closed loop; Ludvig & Perreault 2011): with an injected
  perturbation ``r`` uncorrelated with the person's own activity,
  ``H = S_ry / S_rx``.  When the person is in closed loop with the device the
  input ``x`` is correlated with the disturbance and H1 is biased; the
  instrumented estimate is not (a test shows both).  The coherence reported is
  ``gamma^2_rx gamma^2_ry``, the fraction of the output explained through the
  instrument.

The standard deviation of each bin is estimated from the segments themselves:
with the residual spectra ``N_k = Y_k - H X_k``,
``std^2 = [sum |N_k|^2 / (n - 1)] sum |X_k|^2 / |sum X_k^* X_k|^2`` (H1) and
``... sum |R_k|^2 / |sum R_k^* X_k|^2`` (instrumented).  Overlapping segments are
not independent; with the default 50 % Hann overlap this estimate is slightly
optimistic, so the fit rescales its covariance by the residual variance for
estimated responses (see :mod:`strongarm.identify.fit`).

The per-segment spectra are kept (:class:`SegmentSpectra`) for the bootstrap
over segments.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import get_window

from ..errors import InputError
from .data import FrequencyData, TimeData

__all__ = ["SegmentSpectra", "segment_spectra", "estimate_response", "frf_from_time", "default_nperseg"]


@dataclass(frozen=True)
class SegmentSpectra:
    """Windowed Fourier transforms of every segment at the kept bins.

    Attributes
    ----------
    w : numpy.ndarray
        Bin frequencies, rad/s.
    X, Y : numpy.ndarray
        Input and output spectra, shape ``(n_segments, n_bins)``.
    R : numpy.ndarray or None
        Instrument spectra, same shape, for the instrumented estimate.
    sign : float
        The response estimated is ``sign * Y / X`` (``-1`` for ``S_h = -f_eh / y_e``).
    """

    w: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    R: np.ndarray | None = None
    sign: float = 1.0

    @property
    def n_segments(self) -> int:
        return int(self.X.shape[0])

    def subset(self, mask) -> "SegmentSpectra":
        m = np.asarray(mask, bool)
        return SegmentSpectra(self.w[m], self.X[:, m], self.Y[:, m], None if self.R is None else self.R[:, m],
                              self.sign)

    def estimate(self, rows=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(H, coherence, std)`` from the segments ``rows`` (all by default; repeats allowed)."""
        X, Y, R = self.X, self.Y, self.R
        if rows is not None:
            X, Y = X[rows], Y[rows]
            R = None if R is None else R[rows]
        n = X.shape[0]
        Sxx = np.sum(np.abs(X) ** 2, axis=0)
        Syy = np.sum(np.abs(Y) ** 2, axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            if R is None:
                Sxy = np.sum(np.conj(X) * Y, axis=0)
                H = Sxy / Sxx
                coh = np.abs(Sxy) ** 2 / (Sxx * Syy)
                N = Y - H * X
                gain2 = Sxx / np.abs(Sxx) ** 2
            else:
                Srx = np.sum(np.conj(R) * X, axis=0)
                Sry = np.sum(np.conj(R) * Y, axis=0)
                Srr = np.sum(np.abs(R) ** 2, axis=0)
                H = Sry / Srx
                coh = (np.abs(Srx) ** 2 / (Srr * Sxx)) * (np.abs(Sry) ** 2 / (Srr * Syy))
                N = Y - H * X
                gain2 = Srr / np.abs(Srx) ** 2
            var_n = np.sum(np.abs(N) ** 2, axis=0) / max(n - 1, 1)
            std = np.sqrt(var_n * gain2)
        coh = np.nan_to_num(coh, nan=0.0, posinf=0.0)
        return self.sign * H, np.clip(coh, 0.0, 1.0), std


def _segments(x: np.ndarray, nperseg: int, step: int) -> np.ndarray:
    n = 1 + (x.size - nperseg) // step
    idx = np.arange(nperseg)[None, :] + step * np.arange(n)[:, None]
    return x[idx]


def segment_spectra(x, y, dt: float, nperseg: int, noverlap: int | None = None, window: str = "hann",
                    r=None, sign: float = 1.0) -> SegmentSpectra:
    """Per-segment spectra of input ``x``, output ``y`` (and instrument ``r``), all bins but DC.

    Parameters
    ----------
    x, y, r : array_like
        Samples at step ``dt`` (s).
    nperseg : int
        Samples per segment (frequency resolution ``2 pi / (nperseg dt)`` rad/s).
    noverlap : int, optional
        Samples shared by consecutive segments (default ``nperseg // 2``).
    window : str
        A :func:`scipy.signal.get_window` name (``"hann"``, ``"boxcar"`` for periodic excitation).
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if noverlap is None:
        noverlap = nperseg // 2
    if not (8 <= nperseg <= x.size):
        raise InputError(f"must be between 8 and the number of samples ({x.size}), got {nperseg}", "--segment")
    if not (0 <= noverlap < nperseg):
        raise InputError(f"must be in [0, segment), got {noverlap}", "--overlap")
    win = get_window(window, nperseg)
    step = nperseg - noverlap

    def spec(v):
        s = _segments(v, nperseg, step)
        s = s - s.mean(axis=1, keepdims=True)
        return np.fft.rfft(s * win, axis=1)[:, 1:]

    w = 2 * np.pi * np.fft.rfftfreq(nperseg, dt)[1:]
    R = None if r is None else spec(np.asarray(r, float))
    return SegmentSpectra(w=w, X=spec(x), Y=spec(y), R=R, sign=float(sign))


def estimate_response(seg: SegmentSpectra, source: str = "") -> FrequencyData:
    """The :class:`FrequencyData` of all segments, with coherence and std per bin."""
    H, coh, std = seg.estimate()
    ok = np.isfinite(H) & np.isfinite(std) & (std > 0)
    kind = "instrumented S_ry/S_rx" if seg.R is not None else "H1 = S_xy/S_xx"
    dw = float(seg.w[0])
    notes = (f"frequency response estimated from the time series by Welch's method ({kind}), "
             f"{seg.n_segments} segments, resolution {dw:.4g} rad/s; std per bin from the segment residuals; "
             f"dynamics below about {3 * dw:.3g} rad/s are seen only through the window's leakage (biased): "
             "use a longer --segment to resolve them",)
    seg_ok = seg.subset(ok)
    return FrequencyData(w=seg.w[ok], H=H[ok], coherence=coh[ok], std=std[ok], source=source,
                         n_avg=seg.n_segments, segments=seg_ok, notes=notes)


def default_nperseg(n: int) -> int:
    """The power of two giving about 16 half-overlapping segments of ``n`` samples (at least 64)."""
    return min(max(64, 2 ** int(np.floor(np.log2(max(n / 8.5, 64))))), n)


def frf_from_time(data: TimeData, input_col: str, output_col: str, instrument: str | None = None,
                  nperseg: int | None = None, noverlap: int | None = None, window: str = "hann",
                  sign: float = 1.0) -> FrequencyData:
    """Estimate ``sign * output / input`` from a recording (H1, or instrumented with ``instrument``).

    ``nperseg`` defaults to the power of two giving about 16 segments (at least 64 samples).
    """
    x = data.column(input_col, "input")
    y = data.column(output_col, "output")
    r = data.column(instrument, "instrument") if instrument is not None else None
    if np.ptp(x) == 0:
        raise InputError(f"{data.source}: the input column {input_col!r} is constant: nothing excites the system",
                         "DATA")
    if r is not None and np.ptp(r) == 0:
        raise InputError(f"{data.source}: the instrument column {instrument!r} is constant", "--instrument")
    if nperseg is None:
        nperseg = default_nperseg(data.n_samples)
    seg = segment_spectra(x, y, data.dt, nperseg, noverlap, window, r=r, sign=sign)
    if seg.n_segments < 2:
        raise InputError(f"{data.source}: one segment only; a shorter --segment is needed for coherence", "--segment")
    return estimate_response(seg, data.source)
