"""Batches: many parameter sets (e.g. 10,000 human arms) through one design.

``--spread human.K=30%`` draws each parameter uniformly within +-30 % of its
configured value (``human.K=2:6`` draws uniformly in [2, 6]); ``--samples N``
sets the count and ``--seed`` the generator.  Every sample gets its own plant
matrices and delays; the structure (states, channels) must be the same for all
samples, which holds when no parameter crosses zero.  The samples run through
the C kernel on all cores, in chunks, and each is summarised like a single run
(:func:`strongarm.sim.summary.summarize_batch`).
"""

from __future__ import annotations

import csv
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError, ModelError
from .engine import Batch, simulate
from .summary import summarize_batch

__all__ = ["BatchResult", "parse_spread", "run_batch", "write_table"]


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
        lines.append(f"  run time                 {s['wall_time_s']:.2f} s")
        for n in s.get("notes", []):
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


def run_batch(cfg, samples: int, spreads, seed: int = 0, duration=None, dt=None, input_spec=None, Ts=None,
              chunk: int = 1000, record_every: int = 5, progress=None) -> BatchResult:
    """Run ``samples`` parameter sets drawn from ``spreads`` (see the module docstring)."""
    import time

    from .run import _number, config_input, config_load, settings

    if not isinstance(samples, int) or samples < 1:
        raise ConfigError(f"must be a positive integer, got {samples}", "--samples")
    if not spreads:
        raise ConfigError("a batch needs at least one --spread KEY=PCT%", "--spread")
    t0 = time.perf_counter()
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
    rng = np.random.default_rng(seed)
    params = {p: rng.uniform(lo, hi, samples) for p, lo, hi in parsed}
    human, load = config_input(cfg, input_spec), config_load(cfg)
    cols: dict[str, list] = {}
    job = dict(cfg=cfg, params=params, Ts=Ts, st=st, human=human, load=load,
               duration=duration, dt=dt, record_every=record_every, dt_field=dt_field)
    bounds = [(a, min(samples, a + chunk)) for a in range(0, samples, chunk)]
    workers = max(1, min(len(bounds), os.cpu_count() or 1))
    if workers == 1:
        results = []
        for a, b in bounds:
            results.append(_chunk(job, a, b, threads=None))
            if progress is not None:
                progress(b, samples)
    else:
        # whole chunks (build, C kernel, summary) in worker processes, one per core: the
        # Python model building and the summaries then use every core too
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as ex:
            futs = [ex.submit(_chunk, job, a, b, 1) for a, b in bounds]
            results = []
            for (a, b), f in zip(bounds, futs):
                results.append(f.result())
                if progress is not None:
                    progress(b, samples)
    for r in results:
        for k, v in r.items():
            cols.setdefault(k, []).append(np.asarray(v))
    columns = {k: np.concatenate(v) for k, v in cols.items()}
    g = columns["growth_rate_per_s"]
    g = g[np.isfinite(g)]
    b = columns["bounded"]
    summary = dict(
        samples=samples,
        seed=seed,
        spreads={p: f"uniform [{lo:.6g}, {hi:.6g}]" for p, lo, hi in parsed},
        bounded=int(np.count_nonzero(b == 1.0)),
        unbounded=int(np.count_nonzero(b == 0.0)),
        undecided=int(np.count_nonzero(np.isnan(b))),
        bounded_fraction=float(np.mean(b == 1.0)),
        growth_rate_per_s=dict(min=float(np.min(g)), median=float(np.median(g)), max=float(np.max(g)))
        if g.size else dict(min=None, median=None, max=None),
        duration_s=duration,
        dt_s=dt,
        wall_time_s=time.perf_counter() - t0,
        notes=["each sample is judged by its run's own evidence (3 time constants of its growth rate in the "
               "window); batches are not cross-checked with the rightmost roots (a single run is)"],
    )
    if "steady_ratio_f_en_f_eh" in columns:
        r = columns["steady_ratio_f_en_f_eh"]
        r = r[np.isfinite(r)]
        if r.size:
            summary["steady_ratio_f_en_f_eh"] = dict(min=float(np.min(r)), median=float(np.median(r)), max=float(np.max(r)))
    return BatchResult(params, columns, summary)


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


def _chunk(job: dict, a: int, b: int, threads):
    """Build, run and summarise samples [a, b) (runs in a worker process)."""
    from .run import config_model

    cfg, params, st = job["cfg"], job["params"], job["st"]
    models = []
    for i in range(a, b):
        c = cfg
        for p in params:
            c = c.with_value(p, float(params[p][i]))
        models.append(config_model(c, job["Ts"]))
    ref = models[0]
    for m in models[1:]:
        if (m.plant.signals != ref.plant.signals or m.plant.inputs != ref.plant.inputs
                or m.plant.delayed != ref.plant.delayed or m.plant.n != ref.plant.n):
            raise ModelError("the samples do not share one model structure (a parameter changes the "
                             "model's order); narrow the spread", "--spread")
    stack = lambda name: np.stack([getattr(m.plant, name) for m in models])
    taus = np.stack([m.plant.delay_seconds(m.delays) for m in models])
    pos = taus[taus > 0]
    if pos.size and float(np.min(pos)) < job["dt"] * (1 - 1e-12):
        # a spread that reaches delays shorter than the step (the range ends were checked up front)
        i = a + int(np.argmin(np.where(taus > 0, taus, np.inf)) // max(taus.shape[1], 1))
        raise ConfigError(
            f"sample {i} ({', '.join(f'{p} = {params[p][i]:.6g}' for p in params)}) has a delay of "
            f"{float(np.min(pos)):.3g} s, shorter than the integration step dt = {job['dt']:g} s "
            f"({job['dt_field']}); narrow the spread or lower dt", "--spread " + ", ".join(params))
    batch = Batch(len(models), stack("Lx"), stack("Ld"), stack("Lr"), stack("Ax"), stack("Bd"), stack("Br"), taus)
    res = simulate(ref, job["human"], job["load"], duration=job["duration"], dt=job["dt"], initial=st["initial"],
                   batch=batch, record_every=job["record_every"], threads=threads)
    return summarize_batch(res)


def write_table(res: BatchResult, path: Path) -> None:
    """One row per sample: parameters then summary columns."""
    names = list(res.parameters) + list(res.columns)
    data = [res.parameters[k] for k in res.parameters] + [res.columns[k] for k in res.columns]
    with Path(path).open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["sample"] + names)
        for i in range(len(data[0])):
            w.writerow([i] + [f"{float(d[i]):.10g}" for d in data])
