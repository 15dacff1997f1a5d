"""Batches: many parameter sets (e.g. 10,000 human arms) through one design.

``--spread human.K=30%`` draws each parameter uniformly within +-30 % of its
configured value (``human.K=2:6`` draws uniformly in [2, 6]); ``--samples N``
sets the count and ``--seed`` the generator.  Every sample gets its own plant
matrices and delays; the structure (states, channels) must be the same for all
samples, which holds when no parameter crosses zero.  The samples run in chunks:
a chunk's models are built together (each sample's own config and equations, the
algebraic loops solved on stacked arrays: :mod:`strongarm.sim.vbuild`; one model
when only delays move), its samples run through the C lane kernel (several samples
per pass through the step loop, ``_lanes.c``), and each is summarised like a single
run (:func:`strongarm.sim.summary.summarize_batch`).  Samples that do not share one
loop (a spread of a sampled or limited controller's gain, of a nonlinear load, of the
input; a change of the model's order) run one at a time on the single-run path, and
the batch's notes say so.

A chunk is a pure function of (config, spreads, seed, chunk bounds): it draws its
own parameters from the seed (sample ``i`` of the ``p``-th spread is draw
``p * N + i`` of ``default_rng(seed)``, the same numbers one ``uniform(lo, hi, N)``
per spread gives), so the chunks can run on any :class:`strongarm.executors.Executor`
(this process, the local pool, a Dask cluster) and the table is the same row for row.
With ``out`` the rows are streamed to the file as the chunks come back, in order, and
the summary is computed from streamed columns (:mod:`strongarm.sim.streamstats`), so
the memory of a run does not grow with ``N``.
"""

from __future__ import annotations

import csv
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from .engine import Batch, simulate
from .summary import summarize_batch

__all__ = ["BatchResult", "parse_spread", "run_batch", "write_table", "chunk_size", "chunk_bounds",
           "draw_parameters", "batch_tasks"]


@dataclass
class BatchResult:
    """Per-sample parameters and summaries.

    Attributes
    ----------
    parameters : dict of str -> numpy.ndarray
    columns : dict of str -> numpy.ndarray
        Per-sample summary columns (``bounded``, ``growth_rate_per_s``, peaks ...).
    summary : dict
        Aggregates (counts, fractions, percentiles).
    """

    parameters: dict
    columns: dict
    summary: dict = field(default_factory=dict)

    def text(self) -> str:
        s = self.summary
        lines = [f"strongarm simulate (batch): {s['samples']} samples, seed {s['seed']}"]
        for k, v in s["spreads"].items():
            lines.append(f"  {k:<24} {v}")
        lines.append(f"  bounded                  {s['bounded']} of {s['samples']} ({100 * s['bounded_fraction']:.2f} %); "
                     f"not bounded {s['unbounded']}; undecided {s['undecided']}")
        g = s["growth_rate_per_s"]
        if g["min"] is not None:
            lines.append(f"  growth rate (1/s)        min {g['min']:.4g}  median {g['median']:.4g}  max {g['max']:.4g}")
        if "steady_ratio_f_en_f_eh" in s:
            r = s["steady_ratio_f_en_f_eh"]
            lines.append(f"  |f_en/f_eh| at the end   min {r['min']:.4g}  median {r['median']:.4g}  max {r['max']:.4g}")
        lines.append(f"  ran on                   {s['executor']} ({s['workers']} worker(s), {s['chunks']} task(s) "
                     f"of <= {s['chunk_samples']} samples)")
        lines.append(f"  run time                 {s['wall_time_s']:.2f} s")
        for n in s.get("notes", ()):
            lines.append(f"  note: {n}")
        return "\n".join(lines) + "\n"


from ..config import PATH_RE  # noqa: E402  (keys with [index]: extender.G_e.num[0])

_PCT = re.compile(rf"^\s*({PATH_RE})\s*=\s*([0-9.eE+-]+)\s*%\s*$")
_RNG = re.compile(rf"^\s*({PATH_RE})\s*=\s*([0-9.eE+-]+)\s*:\s*([0-9.eE+-]+)\s*$")


def parse_spread(text: str, cfg) -> tuple[str, float, float]:
    """``"human.K=30%"`` -> ``("human.K", lo, hi)`` around the configured value.

    The range must lie in the parameter's domain (a mass ``> 0``, a delay ``>= 0``).
    """
    from ..config import domain_text, param_domain

    m = _PCT.match(text)
    if m:
        path, pct = m.group(1), float(m.group(2))
        if not (0 <= pct < 100):
            raise ConfigError(f"the spread must be between 0 and 100 %, got {pct:g} %", f"--spread {path}")
        v = cfg.raw_value(path)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError("is not a number", f"--spread {path}")
        lo, hi = sorted((float(v) * (1 - pct / 100), float(v) * (1 + pct / 100)))
    else:
        m = _RNG.match(text)
        if not m:
            raise ConfigError(f"expected KEY=PCT% or KEY=LO:HI, got {text!r}", "--spread")
        path, lo, hi = m.group(1), float(m.group(2)), float(m.group(3))
        cfg.raw_value(path)
        if not (math.isfinite(lo) and math.isfinite(hi)) or not lo < hi:
            raise ConfigError("the range must be lo:hi with finite lo < hi", f"--spread {path}")
    try:
        dlo, dhi, lo_open = param_domain(cfg, path)
    except ConfigError as e:
        raise ConfigError(e.message, f"--spread {path}") from None
    if lo < dlo or (lo == dlo and lo_open and lo != hi) or hi > dhi:
        raise ConfigError(f"the range [{lo:g}, {hi:g}] leaves the parameter's domain "
                          f"{domain_text(dlo, dhi, lo_open)}", f"--spread {path}")
    return path, lo, hi


#: Largest chunk (samples per task).
CHUNK_MAX = 250
#: Smallest chunk, so that tiny batches still form several tasks.
CHUNK_MIN = 8
#: Aimed number of tasks of a batch (when CHUNK_MIN/MAX allow).
CHUNK_TASKS = 64
#: Memory budget of one chunk's recorded time series (bytes), assuming 16 recorded signals.
CHUNK_BYTES = 64 * 2**20


def chunk_size(samples: int, duration: float, dt: float, record_every: int = 5) -> int:
    """Samples per task: a function of the batch only (never of the executor or the number of
    workers), so every executor runs the same chunks and gives the same table.

    Why this size.  A sample of the Gadi batch (10 s at 1 kHz) costs about 2 ms of CPU (its
    model's equations and their share of the stacked assembly about 0.6 ms, the lane kernel
    about 1.2 ms, its summary about 0.4 ms); a chunk adds about 13 ms once (the first sample's
    model built in full as the stacked build's check, the input table, the kernel's set-up,
    pickling the ~12 summary columns back; measured as the intercept of the chunk's CPU time
    against its size, 16 to 250 samples), and a Dask task about 1-5 ms more.  Aiming at
    ``CHUNK_TASKS = 64`` tasks (157 samples for 10,000) keeps that fixed cost near 3 % of the
    batch (64 x 13 ms of 20 s of CPU), keeps both cores of a laptop and 50 workers busy to the
    end (the last task on a 2-process pool idles the other core for at most one task, about
    0.3 s, where 40 tasks of ``CHUNK_MAX`` would idle it 0.5 s for 1 % less fixed cost), and
    bounds what a dead worker costs (its chunks are rerun).  A chunk also holds its time series,
    ``records x 16 signals x 8 B`` per sample: the size is capped so that a chunk's series stay
    under ``CHUNK_BYTES`` (64 MiB), e.g. 250 samples of 10 s at 1 kHz recorded every 5th step take
    2001 x 16 x 8 x 250 B = 61 MiB.
    """
    records = int(round(duration / dt)) // max(1, record_every) + 1
    cap = max(1, int(CHUNK_BYTES // (records * 16 * 8)))
    return int(max(1, min(cap, CHUNK_MAX, max(CHUNK_MIN, math.ceil(samples / CHUNK_TASKS)))))


def chunk_bounds(samples: int, chunk: int) -> list[tuple[int, int]]:
    """``[(a, b), ...]``: the samples ``[a, b)`` of each task."""
    return [(a, min(samples, a + chunk)) for a in range(0, samples, chunk)]


def draw_parameters(seed: int, spreads, samples: int, a: int, b: int) -> dict:
    """Samples ``[a, b)`` of each spread ``(path, lo, hi)``: uniform in ``[lo, hi)``, equal to
    ``rng.uniform(lo, hi, samples)[a:b]`` of the ``p``-th spread when one
    ``rng = numpy.random.default_rng(seed)`` draws the spreads in turn (PCG64 jumped ahead by
    ``p * samples + a`` doubles)."""
    out = {}
    for p, (path, lo, hi) in enumerate(spreads):
        bg = np.random.PCG64(seed)
        bg.advance(p * samples + a)
        out[path] = np.random.Generator(bg).uniform(lo, hi, b - a)
    return out


#: Settings every sample of a batch shares (a spread of one is refused).
_SHARED_SETTINGS = ("simulation.duration", "simulation.dt", "simulation.Ts", "simulation.method")


def _plan(cfg, samples, spreads, seed, duration, dt, input_spec, Ts, chunk, record_every) -> dict:
    """Every argument of a batch checked (before any process is started): the shared job and the chunks."""
    from .run import _number, config_input, config_load, settings

    if not isinstance(samples, int) or isinstance(samples, bool) or samples < 1:
        raise ConfigError(f"must be a positive integer, got {samples}", "--samples")
    if not spreads:
        raise ConfigError("a batch needs at least one --spread KEY=PCT%", "--spread")
    st = settings(cfg)
    duration = st["duration"] if duration is None else _number(duration, "--duration")
    dt_given = dt is not None
    dt = st["dt"] if dt is None else _number(dt, "--dt")
    Ts = st["Ts"] if Ts is None else (None if _number(Ts, "--Ts") == 0 else float(Ts))
    parsed = [parse_spread(s, cfg) for s in spreads]
    seen = [p[0] for p in parsed]
    for path in seen:
        if seen.count(path) > 1:
            raise ConfigError("given more than once", f"--spread {path}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"must be a non-negative integer, got {seed!r}", "--seed")
    dt_field = "--dt" if dt_given else "simulation.dt"
    for p, lo, hi in parsed:
        _check_delay_range(cfg, p, lo, hi, dt, dt_field)
    if chunk is None:
        chunk = chunk_size(samples, duration, dt, record_every)
    elif isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise ConfigError(f"must be a positive integer, got {chunk!r}", "chunk")
    human, load = config_input(cfg, input_spec), config_load(cfg)
    for p, _, _ in parsed:
        if p in _SHARED_SETTINGS:
            raise ConfigError("cannot be spread: every sample of a batch runs on one time grid with one "
                              "controller sample time (run separate batches instead)", f"--spread {p}")
    job = dict(cfg=cfg, spreads=tuple(parsed), seed=int(seed), samples=samples, Ts=Ts, st=st, human=human,
               load=load, duration=duration, dt=dt, record_every=record_every, dt_field=dt_field,
               input_spec=input_spec)
    return dict(job=job, bounds=chunk_bounds(samples, int(chunk)), chunk=int(chunk), parsed=parsed,
                duration=duration, dt=dt)


def batch_tasks(cfg, samples: int, spreads, seed: int = 0, duration=None, dt=None, input_spec=None, Ts=None,
                chunk: int | None = None, record_every: int = 5) -> int:
    """The number of tasks :func:`run_batch` would run (its arguments checked the same way)."""
    return len(_plan(cfg, samples, spreads, seed, duration, dt, input_spec, Ts, chunk, record_every)["bounds"])


def run_batch(cfg, samples: int, spreads, seed: int = 0, duration=None, dt=None, input_spec=None, Ts=None,
              chunk: int | None = None, record_every: int = 5, progress=None, executor=None,
              out: str | Path | None = None, kernel: str = "lanes") -> BatchResult:
    """Run ``samples`` parameter sets drawn from ``spreads`` (see the module docstring).

    ``kernel``: ``"lanes"`` (the models of a chunk built together, :mod:`strongarm.sim.vbuild`, and
    run through the batch kernel, several samples per pass through the step loop) or ``"single"``
    (the previous path, kept as the benchmarks' baseline: every model built on its own, every
    sample through the one-sample C kernel; the same table to 1e-12, bit for bit on the tested
    systems).

    ``executor``: where the chunks run (:mod:`strongarm.executors`; not closed here); None: the
    local process pool when there is more than one chunk.  ``chunk``: samples per task (default
    :func:`chunk_size`).  ``out``: stream the table (:func:`write_table`'s format) to this file;
    the result then holds no per-sample arrays (``parameters`` and ``columns`` are empty).
    ``progress(done, total)`` is called with the samples of the completed chunks.
    """
    import time

    from ..executors import PoolExecutor, SerialExecutor

    t0 = time.perf_counter()
    if kernel not in ("lanes", "single"):
        raise ConfigError(f"unknown kernel {kernel!r} (lanes or single)", "kernel")
    plan = _plan(cfg, samples, spreads, seed, duration, dt, input_spec, Ts, chunk, record_every)
    plan["job"]["engine"] = "auto" if kernel == "lanes" else "native-single"
    plan["job"]["stacked"] = kernel == "lanes"
    job, chunk, parsed, duration, dt = plan["job"], plan["chunk"], plan["parsed"], plan["duration"], plan["dt"]
    bounds = plan["bounds"]
    own = executor is None
    if own:
        executor = SerialExecutor() if len(bounds) == 1 else PoolExecutor(min(len(bounds), os.cpu_count() or 1))
    # one process: the C kernel's threads use the cores; several: one thread per process
    threads = None if executor.workers == 1 else 1
    tasks = [(a, b, threads) for a, b in bounds]
    done = None if progress is None else (lambda k, n: progress(min(samples, k * int(chunk)), samples))
    keep = out is None
    acc = _Accumulator(keep)
    fallback: list[str] = []
    builds: dict[str, int] = {}
    writer = None if out is None else _TableWriter(Path(out))
    try:
        for (a, b), res in zip(bounds, executor.imap(_chunk_task, tasks, done=done, shared=job)):
            params, cols = res[0], res[1]
            info = res[2] if len(res) > 2 else {}
            if info.get("fallback"):
                fallback.append(info["fallback"])
            if info.get("build"):
                builds[info["build"]] = builds.get(info["build"], 0) + 1
            if writer is not None:
                writer.write(a, params, cols)
            acc.add(params, cols)
        if writer is not None:
            writer.finish()
            writer = None
    finally:
        if writer is not None:
            writer.abort()
        if own:
            executor.close()
    summary = dict(
        samples=samples,
        seed=seed,
        spreads={p: f"uniform [{lo:.6g}, {hi:.6g}]" for p, lo, hi in parsed},
        **acc.counts(),
        growth_rate_per_s=acc.growth.stats(),
        duration_s=duration,
        dt_s=dt,
        chunks=len(bounds),
        chunk_samples=int(chunk),
        executor=executor.name,
        workers=executor.workers,
        wall_time_s=time.perf_counter() - t0,
        notes=list(executor.notes) + [
               "each sample is judged by its run's own evidence (3 time constants of its growth rate in the "
               "window); batches are not cross-checked with the rightmost roots (a single run is)"]
        + (["batch kernel: samples that share one loop ran " + f"{_lanes()} per pass through the step loop of the "
            "C lane kernel (each its own plant matrices and delays)"]
           if len(fallback) < len(bounds) and kernel == "lanes"
           else [])
        + (fallback if len(fallback) <= 3 else fallback[:2] + [f"... and {len(fallback) - 2} more task(s) of "
                                                               "samples ran one at a time for the same reason"])
        + [_build_note(k, v, len(bounds)) for k, v in builds.items()],
    )
    if acc.ratio.n:
        summary["steady_ratio_f_en_f_eh"] = acc.ratio.stats()
    params_all, columns = acc.arrays()
    acc.close()
    return BatchResult(params_all, columns, summary)


class _Accumulator:
    """Counts and exact min/median/max of the streamed chunks; the whole columns only if ``keep``."""

    def __init__(self, keep: bool):
        from .streamstats import StreamColumn

        self.keep = keep
        self.params: dict[str, list] = {}
        self.cols: dict[str, list] = {}
        self.n = self.bounded = self.unbounded = self.undecided = 0
        self.growth, self.ratio = StreamColumn(), StreamColumn()

    def add(self, params, cols):
        b = np.asarray(cols["bounded"])
        self.n += b.size
        self.bounded += int(np.count_nonzero(b == 1.0))
        self.unbounded += int(np.count_nonzero(b == 0.0))
        self.undecided += int(np.count_nonzero(np.isnan(b)))
        self.growth.add(cols["growth_rate_per_s"])
        if "steady_ratio_f_en_f_eh" in cols:
            self.ratio.add(cols["steady_ratio_f_en_f_eh"])
        if self.keep:
            for k, v in params.items():
                self.params.setdefault(k, []).append(np.asarray(v))
            for k, v in cols.items():
                self.cols.setdefault(k, []).append(np.asarray(v))

    def counts(self) -> dict:
        return dict(bounded=self.bounded, unbounded=self.unbounded, undecided=self.undecided,
                    bounded_fraction=self.bounded / self.n)

    def arrays(self):
        return ({k: np.concatenate(v) for k, v in self.params.items()},
                {k: np.concatenate(v) for k, v in self.cols.items()})

    def close(self):
        self.growth.close()
        self.ratio.close()


def _chunk_task(job: dict, a: int, b: int, threads):
    """One task: draw, build, run and summarise samples [a, b); returns (parameters, columns)."""
    params = draw_parameters(job["seed"], job["spreads"], job["samples"], a, b)
    cols = _chunk(dict(job, params=params, offset=a), 0, b - a, threads)
    info = {"fallback": cols.pop("_note", None), "build": cols.pop("_build", None)}
    return params, cols, info


def _sample_config(cfg, params: dict, i: int):
    """The config of sample ``i``: every spread parameter set at once (one copy, one validation).

    The copy is new only along the spread paths (the tables and lists that hold a spread
    parameter); the rest of the raw mapping is shared with ``cfg.raw``, which neither the
    validation nor the model build modifies (a test checks)."""
    from ..config import LoadedConfig, apply_override, validate

    raw = _path_copy(cfg.raw, params)
    for p in params:
        apply_override(raw, p, float(params[p][i]))
    return LoadedConfig(raw, validate(raw, cfg.source), cfg.source, cfg.variant, cfg.sets)


def _path_copy(raw: dict, paths) -> dict:
    """``raw`` with new containers along each of ``paths`` (``human.K``, ``extender.G_e.num[0]``),
    the rest shared: setting those paths then leaves ``raw`` as it was.  A path that does not
    lead through containers is left for :func:`~strongarm.config.apply_override` to refuse."""
    from ..config import split_path

    out = dict(raw)
    for path in paths:
        node = out
        for p in split_path(path)[:-1]:
            if isinstance(node, dict) and p in node:
                child = node[p]
            elif isinstance(node, list) and isinstance(p, int) and 0 <= p < len(node):
                child = node[p]
            else:
                break
            if not isinstance(child, (dict, list)):
                break
            child = dict(child) if isinstance(child, dict) else list(child)
            node[p] = child
            node = child
    return out


def _delay_only_taus(job: dict, ref, a: int, b: int):
    """When every spread parameter is a delay (nonzero in every sample), the plant matrices do not
    depend on the samples: the model of sample ``a`` (``ref``) serves them all and each sample gets
    only its delays.  Returns the per-sample delays ``taus`` (s), or None (build every sample).
    Checked, not assumed: the last sample is also built in full and must give the same matrices and
    delays exactly, else None."""
    from .run import config_model

    cfg, params = job["cfg"], job["params"]
    leaves = {p: p.split(".")[-1] for p in params}
    names = set(ref.plant.delay_names)
    for p, leaf in leaves.items():
        v = np.asarray(params[p][a:b], float)
        if leaf not in names or ref.delays.get(leaf) != float(params[p][a]) or not np.all(v > 0):
            return None
    taus = np.stack([ref.plant.delay_seconds(dict(ref.delays, **{leaves[p]: float(params[p][i]) for p in params}))
                     for i in range(a, b)])
    if b - a > 1:
        last = config_model(_sample_config(cfg, params, b - 1), job["Ts"])
        same = all(np.array_equal(getattr(last.plant, k), getattr(ref.plant, k))
                   for k in ("Lx", "Ld", "Lr", "Ax", "Bd", "Br"))
        if (not same or not _same_loop(last, ref)
                or not np.array_equal(last.plant.delay_seconds(last.delays), taus[-1])):
            return None
    return taus


def _check_delay_range(cfg, path: str, lo: float, hi: float, dt: float, dt_field: str) -> None:
    """Refuse a spread whose range reaches a delay the step cannot resolve, before any sample runs.

    RK4 reads a delayed signal from the stored history (:mod:`strongarm.sim.engine`), so every
    positive delay must be at least ``dt``; a delay of exactly 0 is no delay (a different model
    structure, which the samples must share).  The delays are taken from the system built at both
    ends of the range (the other parameters at their configured values)."""
    from ..config import build_system

    ends = {}
    for v in (lo, hi):
        try:
            ends[v] = build_system(cfg.with_value(path, float(v))).delays
        except ConfigError:
            raise
        except Exception:  # noqa: BLE001 - the end itself is refused later with its own message
            return
    base = build_system(cfg).delays
    for name in base:
        vals = [ends[lo].get(name, 0.0), ends[hi].get(name, 0.0)]
        if vals[0] == base[name] and vals[1] == base[name]:
            continue  # this spread does not move this delay
        short = [v for v in vals if 0.0 <= v < dt * (1 - 1e-12)]
        if short:
            unit = "s" if path.split(".")[-1] == name else f"s of the delay {name}"
            raise ConfigError(
                f"the range [{lo:g}, {hi:g}] reaches delays shorter than the integration step dt = {dt:g} s "
                f"({dt_field}): RK4 reads a delayed signal from its stored history, so a positive delay must be at "
                f"least one step ({name} = {min(short):g} {unit} at the range's end; {name} = 0 is no delay, a "
                f"different model); start the range at {dt:g} or above, or lower dt",
                f"--spread {path}")


def _same_loop(m, ref) -> bool:
    """Does model ``m`` differ from ``ref`` only in its plant matrices and delays?  The batch
    kernel takes everything else (controller, its discretisation, the nonlinear load, limits,
    constant load, the model's structure) from one model of the chunk."""
    P, R = m.plant, ref.plant
    if (P.signals != R.signals or P.inputs != R.inputs or P.delayed != R.delayed or P.n != R.n
            or P.delay_names != R.delay_names):
        return False
    if (m.family, m.human_input, m.command, tuple(m.meas), list(m.record), m.nonlinear, m.limits, m.load, m.Ts,
            bool(m.computation_delay)) != (ref.family, ref.human_input, ref.command, tuple(ref.meas), list(ref.record),
                                           ref.nonlinear, ref.limits, ref.load, ref.Ts, bool(ref.computation_delay)):
        return False
    if (m.controller is None) != (ref.controller is None) or (m.digital is None) != (ref.digital is None):
        return False
    if m.controller is not None:
        C, D = m.controller, ref.controller
        if C.signals != D.signals or C.inputs != D.inputs or not all(
                np.array_equal(getattr(C, k), getattr(D, k)) for k in ("Lx", "Ld", "Lr", "Ax", "Bd", "Br")):
            return False
    if m.digital is not None:
        if not all(np.array_equal(getattr(m.digital, k), getattr(ref.digital, k)) for k in ("Ad", "Bd", "Cd", "Dd")):
            return False
    return True


#: Why a chunk ran sample by sample (the batch's notes say so).
_FALLBACK_NOTE = ("samples {first}..{last}: {why}; they ran one at a time on the single-run path (each its own model "
                  "and inputs, the one-sample C kernel)")


def _chunk(job: dict, a: int, b: int, threads):
    """Build, run and summarise samples [a, b) (runs in a worker process).

    The samples share one run of the batch kernel when they differ only in their plant matrices
    and delays (:func:`_same_loop`); otherwise (a spread of a controller gain with a sampled or
    limited controller, of a nonlinear load's parameter, of the input, or one that changes the
    model's order) each runs on its own (:func:`_single_runs`), and the returned columns carry
    the reason under the key ``"_note"``."""
    from .run import config_model
    from .vbuild import Tee, chunk_plants

    cfg, params, st = job["cfg"], job["params"], job["st"]
    build = "one model per chunk (only delays move)"
    if any(p.startswith("simulation.") for p in params):
        return _single_runs(job, a, b, threads, "a spread of a [simulation] setting (input, load, limits, "
                            "initial state) changes what drives each sample")
    tee = Tee()
    first = config_model(_sample_config(cfg, params, a), job["Ts"], assembler=tee)
    shared = _delay_only_taus(job, first, a, b) if job.get("share_delays", True) else None
    if shared is not None:
        ref, taus, models = first, shared, [first]
        stack = lambda name: getattr(ref.plant, name)[None]  # noqa: E731  (one set of matrices, shared)
    else:
        models, why = (None, "the stacked build is off") if not job.get("stacked", True) else \
            chunk_plants(job, first, a, b, _sample_config, tee.calls)
        if models is None:
            build = why
            models = [first] + [config_model(_sample_config(cfg, params, i), job["Ts"]) for i in range(a + 1, b)]
        else:
            build = "stacked"
        ref = models[0]
        for m in models[1:]:
            if not _same_loop(m, ref):
                return _single_runs(job, a, b, threads, "the samples do not share one loop (a spread parameter "
                                    "changes the controller, the nonlinear load, the limits or the model's order)",
                                    models)
        stack = lambda name: np.stack([getattr(m.plant, name) for m in models])  # noqa: E731
        taus = np.stack([m.plant.delay_seconds(m.delays) for m in models])
    _check_sample_delays(job, taus, a)
    mats = [stack(k) for k in ("Lx", "Ld", "Lr", "Ax", "Bd", "Br")]
    if shared is not None:
        mats = [np.broadcast_to(M, (b - a,) + M.shape[1:]) for M in mats]
    batch = Batch(b - a, *mats, taus)
    res = simulate(ref, job["human"], job["load"], duration=job["duration"], dt=job["dt"], initial=st["initial"],
                   batch=batch, record_every=job["record_every"], threads=threads, engine=job.get("engine", "auto"))
    cols = summarize_batch(res)
    cols["_build"] = build
    return cols


def _check_sample_delays(job: dict, taus: np.ndarray, a: int) -> None:
    """A spread that reaches delays shorter than the step (the range ends were checked up front)."""
    params = job["params"]
    pos = taus[taus > 0]
    if pos.size and float(np.min(pos)) < job["dt"] * (1 - 1e-12):
        i = a + int(np.argmin(np.where(taus > 0, taus, np.inf)) // max(taus.shape[1], 1))
        raise ConfigError(
            f"sample {job.get('offset', 0) + i} ({', '.join(f'{p} = {params[p][i]:.6g}' for p in params)}) has a delay of "
            f"{float(np.min(pos)):.3g} s, shorter than the integration step dt = {job['dt']:g} s "
            f"({job.get('dt_field', '--dt')}); narrow the spread or lower dt", "--spread " + ", ".join(params))


def _single_runs(job: dict, a: int, b: int, threads, why: str, models=None) -> dict:
    """Samples [a, b) one at a time: each its own config, model, input, load and initial state,
    through the single-run kernel; the columns of :func:`summarize_batch`, and ``"_note"``."""
    from .engine import SimResult
    from .run import config_input, config_load, config_model, settings

    cfg, params = job["cfg"], job["params"]
    parts = []
    for k, i in enumerate(range(a, b)):
        c = _sample_config(cfg, params, i)
        m = models[k] if models is not None else config_model(c, job["Ts"])
        _check_sample_delays(job, m.plant.delay_seconds(m.delays)[None, :], i)
        sim_cfg = any(p.startswith("simulation.") for p in params)
        human = config_input(c, job.get("input_spec")) if sim_cfg else job["human"]
        load = config_load(c) if sim_cfg else job["load"]
        initial = settings(c)["initial"] if sim_cfg else job["st"]["initial"]
        r = simulate(m, human, load, duration=job["duration"], dt=job["dt"], initial=initial,
                     record_every=job["record_every"], threads=1)
        one = SimResult(r.t, {k2: v[:, None] for k2, v in r.signals.items()}, r.inputs, r.settle_time, r.dt,
                        r.method, r.notes, r.input_period)
        parts.append(summarize_batch(one))
    cols = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    off = job.get("offset", 0)
    cols["_note"] = _FALLBACK_NOTE.format(first=off + a, last=off + b - 1, why=why)
    return cols


def _build_note(build: str, tasks: int, total: int) -> str:
    """How the models of ``tasks`` of the ``total`` tasks were built."""
    if build == "stacked":
        how = ("every sample's own config and equations, their algebraic loops solved together on stacked "
               "arrays (strongarm.sim.vbuild)")
    elif build.startswith("one model"):
        how = build
    else:
        how = f"every sample's model built on its own ({build})"
    return f"models of {tasks} of {total} task(s): {how}"


def _lanes() -> int | str:
    """Samples per pass of the lane kernel (``"several"`` without the native library)."""
    try:
        from ..native import library

        return int(library().sk_lanes())
    except Exception:  # noqa: BLE001 - the numpy engine runs the whole batch at once
        return "several"


def _row(i: int, values) -> list:
    return [i] + [f"{float(v):.10g}" for v in values]


class _TableWriter:
    """Streams the rows of :func:`write_table` to ``path`` (via ``path.part``, renamed at the end)."""

    def __init__(self, path: Path):
        self.path = path
        self.tmp = path.with_name(path.name + ".part")
        self.fh = self.tmp.open("w", newline="")
        self.w = csv.writer(self.fh)
        self.header = None

    def write(self, a: int, params: dict, cols: dict):
        names = list(params) + list(cols)
        if self.header is None:
            self.header = names
            self.w.writerow(["sample"] + names)
        data = [params[k] for k in params] + [cols[k] for k in cols]
        self.w.writerows(_row(a + j, [d[j] for d in data]) for j in range(len(data[0])))

    def finish(self):
        self.fh.close()
        os.replace(self.tmp, self.path)

    def abort(self):
        self.fh.close()
        try:
            os.remove(self.tmp)
        except OSError:
            pass


def write_table(res: BatchResult, path: Path) -> None:
    """One row per sample: parameters then summary columns (``run_batch(out=...)`` streams the same)."""
    names = list(res.parameters) + list(res.columns)
    data = [res.parameters[k] for k in res.parameters] + [res.columns[k] for k in res.columns]
    with Path(path).open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["sample"] + names)
        for i in range(len(data[0])):
            w.writerow(_row(i, [d[i] for d in data]))
