"""The reflex-delay study of a config: what ``strongarm delays`` and ``analyze`` report.

Built on :mod:`strongarm.analysis.delays` (exact crossing frequencies and
switches, two-delay crossing curves, spectral rightmost roots).  The
characteristic quasi-polynomial is the system's (``Delta`` of the coupled
system, or the one a ``[quasipolynomial]`` config gives).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import AnalysisError, ConfigError, ModelError, NotSupportedError
from . import delays as D

__all__ = ["DelayStudy", "delay_study", "parse_sweep", "sweep_critical", "sweep_maps", "delay_map"]


#: Largest equal-delay critical delay (s) up to which the ``delays`` report also maps unequal delays.
MAP_FOR_UNEQUAL_UP_TO_S = 10.0
#: ... and the largest number of periods of the fastest crossing frequency the box may span (the
#: number of crossing-curve branches grows like its square).
MAP_PERIODS_MAX = 20.0


@dataclass(frozen=True)
class DelayStudy:
    """Delay margins of one system.

    Attributes
    ----------
    names : tuple of str
        The delays of the characteristic function.
    single : SingleDelayResult
        All delays equal (``d1 = d2 = d``): the critical delay, every switch and
        every stable interval of ``d`` up to the horizon.
    rightmost : RightmostRoots
        At the configured delay values.
    configured : dict
        The configured delay values (s).
    unequal : StableSquare or None
        For two delays: the largest square ``[0, d]^2`` of stable independent
        delays, from a two-delay map over ``[0, critical delay]^2`` (None when not
        computed, see ``unequal_note``).
    unequal_note : str
        Why ``unequal`` is None, or what it assumes.
    """

    names: tuple
    single: object
    rightmost: object
    configured: dict
    unequal: object = None
    unequal_note: str = ""

    def _configured_interval(self):
        """The equal-delay stable interval holding the configured delays, if they are equal."""
        vals = {self.configured[n] for n in self.names}
        if len(vals) != 1:
            return None
        d = vals.pop()
        for lo, hi in self.single.stable_intervals:
            if lo <= d and (hi is None or d < hi):
                return [lo, hi]
        return None

    def to_json(self) -> dict:
        s, r = self.single, self.rightmost
        roots = list(r.roots)
        eq = " = ".join(self.names)
        unstable = [[lo, hi, n] for lo, hi, n in (s.unstable_counts or ()) if n > 0]
        windows = len(s.stable_intervals) > 1
        notes = list(s.notes) + [n for n in r.notes if n not in s.notes]
        if len(self.names) > 1:
            notes.insert(0, f"the critical delay and the stable intervals are for equal delays ({eq} = d); "
                            "independent delays can lose stability earlier: see `delays --map`")
        if windows:
            notes.insert(1 if len(self.names) > 1 else 0,
                         f"stability returns: {len(s.stable_intervals)} separate stable intervals of d; "
                         "a delay beyond the critical delay can be stable again")
        u = self.unequal
        unequal = None
        if u is not None:
            dc = s.critical_delay_s
            unequal = {
                "stable_square_s": u.d_s,
                "nearest_crossing_s": None if u.point_s is None else dict(zip(self.names, u.point_s)),
                "frequency_rad_s": u.frequency_rad_s,
                "equal_over_unequal": (dc / u.d_s) if (dc and u.d_s) else None,
                "box_s": list(u.box_s),
                "notes": list(u.notes),
            }
        return {
            "delays": list(self.names),
            "configured_delays_s": dict(self.configured),
            "stable_at_zero_delay": bool(s.stable_at_zero),
            "critical_delay_s": s.critical_delay_s,
            "critical_delay_is_for": f"equal delays ({eq} = d)" if len(self.names) > 1 else f"the delay {eq}",
            "crossing_frequency_rad_s": s.crossing_frequency_rad_s,
            "crossing_frequencies_rad_s": list(s.crossing_frequencies_rad_s),
            "switches": [
                {"delay_s": w.delay_s, "frequency_rad_s": w.frequency_rad_s, "direction": w.direction, "roots": w.count}
                for w in s.switches
            ],
            "stable_intervals_s": [list(iv) for iv in s.stable_intervals],
            "unstable_intervals_s": unstable,
            "stability_returns": bool(windows),
            "configured_in_stable_interval_s": self._configured_interval(),
            "stable_for_all_delays": bool(s.stable_for_all_delays),
            "horizon_s": s.horizon_s,
            "complete": bool(s.complete),
            "unequal_delays": unequal,
            "unequal_delays_note": self.unequal_note,
            "independent_delays": ("strongarm delays CONFIG --map --png MAP.png (crossing curves and the stable set "
                                   "in the plane of the two delays)") if len(self.names) == 2 else None,
            "stable_at_configured_delays": bool(r.stable),
            "rightmost_root": [roots[0].real, roots[0].imag] if roots else None,
            "rightmost_roots": [[z.real, z.imag] for z in roots],
            "notes": notes,
        }


def _q(system):
    q = system.force_characteristic
    names = q.delay_names_used()
    if not names:
        raise AnalysisError("the system has no delays: its characteristic function is a polynomial", "delays")
    return q, names


def _unequal(q, names, single):
    """The largest stable square of independent delays, where a map over ``[0, d_c]^2`` is cheap."""
    if len(names) != 2:
        return None, ""
    if not single.stable_at_zero:
        return None, "not stable without delay: no stable square of independent delays"
    dc = single.critical_delay_s
    if dc is None:
        return None, ("stable for every equal delay; independent delays were not examined here "
                      "(they may still destabilise): see `delays --map`")
    if dc > MAP_FOR_UNEQUAL_UP_TO_S:
        return None, (f"critical delay {dc:.6g} s beyond {MAP_FOR_UNEQUAL_UP_TO_S:g} s: independent delays not mapped "
                      "here; see `delays --map`")
    periods = max(single.crossing_frequencies_rad_s) * dc / (2 * math.pi)
    if periods > MAP_PERIODS_MAX:
        return None, (f"the box [0, d_c]^2 spans {periods:.3g} periods of the fastest crossing: too many crossing "
                      "curves to trace here; see `delays --map` with a smaller box")
    box = dc * (1 + 1e-6)
    try:
        m = D.two_delay_map(q, names=tuple(names), d1_max=box, d2_max=box, points_per_curve=500, region=False)
        sq = D.stable_square(m)
    except (NotSupportedError, ModelError, AnalysisError) as e:
        return None, f"independent delays not mapped here ({e.message}); see `delays --map`"
    return sq, ("from the crossing curves over [0, d_c]^2 (d_c the equal-delay critical delay), the nearest "
                "crossing refined on its curve")


#: ``unequal_note`` when :func:`delay_study` was asked not to map independent delays.
UNEQUAL_SKIPPED = ("independent delays not mapped in this quick pass (the designer's slider path); the full "
                   "analysis (`analyze`, the designer's on release) maps them")


def delay_study(system, horizon_s: float | None = None, unequal: bool = True) -> DelayStudy:
    """All-equal delay margin, switches, stable intervals, rightmost roots at the configured delays,
    and (two delays, unless ``unequal`` is False) the largest stable square of independent delays
    (Gadi et al. Fig. 4: its crossing curves over ``[0, d_c]^2``; two thirds of the study's time).
    ``unequal=False`` leaves it None and says so in ``unequal_note``."""
    q, names = _q(system)
    single = D.single_delay(q, horizon_s=horizon_s)
    conf = {n: float(system.delays.get(n, 0.0)) for n in q.names}
    rm = D.rightmost_roots(q, conf)
    if unequal or len(names) != 2:
        sq, note = _unequal(q, names, single)
    else:
        sq, note = None, UNEQUAL_SKIPPED
    return DelayStudy(tuple(names), single, rm, conf, sq, note)


def delay_map(system, d1_max: float | None = None, d2_max: float | None = None, points: int = 500,
              max_points: int = D.MAX_MAP_POINTS):
    """Two-delay crossing curves (Gadi et al. Fig. 4) over ``[0, d1_max] x [0, d2_max]`` (s; by
    default 6 and 3 times the equal-delay critical delay).  ``max_points``: the most points the
    map may trace (:func:`~strongarm.analysis.delays.two_delay_map`)."""
    q, names = _q(system)
    if len(names) != 2:
        raise AnalysisError(f"a two-delay map needs exactly two delays, the system has {list(names)}", "delays")
    if d1_max is None or d2_max is None:
        s = D.single_delay(q)
        base = s.critical_delay_s or 1.0
        d1_max = d1_max or 6.0 * base
        d2_max = d2_max or 3.0 * base
    return D.two_delay_map(q, names=tuple(names), d1_max=d1_max, d2_max=d2_max, points_per_curve=points,
                           max_points=max_points)


#: The most values one ``--sweep`` may take (each is a whole delay study, milliseconds to seconds).
MAX_SWEEP_POINTS = 100_000


def parse_sweep(text: str) -> tuple[str, np.ndarray]:
    """``"controller.KA=50:200:151"`` -> ``("controller.KA", linspace(50, 200, 151))`` (N at most
    :data:`MAX_SWEEP_POINTS`)."""
    if "=" not in text:
        raise ConfigError(f"expected KEY=LO:HI:N, got {text!r}", "--sweep")
    key, _, rng = text.partition("=")
    parts = rng.split(":")
    if len(parts) != 3:
        raise ConfigError(f"expected LO:HI:N after '=', got {rng!r}", "--sweep")
    try:
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise ConfigError(f"LO:HI:N must be numbers (N an integer), got {rng!r}", "--sweep") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or n < 2 or not lo < hi:
        raise ConfigError("needs finite LO < HI and N >= 2", "--sweep")
    if n > MAX_SWEEP_POINTS:
        raise ConfigError(f"N = {n} values is more than the {MAX_SWEEP_POINTS} one sweep may take", "--sweep")
    return key.strip(), np.linspace(lo, hi, n)


def _builder(cfg, path, values=()):
    from ..config import build_system, domain_text, param_domain

    lo, hi, lo_open = param_domain(cfg, path)  # unknown key, non-scalar or not a parameter -> ConfigError
    v = np.asarray(values, float)
    if v.size and (np.any(v < lo) or np.any(v > hi) or (lo_open and np.any(v == lo))):
        raise ConfigError(f"the sweep [{v.min():g}, {v.max():g}] leaves the parameter's domain "
                          f"{domain_text(lo, hi, lo_open)}", path)
    leaf = path.split(".")[-1]
    if leaf in build_system(cfg).force_characteristic.names:
        raise ConfigError(
            f"{leaf} is a delay: these sweeps vary the delays themselves (the critical delay scales all of "
            "them, a map spans two); sweep another parameter, or use --map for the delays", path)

    return _ConfigBuilder(cfg, path)


@dataclass(frozen=True)
class _ConfigBuilder:
    """``value -> QPoly`` of ``cfg`` with ``path`` set to the value (picklable, so a sweep can run on
    any executor)."""

    cfg: object
    path: str

    def __call__(self, v):
        from ..config import build_system

        return build_system(self.cfg.with_value(self.path, float(v))).force_characteristic


def sweep_critical(cfg, path: str, values, progress=None, executor=None):
    """Critical delay (all equal) against a parameter (Gadi et al. Fig. 3); ``executor``: where the
    values run (:mod:`strongarm.executors`, default this process)."""
    return D.critical_delay_sweep(_builder(cfg, path, values), values, progress=progress, executor=executor)


def sweep_maps(cfg, path: str, values, d1_max: float, d2_max: float, points: int = 500, progress=None,
               executor=None):
    """Two-delay curves for each parameter value (Gadi et al. Fig. 5); ``executor`` as in
    :func:`sweep_critical`."""
    from ..config import build_system

    q, names = _q(build_system(cfg))
    return D.two_delay_sweep(
        _builder(cfg, path, values), values, progress=progress, executor=executor, names=tuple(names),
        d1_max=d1_max, d2_max=d2_max, points_per_curve=points,
    )
