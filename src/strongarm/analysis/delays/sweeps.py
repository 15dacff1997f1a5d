"""Delay analyses against a parameter (Gadi et al. Figs 3 and 5)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ...delay import QPoly
from ...errors import ModelError, StrongarmError
from .._spectral import StabilityGrid, stability_grid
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


#: Tasks per worker a sweep is cut into on a parallel executor (see :func:`_chunk_size`).
SWEEP_TASKS_PER_WORKER = 8


def _sweep_task(shared, vs):
    """A chunk of sweep values (runs wherever the executor puts it): ``fn(builder(v), **kw)`` for each."""
    builder, name, kw = shared
    fn = {"single": single_delay, "two": two_delay_map}[name]
    out = []
    for v in vs:
        P = builder(float(v))
        try:
            out.append(fn(P, **kw))
        except StrongarmError as exc:
            raise type(exc)(f"at value {v:g}: {exc.message}", exc.field) from exc
    return out


def _chunk_size(n: int, workers: int) -> int:
    """Values per task: one in this process (the progress bar then moves per value); on ``workers``
    processes about :data:`SWEEP_TASKS_PER_WORKER` tasks each, so the per-task cost (sending the
    task, returning its results: about 1 ms on the local pool, more on Dask) is paid a few dozen
    times instead of once per value, while the last task to finish -- the idle time of the other
    workers -- is still only an eighth of a worker's share."""
    if workers <= 1:
        return 1
    return max(1, -(-n // (SWEEP_TASKS_PER_WORKER * workers)))


def _run_sweep(builder, values, progress, name, kw, executor=None):
    """The values in chunks of :func:`_chunk_size` (``executor``: :mod:`strongarm.executors`,
    default this process; the builder must then be picklable, e.g. a module-level function or a
    class instance).  Results in the order of the values; ``progress(done, total)`` counts values
    as their chunk's results arrive in order."""
    if not callable(builder):
        raise ModelError("builder must be a callable value -> QPoly", "builder")
    vals = np.asarray(list(values), dtype=float)
    if vals.ndim != 1 or vals.size == 0:
        raise ModelError("values must be a non-empty 1-D sequence of numbers", "values")
    if executor is None:
        from ...executors import SerialExecutor

        executor = SerialExecutor()
    size = _chunk_size(vals.size, int(getattr(executor, "workers", 1) or 1))
    tasks = [(tuple(float(v) for v in vals[i:i + size]),) for i in range(0, vals.size, size)]
    out = []
    for chunk in executor.imap(_sweep_task, tasks, shared=(builder, name, kw)):
        out.extend(chunk)
        if progress is not None:
            progress(len(out), vals.size)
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


#: Rows of ``names[0]`` per task of :func:`stability_grid_tiled`.
GRID_ROWS_PER_TASK = 8


def _grid_task(shared, lo, hi):
    P, d1, d2, names, kw = shared
    return stability_grid(P, d1[lo:hi], d2, names, **kw)


def stability_grid_tiled(P: QPoly, d1_values, d2_values, names=("d1", "d2"), executor=None,
                         rows_per_task: int = GRID_ROWS_PER_TASK, progress=None, **kw):
    """:func:`stability_grid` in tasks of ``rows_per_task`` rows of ``d1`` on ``executor``
    (:mod:`strongarm.executors`; default this process), merged into one ``StabilityGrid``.

    Each tile is a complete :func:`stability_grid` call, so each has its own root-region radius,
    from its own largest delays: the verdicts are those of one call over the whole grid (the radius
    is a bound, exact either way); ``max_real`` of a stable point may differ where a root outside a
    smaller disc lies further right.  The tiles depend on ``rows_per_task`` only, so every executor
    gives the same grid.  ``radius_rad_s`` is the largest tile radius, ``rechecked`` the sum.
    ``**kw``: ``margin``, ``max_size`` of :func:`stability_grid`.
    """
    bad = set(kw) - {"margin", "max_size"}
    if bad:
        raise ModelError(f"unknown keyword(s) {sorted(bad)} for stability_grid", "kw")
    if isinstance(rows_per_task, bool) or not isinstance(rows_per_task, (int, np.integer)) or rows_per_task < 1:
        raise ModelError(f"must be a positive integer, got {rows_per_task!r}", "rows_per_task")
    d1 = np.asarray(d1_values, dtype=float).ravel()
    d2 = np.asarray(d2_values, dtype=float).ravel()
    if d1.size == 0:
        raise ModelError(f"grid values of {names[0]!r} must be finite and >= 0", "delays")
    if executor is None:
        from ...executors import SerialExecutor

        executor = SerialExecutor()
    tiles = [(a, min(d1.size, a + rows_per_task)) for a in range(0, d1.size, rows_per_task)]
    parts = list(executor.imap(_grid_task, tiles, done=progress, shared=(P, d1, d2, tuple(names), kw)))
    notes = []
    for g in parts:
        notes += [n for n in g.notes if n not in notes]
    if len(parts) > 1:
        notes.append(f"computed in {len(parts)} tiles of <= {rows_per_task} rows of {names[0]}, each with its own "
                     "root-region radius")
    return StabilityGrid(
        names=tuple(names), d1_s=d1, d2_s=d2,
        stable=np.concatenate([g.stable for g in parts], axis=0),
        max_real=np.concatenate([g.max_real for g in parts], axis=0),
        margin=parts[0].margin, radius_rad_s=max(g.radius_rad_s for g in parts),
        rechecked=sum(g.rechecked for g in parts), notes=tuple(notes),
    )
