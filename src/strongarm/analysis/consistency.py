"""Cross-checks between the verdicts of one analysis (issue 12 item 1).

Each analysis reports several verdicts on the same system by different methods: the exact
roots (``stability``), the small-gain condition (sufficient only, Part I eqs 32-36), the
intervals of a parameter on which each holds, the equal-delay study.  They are related:

* small gain holds  =>  every root in the open left half-plane;
* the intervals agree with the verdicts at the configured value they were computed from;
* the small-gain interval of a parameter lies inside the exact stable interval containing the
  configured value (and the configured value is in it only when it is stable);
* the stable intervals of a parameter contain the configured value exactly when it is stable,
  and the one containing it is the single exact stable interval;
* with all delays equal, the configured delay lies in a stable interval of the equal-delay
  study exactly when the spectral method finds every root stable.

A violated relation is a defect of strongarm, not a property of the system: the verdicts
that contradict each other must not be output.  :func:`check_verdicts` raises
:class:`~strongarm.errors.InternalError` naming every contradiction found.
"""

from __future__ import annotations

import math

from ..errors import AnalysisError, InternalError

__all__ = ["contradictions", "check_verdicts", "interval_inside"]

#: Relative slack between interval ends computed to different tolerances (exact 1e-12, stepped 1e-7).
END_RTOL = 1e-6


def _le(a, b, rtol=END_RTOL) -> bool:
    """``a <= b`` with a relative slack; ``None`` means -inf for ``a`` or +inf for ``b``."""
    if a is None or b is None:
        return True
    return a <= b + rtol * max(1.0, abs(a), abs(b))


def interval_inside(inner: tuple, outer: tuple) -> bool:
    """Is ``(lo, hi)`` inside ``(LO, HI)`` (``None`` ends unbounded)?"""
    (lo, hi), (LO, HI) = inner, outer
    if LO is not None and lo is None:
        return False
    if HI is not None and hi is None:
        return False
    return _le(LO, lo) and _le(hi, HI)


def _marginal(z, tol=1e-6) -> bool:
    z = complex(z)
    return math.isfinite(z.real) and abs(z.real) <= tol * max(1.0, abs(z))


def contradictions(a) -> list[str]:
    """Every relation of the module docstring that the :class:`~strongarm.analysis.Analysis`
    ``a`` violates, one sentence each (empty when the verdicts agree)."""
    out = []
    st, sg = a.stability, a.small_gain
    if sg is not None and sg.holds and not st.stable:
        out.append(f"the small-gain condition holds (sup LHS/RHS {sg.worst_ratio:.6g}) but the exact analysis finds "
                   f"the unstable root {complex(st.rightmost_root):.6g}")
    sgr, exr = a.small_gain_range, a.exact_range
    if exr is not None and bool(exr.holds_at_value) != bool(st.stable) and not _marginal(st.rightmost_root):
        out.append(f"{a.gain}: the stable interval says the configured value is "
                   f"{'stable' if exr.holds_at_value else 'unstable'}, the roots say the opposite")
    if sgr is not None and sg is not None and bool(sgr.holds_at_value) != bool(sg.holds):
        out.append(f"{a.gain}: the small-gain interval and the small-gain condition disagree at the configured value")
    if sgr is not None and sgr.range is not None:
        if exr is None or exr.range is None:
            out.append(f"{a.gain}: the small-gain condition holds on {sgr.range} but the configured value is not stable")
        elif not interval_inside(sgr.range, exr.range):
            out.append(f"{a.gain}: the small-gain interval {sgr.range} is not inside the exact stable interval {exr.range}")
    ivs = getattr(a, "stable_intervals", None)
    if ivs is not None:
        holding = [iv for iv in ivs.intervals if iv.contains_value]
        if st.stable and len(holding) != 1 and not _marginal(st.rightmost_root):
            out.append(f"{a.gain}: the configured value is stable but {len(holding)} of the stable intervals contain it")
        if not st.stable and holding and not _marginal(st.rightmost_root):
            out.append(f"{a.gain}: the configured value is unstable but the stable interval "
                       f"({holding[0].lo}, {holding[0].hi}) contains it")
        if holding and exr is not None and exr.range is not None:
            h = holding[0]
            if not (interval_inside((h.lo, h.hi), exr.range) and interval_inside(exr.range, (h.lo, h.hi))):
                # the list stops at its search bound where the single interval may be unbounded
                if not (h.lo_kind == "search_bound" or h.hi_kind == "search_bound") or not interval_inside((h.lo, h.hi), exr.range):
                    out.append(f"{a.gain}: the stable interval containing the configured value ({h.lo}, {h.hi}) "
                               f"differs from the exact stable interval {exr.range}")
        if sgr is not None and sgr.range is not None and holding and not interval_inside(sgr.range, (holding[0].lo, holding[0].hi)):
            if holding[0].lo_kind != "search_bound" and holding[0].hi_kind != "search_bound":
                out.append(f"{a.gain}: the small-gain interval {sgr.range} is not inside the stable interval "
                           f"({holding[0].lo}, {holding[0].hi})")
    for name, v in (a.variants or {}).items():
        if v.get("small_gain_holds") and not v.get("stable"):
            out.append(f"variant {name}: the small-gain condition holds but the exact analysis finds an unstable root")
    d = a.delay
    if isinstance(d, dict) and d.get("complete") and not _marginal(st.rightmost_root):
        conf = list((d.get("configured_delays_s") or {}).values())
        horizon = d.get("horizon_s")
        if conf and max(conf) == min(conf) and (horizon is None or conf[0] < horizon):
            tau = conf[0]
            ivs_s = d.get("stable_intervals_s") or []
            near = any(abs(tau - x) <= 1e-6 * max(1e-3, tau) for iv in ivs_s for x in iv if x is not None)
            inside = any((iv[0] is None or iv[0] <= tau) and (iv[1] is None or tau < iv[1]) for iv in ivs_s)
            if not near and inside != st.stable:
                out.append(f"delays: the equal-delay study puts d = {tau:g} s {'inside' if inside else 'outside'} its "
                           f"stable intervals but the spectral roots say {'stable' if st.stable else 'unstable'}")
    return out


#: A parameter more than this many decades from 1 (in the config's SI units) is called extreme
#: when two verdicts contradict each other (the examples' parameters lie within 5).
EXTREME_DECADES = 6.0


def check_verdicts(a, cfg=None) -> None:
    """Raise if the verdicts of ``a`` contradict each other: none of them is reported.

    An :class:`~strongarm.errors.InternalError` (a defect of strongarm), unless ``cfg`` (the
    config ``a`` is for) has a parameter more than :data:`EXTREME_DECADES` decades from 1: then
    the likely cause is the numerics at that value, and the error is an
    :class:`~strongarm.errors.AnalysisError` naming it (the input's to change)."""
    bad = contradictions(a)
    if not bad:
        return
    text = "contradictory verdicts, none is reported: " + "; ".join(bad)
    if cfg is not None:
        from ..config import extreme_hint

        blame = extreme_hint(cfg.model, EXTREME_DECADES)
        if blame is not None:  # where the numerics may fail
            raise AnalysisError(f"{text}; {blame[1]}", blame[0])
    raise InternalError(text)
