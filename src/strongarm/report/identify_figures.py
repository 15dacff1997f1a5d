"""Figures of ``strongarm identify``: Bode overlay with coherence and band; time-domain comparison.

The Bode overlay shows the data (points), the fitted model (line) and its 95 %
band from the parameter covariance (:meth:`~strongarm.identify.fit.FitResult.band`),
with the coherence of each bin under it when known.  For time-series data a
last panel overlays the measured and predicted output (MATLAB ``compare``),
titled with its fit %.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .figures import new_figure, save

__all__ = ["draw_bode_fit", "draw_comparison", "save_identify_figure"]


def draw_bode_fit(ax_mag, ax_ph, result, ax_coh=None, n: int = 400) -> None:
    """Data, fit and band on magnitude and phase axes (and coherence on ``ax_coh``)."""
    d = result.data
    w = np.logspace(np.log10(d.w.min()), np.log10(d.w.max()), n)
    Hf = result.response(w)
    lo, hi, plo, phi = result.band(w)
    ph_fit = np.rad2deg(np.unwrap(np.angle(Hf)))
    ph_data = np.rad2deg(np.angle(d.H))
    # put the data's phase on the same branch as the fit
    ref = np.interp(d.w, w, ph_fit)
    ph_data = ph_data + 360.0 * np.round((ref - ph_data) / 360.0)
    ax_mag.loglog(d.w, np.abs(d.H), ".", ms=3, color="0.35", label="data")
    ax_mag.loglog(w, np.abs(Hf), "-", color="C0", label=f"fit {result.model}")
    ax_mag.fill_between(w, lo, hi, color="C0", alpha=0.25, lw=0, label="95 % band")
    ax_mag.set_ylabel("|H|")
    ax_mag.legend(fontsize=8)
    ax_mag.set_title(f"{result.model}: VAF {result.vaf_pct:.2f} %, NRMSE {result.nrmse:.3g}", fontsize=9)
    ax_ph.semilogx(d.w, ph_data, ".", ms=3, color="0.35")
    ax_ph.semilogx(w, ph_fit, "-", color="C0")
    ax_ph.fill_between(w, plo, phi, color="C0", alpha=0.25, lw=0)
    ax_ph.set_ylabel("phase (deg)")
    if ax_coh is not None:
        ax_coh.semilogx(d.w, d.coherence, ".", ms=3, color="C2")
        ax_coh.set_ylim(0, 1.05)
        ax_coh.set_ylabel("coherence")
        ax_coh.set_xlabel("w (rad/s)")
    else:
        ax_ph.set_xlabel("w (rad/s)")
    for ax in (ax_mag, ax_ph) + ((ax_coh,) if ax_coh is not None else ()):
        ax.grid(True, which="both", alpha=0.3)


def draw_comparison(ax, comparison) -> None:
    """Measured and predicted output against time."""
    ax.plot(comparison.t, comparison.y, color="0.35", lw=0.8, label="measured")
    ax.plot(comparison.t, comparison.y_hat, color="C1", lw=0.8, label="model")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(comparison.output)
    ax.set_title(f"time domain: fit {comparison.fit_pct:.1f} %, VAF {comparison.vaf_pct:.1f} %", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)


def save_identify_figure(result, comparison, path) -> Path:
    """Write the figure of one fit: magnitude, phase, coherence (when known), time-domain comparison
    (for time series)."""
    has_coh = result.data.coherence is not None
    rows = 2 + int(has_coh) + int(comparison is not None)
    fig, axes = new_figure(1, width=6.4, height=2.3, nrows=rows)
    draw_bode_fit(axes[0], axes[1], result, axes[2] if has_coh else None)
    if comparison is not None:
        draw_comparison(axes[-1], comparison)
    save(fig, Path(path))
    return Path(path)
