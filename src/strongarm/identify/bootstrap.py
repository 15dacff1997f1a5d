"""Intervals by resampling segments: the bootstrap for correlated parameters.

The Jacobian intervals of :mod:`strongarm.identify.fit` rest on a linearisation
that fails where parameters trade against each other (a gain against a delay,
the reflex gain against its delay).  For a response estimated from a time
series the segments of the Welch estimate are (nearly) independent
replicates: draw ``n_segments`` of them with replacement, re-estimate the
response (H1 or instrumented, :meth:`~strongarm.identify.spectra.SegmentSpectra.estimate`),
refit from the original solution, and take the 2.5 and 97.5 percentiles of
each parameter (Efron's percentile interval).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import InputError
from .data import FrequencyData
from .fit import FitResult, Parameter, fit
from .fitcore import without_interval_notes

__all__ = ["BootstrapResult", "bootstrap", "apply_bootstrap"]


@dataclass(frozen=True)
class BootstrapResult:
    """Percentile intervals from ``replicates`` refits.

    Attributes
    ----------
    ci95 : dict of str -> (lo, hi)
    samples : dict of str -> numpy.ndarray
        The refitted values of each free parameter.
    replicates : int
        Refits that succeeded.
    segments : int
    """

    ci95: dict
    samples: dict
    replicates: int
    segments: int


def bootstrap(result: FitResult, n: int = 100, seed: int = 0) -> BootstrapResult:
    """Resample the segments behind ``result.data`` ``n`` times and refit (see the module docstring)."""
    data = result.data
    if data is None or data.segments is None:
        raise InputError("the bootstrap over segments needs a time series (the response was given directly)",
                         "--bootstrap")
    if not (isinstance(n, int) and n >= 20):
        raise InputError(f"must be an integer >= 20 for a 95 % interval, got {n!r}", "--bootstrap")
    seg = data.segments
    ns = seg.n_segments
    if ns < 4:
        raise InputError(f"{ns} segments are too few to resample; use a shorter --segment", "--bootstrap")
    rng = np.random.default_rng(seed)
    fixed = {k: v.value for k, v in result.parameters.items() if v.fixed}
    model = result.model_obj
    start = [result.p]
    draws = {k: [] for k in result.free}
    ok = 0
    for _ in range(n):
        rows = rng.integers(0, ns, ns)
        H, coh, std = seg.estimate(rows)
        good = np.isfinite(H) & np.isfinite(std) & (std > 0)
        if good.sum() < data.n_bins // 2:
            continue
        d = FrequencyData(w=data.w[good], H=H[good], coherence=coh[good], std=std[good], source=data.source,
                          n_avg=ns, segments=seg.subset(good))
        try:
            r = fit(model, d, fixed=fixed, n_starts=1, starts=start, residual=result.residual, profile="never")
        except InputError:
            continue
        ok += 1
        for k in result.free:
            draws[k].append(r.parameters[k].value)
    if ok < max(20, n // 2):
        raise InputError(f"only {ok} of {n} bootstrap refits succeeded", "--bootstrap")
    samples = {k: np.array(v) for k, v in draws.items()}
    ci = {k: (float(np.percentile(v, 2.5)), float(np.percentile(v, 97.5))) for k, v in samples.items()}
    return BootstrapResult(ci95=ci, samples=samples, replicates=ok, segments=ns)


def apply_bootstrap(result: FitResult, boot: BootstrapResult) -> FitResult:
    """``result`` with the bootstrap intervals in place of the Jacobian ones (and a note)."""
    params = {}
    for k, p in result.parameters.items():
        if k in boot.ci95:
            lo, hi = boot.ci95[k]
            params[k] = Parameter(p.name, p.value, (lo, hi), float(np.std(boot.samples[k], ddof=1)), p.unit,
                                  p.fixed, p.at_bound, "bootstrap")
        else:
            params[k] = p
    # the Jacobian / profile interval notes describe the intervals replaced here
    notes = without_interval_notes(result.notes)
    notes += [f"intervals: bootstrap over segments ({boot.replicates} refits of "
                                  f"{boot.segments} resampled segments, percentile method)"]
    return replace(result, parameters=params, notes=notes, profile=None)
