"""Delay analyses against a parameter (Gadi et al. Figs 3 and 5)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ...delay import QPoly
from ...errors import ModelError, StrongarmError
from .single import single_delay
from .two import two_delay_map


@dataclass(frozen=True, eq=False)
class CriticalDelaySweep:
    """Critical delay against a parameter (Gadi et al. Fig. 3).

    Attributes
    ----------
    values : ndarray
    critical_delay_s, crossing_frequency_rad_s : ndarray
        ``nan`` where the system is stable for all delays or not stable at zero.
    stable_at_zero : ndarray of bool
    results : tuple of SingleDelayResult
    """

    values: np.ndarray
    critical_delay_s: np.ndarray
    crossing_frequency_rad_s: np.ndarray
    stable_at_zero: np.ndarray
    results: tuple


@dataclass(frozen=True, eq=False)
class TwoDelaySweep:
    """Two-delay crossing curves against a parameter (Gadi et al. Fig. 5).

    Attributes
    ----------
    values : ndarray
    maps : tuple of TwoDelayMap
        One map per value, same box and options.
    """

    values: np.ndarray
    maps: tuple


def _run_sweep(builder, values, progress, fn):
    if not callable(builder):
        raise ModelError("builder must be a callable value -> QPoly", "builder")
    vals = np.asarray(list(values), dtype=float)
    if vals.ndim != 1 or vals.size == 0:
        raise ModelError("values must be a non-empty 1-D sequence of numbers", "values")
    out = []
    for i, v in enumerate(vals):
        P = builder(float(v))
        try:
            out.append(fn(P))
        except StrongarmError as exc:
            raise type(exc)(f"at value {v:g}: {exc.message}", exc.field) from exc
        if progress is not None:
            progress(i + 1, vals.size)
    return vals, out


def critical_delay_sweep(
    builder: Callable[[float], QPoly],
    values,
    progress: Callable[[int, int], None] | None = None,
    **kw,
) -> CriticalDelaySweep:
    """Critical delay (all delays equal unless ``delay_map`` says otherwise) against a parameter.

    Parameters
    ----------
    builder : callable
        ``builder(value) -> QPoly``, e.g. ``lambda KA: gadi(KA=KA)``.
    values : sequence of float
    progress : callable, optional
        ``progress(done, total)`` after each value (the CLI attaches a bar).
    **kw
        Passed to :func:`single_delay` (``delay_map``, ``horizon_s``, ``verify``).
    """
    bad = set(kw) - {"delay_map", "horizon_s", "verify", "max_switches"}
    if bad:
        raise ModelError(f"unknown keyword(s) {sorted(bad)} for single_delay", "kw")
    vals, res = _run_sweep(builder, values, progress, lambda P: single_delay(P, **kw))
    nan = float("nan")
    return CriticalDelaySweep(
        values=vals,
        critical_delay_s=np.array([nan if r.critical_delay_s is None else r.critical_delay_s for r in res]),
        crossing_frequency_rad_s=np.array(
            [nan if r.crossing_frequency_rad_s is None else r.crossing_frequency_rad_s for r in res]
        ),
        stable_at_zero=np.array([r.stable_at_zero for r in res]),
        results=tuple(res),
    )


def two_delay_sweep(
    builder: Callable[[float], QPoly],
    values,
    progress: Callable[[int, int], None] | None = None,
    **kw,
) -> TwoDelaySweep:
    """Two-delay crossing curves for each parameter value (Gadi et al. Fig. 5).

    ``**kw`` is passed to :func:`two_delay_map` (``names``, ``d1_max``,
    ``d2_max``, ``points_per_curve``, ``region``, ``columns``).
    """
    bad = set(kw) - {"names", "d1_max", "d2_max", "points_per_curve", "region", "columns"}
    if bad:
        raise ModelError(f"unknown keyword(s) {sorted(bad)} for two_delay_map", "kw")
    vals, maps = _run_sweep(builder, values, progress, lambda P: two_delay_map(P, **kw))
    return TwoDelaySweep(values=vals, maps=tuple(maps))
