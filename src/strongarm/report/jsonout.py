"""Plain JSON forms of analysis results (``--json``).

Numbers that JSON cannot hold are mapped explicitly: an unbounded end of a
range is ``null``; an infinite frequency or ratio is ``null`` with a note
saying which.  Complex numbers are ``[re, im]``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..analysis.amplification import AFFINE_TOL
from .text import unique_notes

__all__ = ["analysis_to_json", "clean", "cplx"]


def cplx(z) -> list[float] | None:
    if z is None:
        return None
    z = complex(z)
    if not (math.isfinite(z.real) and math.isfinite(z.imag)):
        return None
    return [float(z.real), float(z.imag)]


def clean(x: Any) -> Any:
    """Recursively convert numpy scalars/arrays, tuples, and non-finite floats."""
    if isinstance(x, dict):
        return {str(k): clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return clean(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, complex):
        return cplx(x)
    return x


def _interval(iv) -> dict | None:
    if iv is None:
        return None
    return {
        "parameter": iv.parameter,
        "value": iv.value,
        "holds_at_value": iv.holds_at_value,
        "range": list(iv.range) if iv.range is not None else None,
        "crossing_frequency_rad_s": list(iv.crossing_frequency_rad_s),
        "end_kind": list(iv.end_kind),
        "closed": list(iv.closed),
        "method": iv.method,
        "tolerance": iv.tolerance,
    }


def _intervals(ivs) -> dict | None:
    """Every stable interval of the gain (:class:`strongarm.analysis.intervals.StableIntervals`)."""
    if ivs is None:
        return None
    return {
        "parameter": ivs.parameter,
        "value": ivs.value,
        "stable_at_value": ivs.stable_at_value,
        "search_range": list(ivs.search_range),
        "exact": ivs.exact,
        "method": ivs.method,
        "tolerance": ivs.tolerance,
        "windows": [
            {
                "range": [w.lo, w.hi],
                "end_kind": [w.lo_kind, w.hi_kind],
                "crossing_frequency_rad_s": [w.lo_frequency_rad_s, w.hi_frequency_rad_s],
                "closed": list(w.closed),
                "contains_value": w.contains_value,
            }
            for w in ivs.intervals
        ],
    }


def analysis_to_json(a) -> dict:
    """The ``strongarm analyze --json`` object (documented in docs/cli.md)."""
    st, sg = a.stability, a.small_gain
    sys = a.system
    delta = sys.force_characteristic
    if sg is None:
        from types import SimpleNamespace

        sg = SimpleNamespace(holds=None, inequality_holds=None, premise_holds=None, worst_ratio=None,
                             worst_frequency_rad_s=None, form=None)
    zero_delays = all(sys.delays.get(n, 0.0) == 0.0 for n in delta.delay_names_used())
    poly = delta.at_zero_delay() if zero_delays else None
    if poly is not None:
        poly = poly / np.max(np.abs(poly))
    sgr, exr = a.small_gain_range, a.exact_range
    out = {
        "config": a.source,
        "title": a.title,
        "variant": a.variant,
        "overrides": list(a.overrides),
        "stable": st.stable,
        "rightmost_root": cplx(st.rightmost_root),
        "poles": [cplx(p) for p in st.poles],
        "position_integrators": st.position_integrators,
        "hidden_modes": [cplx(h) for h in st.hidden],
        "characteristic_polynomial": poly,
        "small_gain": {
            "holds": sg.holds,
            "inequality_holds": sg.inequality_holds,
            "premise_holds": sg.premise_holds,
            "worst_ratio": sg.worst_ratio,
            "worst_frequency_rad_s": sg.worst_frequency_rad_s,
            "form": sg.form,
            "parameter": a.gain,
            "range": list(sgr.range) if (sgr is not None and sgr.range is not None) else None,
            "interval": _interval(sgr),
        },
        "exact": {
            "parameter": a.gain,
            "range": list(exr.range) if (exr is not None and exr.range is not None) else None,
            "crossing_frequency_rad_s": list(exr.crossing_frequency_rad_s) if exr is not None else [None, None],
            "interval": _interval(exr),
            "intervals": _intervals(getattr(a, "stable_intervals", None)),
        },
        "amplification": None
        if a.amplification is None
        else {
            "static": a.amplification.static,
            "excitation": a.amplification.excitation,
            "load_share": a.amplification.load_share,
            "human_force": a.amplification.human_force,
            "slope": None
            if getattr(a, "amplification_slope", None) is None
            else {
                "parameter": a.amplification_slope.parameter,
                "slope": a.amplification_slope.slope,
                "intercept": a.amplification_slope.intercept,
                "max_deviation": a.amplification_slope.max_deviation,
                "affine": bool(a.amplification_slope.max_deviation <= AFFINE_TOL),
                "local_slope": a.amplification_slope.local_slope,
                "values": [float(a.amplification_slope.values[0]), float(a.amplification_slope.values[-1])],
            },
        },
        "delay": a.delay,
        "sampled": None
        if a.sampled is None
        else {
            "Ts_s": a.sampled.Ts,
            "rate_hz": 1.0 / a.sampled.Ts,
            "method": a.sampled.method,
            "computation_delay": a.sampled.computation_delay,
            "stable": a.sampled.stable,
            "spectral_radius": a.sampled.spectral_radius,
            "rightmost_root": cplx(a.sampled.rightmost_root),
            "continuous_rightmost_root": cplx(a.sampled.continuous_rightmost_root),
            "gain_margin": a.sampled.gain_margin,
            "continuous_gain_margin": a.sampled.continuous_gain_margin,
            "gain_margin_lower": a.sampled.gain_margin_lower,
            "continuous_gain_margin_lower": a.sampled.continuous_gain_margin_lower,
            "stable_factors": [list(i) for i in a.sampled.stable_factors],
            "continuous_stable_factors": (None if a.sampled.continuous_stable_factors is None
                                          else [list(i) for i in a.sampled.continuous_stable_factors]),
            "spectral_radius_error": a.sampled.spectral_radius_error,
            "factor_search_max": a.sampled.factor_search_max,
            "continuous_factor_search_max": a.sampled.continuous_factor_search_max,
        },
        "variants": {
            k: {
                "stable": v["stable"],
                "rightmost_root": cplx(v["rightmost_root"]),
                "small_gain_holds": v["small_gain_holds"],
                "static_amplification": v["static_amplification"],
            }
            for k, v in a.variants.items()
        },
        "notes": unique_notes(a.notes, (a.gain,)),  # repeats left out, first order kept
    }
    ivs = getattr(a, "stable_intervals", None)
    if ivs is not None and any(w.lo_kind == "degree_drop" or w.hi_kind == "degree_drop" for w in ivs.intervals):
        out["notes"].append("exact.intervals: a crossing frequency is null at a degree_drop end (roots through infinity)")
    if sg.worst_frequency_rad_s is not None and math.isinf(sg.worst_frequency_rad_s):
        out["notes"].append("small_gain.worst_frequency_rad_s is null: the supremum is the limit w -> inf")
    return clean(out)
