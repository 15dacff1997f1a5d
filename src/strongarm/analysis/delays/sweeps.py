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


def _sweep_task(shared, v):
    """One sweep value (runs wherever the executor puts it): ``fn(builder(v), **kw)``."""
    builder, name, kw = shared
    fn = {"single": single_delay, "two": two_delay_map}[name]
    P = builder(float(v))
    try:
        return fn(P, **kw)
    except StrongarmError as exc:
        raise type(exc)(f"at value {v:g}: {exc.message}", exc.field) from exc


def _run_sweep(builder, values, progress, name, kw, executor=None):
    """Each value a task (``executor``: :mod:`strongarm.executors`, default this process; the
    builder must then be picklable, e.g. a module-level function or a class instance)."""
    if not callable(builder):
        raise ModelError("builder must be a callable value -> QPoly", "builder")
    vals = np.asarray(list(values), dtype=float)
    if vals.ndim != 1 or vals.size == 0:
        raise ModelError("values must be a non-empty 1-D sequence of numbers", "values")
    tasks = [(float(v),) for v in vals]
    if executor is None:
        from ...executors import SerialExecutor

        executor = SerialExecutor()
    out = list(executor.imap(_sweep_task, tasks, done=progress, shared=(builder, name, kw)))
    return vals, out


def critical_delay_sweep(
    builder: Callable[[float], QPoly],
    values,
    progress: Callable[[int, int], None] | None = None,
    executor=None,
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
    executor : strongarm.executors.Executor, optional
        Where the values run (default: this process); results are the same on every executor.
    **kw
        Passed to :func:`single_delay` (``delay_map``, ``horizon_s``, ``verify``).
    """
    bad = set(kw) - {"delay_map", "horizon_s", "verify", "max_switches"}
    if bad:
        raise ModelError(f"unknown keyword(s) {sorted(bad)} for single_delay", "kw")
    vals, res = _run_sweep(builder, values, progress, "single", kw, executor)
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
    executor=None,
    **kw,
) -> TwoDelaySweep:
    """Two-delay crossing curves for each parameter value (Gadi et al. Fig. 5).

    ``**kw`` is passed to :func:`two_delay_map` (``names``, ``d1_max``,
    ``d2_max``, ``points_per_curve``, ``region``, ``columns``); ``executor`` as in
    :func:`critical_delay_sweep`.
    """
    bad = set(kw) - {"names", "d1_max", "d2_max", "points_per_curve", "region", "columns"}
    if bad:
        raise ModelError(f"unknown keyword(s) {sorted(bad)} for two_delay_map", "kw")
    vals, maps = _run_sweep(builder, values, progress, "two", kw, executor)
    return TwoDelaySweep(values=vals, maps=tuple(maps))
