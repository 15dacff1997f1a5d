"""The verdicts of :func:`strongarm.analysis.analyze`, one analysis at a time (the designer's fast path).

:func:`stages` runs the analyses ``analyze(cfg, include_variants=False, rate_hz=...)`` runs
(the roots of the characteristic function, :func:`~strongarm.analysis.exact.stability`; the
small-gain condition of Part I eqs 32-36, :func:`~strongarm.analysis.small_gain.small_gain`; the
amplification of Part II eqs 14-15, :func:`~strongarm.analysis.amplification.amplification`; the
delay study of Gadi et al.,
:func:`~strongarm.analysis.delay_study.delay_study`; the sampled loop,
:func:`~strongarm.analysis.sampled.sampled_stability`) with the same arguments, and yields the
:class:`~strongarm.analysis.Analysis` known so far after each, so a caller can show each verdict as
soon as it exists.  Nothing is re-derived: the functions, their arguments and the order of the notes
are :func:`~strongarm.analysis.analyze`'s.

Left out, and said so by ``gain = None`` in the result: the intervals of a parameter (the
config's ``[analysis] gain``: its exact and small-gain intervals, every stable interval, and the
amplification slope over it).  They take most of ``analyze``'s time and do not change a verdict;
the designer computes them on release (``analyze`` in full, in the background).  The final result
equals ``analyze`` of the same config without an ``[analysis] gain`` (tested), and is checked by
:func:`~strongarm.analysis.consistency.check_verdicts` like it.
"""

from __future__ import annotations

from dataclasses import replace

from ..errors import StrongarmError
from . import Analysis

__all__ = ["STAGES", "stages", "quick_analyze", "delay_part"]

#: The stages :func:`stages` yields, in order (``sampled`` only when a rate is given or configured
#: and the system has blocks; ``delay`` only when the system has delays).
STAGES = ("stability", "small_gain", "delay", "sampled", "final")


def delay_part(system, unequal: bool = True) -> dict | None:
    """The delay study of ``system`` as ``analyze`` reports it (``DelayStudy.to_json()``), or None
    without delays.  ``unequal=False``: without the stable square of independent delays
    (``unequal_delays`` None, ``unequal_delays_note`` says so; see
    :func:`~strongarm.analysis.delay_study.delay_study`)."""
    from .delay_study import delay_study

    if not system.force_characteristic.delay_names_used():
        return None
    return delay_study(system, unequal=unequal).to_json()


def stages(cfg, rate_hz: float | None = None, delay=None, unequal: bool = True):
    """Yield ``(stage, Analysis)`` after each analysis (see :data:`STAGES`).

    ``delay``: a callable returning :func:`delay_part` of this config's system computed elsewhere
    (another process may run it meanwhile); by default it is computed here, with the stable square
    of independent delays unless ``unequal`` is False (then the result equals ``analyze``'s but for
    ``delay.unequal_delays``, None, and its note).

    The ``Analysis`` of a stage holds the results done so far (the others ``None``) and no notes;
    the one of ``"final"`` has them all, with the notes in ``analyze``'s order, and its verdicts
    have been cross-checked (:func:`~strongarm.analysis.consistency.check_verdicts` raises
    :class:`~strongarm.errors.InternalError` on a contradiction, as ``analyze`` does).
    ``rate_hz``: controller rate (Hz) of the sampled-loop analysis, as ``analyze``'s.
    """
    from ..config import build_system
    from ..system import QuasiPolynomialSystem
    from .amplification import amplification
    from .consistency import check_verdicts
    from .exact import stability
    from .small_gain import small_gain

    system = build_system(cfg)
    blockless = isinstance(system, QuasiPolynomialSystem)
    st = stability(system)
    amp = amp_error = None
    if not blockless:
        try:
            amp = amplification(system)
        except StrongarmError as e:  # MIMO: no scalar ratio
            amp_error = e
    a = Analysis(source=cfg.source, title=cfg.model.title, variant=cfg.variant, system=system, stability=st,
                 small_gain=None, amplification=amp, gain=None, small_gain_range=None, exact_range=None,
                 overrides=[s if isinstance(s, str) else f"{s[0]}={s[1]}" for s in cfg.sets])
    yield "stability", a
    sg = None
    if not blockless:
        sg = small_gain(system)
        a = replace(a, small_gain=sg)
        yield "small_gain", a
    d = delay_part(system, unequal) if delay is None else delay()
    if d is not None:
        a = replace(a, delay=d)
        yield "delay", a
    sampled = sampled_error = None
    Ts = (1.0 / rate_hz) if rate_hz else cfg.model.simulation.Ts
    if Ts is not None and not blockless:
        from .sampled import sampled_stability

        sm = cfg.model.simulation
        try:
            sampled = sampled_stability(system, Ts, sm.discretization, sm.prewarp_rad_s, sm.computation_delay)
        except StrongarmError as e:
            if rate_hz:
                raise  # asked for: refused, as analyze refuses it
            sampled_error = e
        a = replace(a, sampled=sampled)
        yield "sampled", a
    # the notes, in analyze's order
    notes = list(system.all_notes())
    if blockless:
        notes.append("a [quasipolynomial] system has no blocks: the small-gain condition and amplification do not apply")
    for n in st.notes + (sg.notes if sg else []):
        if n not in notes:
            notes.append(n)
    if amp_error is not None:
        notes.append(f"amplification not computed: {amp_error}")
    if amp is not None:
        notes += [n for n in amp.notes if n not in notes]
        if not st.stable:
            notes.append("the system is unstable: its amplification figures are formal (no steady state exists)")
    if sampled is not None:
        notes += [n for n in sampled.notes if n not in notes]
    if sampled_error is not None:
        notes.append(f"sampled-loop analysis not done: {sampled_error}")
    a = replace(a, notes=notes)
    check_verdicts(a, cfg)
    yield "final", a


def quick_analyze(cfg, rate_hz: float | None = None) -> Analysis:
    """The final :class:`~strongarm.analysis.Analysis` of :func:`stages` (no parameter intervals)."""
    for _, a in stages(cfg, rate_hz):
        pass
    return a
