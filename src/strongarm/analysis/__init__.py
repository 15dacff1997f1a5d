"""Analyses of a coupled system.  Each takes a system (or a config and a
parameter path) and returns plain result objects; nothing here prints.

:func:`analyze` runs the standard set (exact stability, small-gain condition,
amplification, and the intervals of one parameter) for the CLI's
``strongarm analyze``, and checks its verdicts against each other
(:mod:`strongarm.analysis.consistency`): a contradiction raises
:class:`~strongarm.errors.InternalError` instead of being reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ..errors import StrongarmError

from .amplification import AmplificationResult
from .consistency import check_verdicts
from .exact import IntervalResult, StabilityResult
from .small_gain import SmallGainResult

__all__ = ["Analysis", "analyze"]


@dataclass(frozen=True)
class Analysis:
    """Everything ``strongarm analyze`` reports for one config.

    Attributes
    ----------
    source, title, variant : str
    system : CoupledSystem
    stability : StabilityResult
    small_gain : SmallGainResult
    amplification : AmplificationResult or None
    gain : str or None
        The parameter whose intervals were computed.
    small_gain_range, exact_range : IntervalResult or None
    delay : Any
        The delay analysis (for systems with delays), or None.
    variants : dict
        Short results of the config's variants.
    notes : list of str
    overrides : list of str
        The ``--set`` overrides applied to the config file.
    amplification_slope : SlopeResult or None
        Static amplification against ``gain`` over its stable interval (Part II
        Fig. 12), when the system is stable and the static amplification is not 0.
    stable_intervals : StableIntervals or None
        Every stable interval of ``gain`` (on both sides of its value, also when the
        configured value is unstable), each end with its kind and crossing frequency.
    """

    source: str
    title: str
    variant: str | None
    system: Any
    stability: StabilityResult
    small_gain: SmallGainResult | None
    amplification: AmplificationResult | None
    gain: str | None
    small_gain_range: IntervalResult | None
    exact_range: IntervalResult | None
    delay: Any = None
    sampled: Any = None
    variants: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    overrides: list = field(default_factory=list)
    amplification_slope: Any = None
    stable_intervals: Any = None


def analyze(cfg, gain: str | None = None, include_variants: bool = True, rate_hz: float | None = None) -> Analysis:
    """Analyse a loaded config (``strongarm analyze``).

    Parameters
    ----------
    cfg : LoadedConfig
    gain : str, optional
        Config path of the parameter whose small-gain and exact stability
        intervals are computed; defaults to ``[analysis] gain``.
    include_variants : bool
        Also analyse each ``[variants.NAME]`` (summary only).
    rate_hz : float, optional
        Controller rate for the sampled-loop analysis (default: ``1/[simulation] Ts`` when set).
    """
    from ..config import build_system, param_domain
    from .amplification import amplification
    from .exact import stability, stable_interval
    from .intervals import stable_intervals
    from .small_gain import small_gain, small_gain_interval

    from ..system import QuasiPolynomialSystem
    from .delay_study import delay_study

    system = build_system(cfg)
    blockless = isinstance(system, QuasiPolynomialSystem)
    st = stability(system)
    notes = list(system.all_notes())
    sg = None
    if blockless:
        notes.append("a [quasipolynomial] system has no blocks: the small-gain condition and amplification do not apply")
    else:
        sg = small_gain(system)
    for n in st.notes + (sg.notes if sg else []):
        if n not in notes:
            notes.append(n)
    amp = None
    if not blockless:
        try:
            amp = amplification(system)
            notes += [n for n in amp.notes if n not in notes]
        except StrongarmError as e:  # MIMO: no scalar ratio
            notes.append(f"amplification not computed: {e}")
        if amp is not None and not st.stable:
            notes.append("the system is unstable: its amplification figures are formal (no steady state exists)")
    delay = None
    if system.force_characteristic.delay_names_used():
        ds = delay_study(system)
        delay = ds.to_json()
    sampled = None
    Ts = (1.0 / rate_hz) if rate_hz else cfg.model.simulation.Ts
    if Ts is not None and not blockless:
        from .sampled import sampled_stability

        sm = cfg.model.simulation
        try:
            sampled = sampled_stability(system, Ts, sm.discretization, sm.prewarp_rad_s, sm.computation_delay)
            notes += [n for n in sampled.notes if n not in notes]
        except StrongarmError as e:
            if rate_hz:
                raise  # asked for (--rate): refused as `simulate --Ts` refuses it, not a note
            notes.append(f"sampled-loop analysis not done: {e}")
    gain = gain or cfg.model.analysis.gain
    sgr = exr = slope = ivs = None
    if gain:
        param_domain(cfg, gain)  # unknown key or not a scalar model parameter -> ConfigError naming it
        if not blockless:
            sgr = small_gain_interval(cfg, gain)
        exr = stable_interval(cfg, gain)
        ivs = stable_intervals(cfg, gain)
        for n in (sgr.notes if sgr else []) + exr.notes + ivs.notes:
            tagged = f"{gain}: {n}"
            if tagged not in notes:
                notes.append(tagged)
        if amp is not None and st.stable and exr.range is not None and amp.static != 0 and math.isfinite(amp.static):
            from .amplification import slope_over_stable_range

            slope = slope_over_stable_range(cfg, gain, exr)
    variants = {}
    if include_variants and cfg.variant is None:
        for name in cfg.variants():
            vc = cfg.with_variant(name)
            vs = build_system(vc)
            vst = stability(vs)
            vsg = small_gain(vs) if not blockless else None
            vamp = None  # an unstable variant has no steady state to amplify
            if vst.stable and not blockless:
                try:
                    vamp = amplification(vs).static
                except StrongarmError:  # MIMO: no scalar ratio
                    vamp = None
            variants[name] = dict(
                stable=vst.stable,
                rightmost_root=vst.rightmost_root,
                small_gain_holds=vsg.holds if vsg else None,
                static_amplification=vamp,
            )
    out = Analysis(
        source=cfg.source,
        title=cfg.model.title,
        variant=cfg.variant,
        system=system,
        stability=st,
        small_gain=sg,
        amplification=amp,
        gain=gain,
        small_gain_range=sgr,
        exact_range=exr,
        delay=delay,
        sampled=sampled,
        variants=variants,
        notes=notes,
        overrides=[s if isinstance(s, str) else f"{s[0]}={s[1]}" for s in cfg.sets],
        amplification_slope=slope,
        stable_intervals=ivs,
    )
    check_verdicts(out, cfg)  # contradictory verdicts: none is output (a defect, or an extreme parameter)
    return out
