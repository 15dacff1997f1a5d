"""What the web designer shows, computed by the analyses the CLI runs.

Every function here takes a loaded config (the server applies the page's
slider values to the given config exactly as ``--set`` does, through
:func:`strongarm.config.load_config`) and returns a plain JSON-able dict.
Nothing is re-derived: the verdicts are :func:`strongarm.analysis.analyze`
serialised by :func:`strongarm.report.jsonout.analysis_to_json` (the very object
``strongarm analyze --json`` prints), the intervals are
:func:`~strongarm.analysis.exact.stable_interval` and
:func:`~strongarm.analysis.small_gain.small_gain_interval`, the delay map is
:func:`~strongarm.analysis.delays.stability_grid` (rightmost roots on a grid)
with the exact crossing curves of :func:`~strongarm.analysis.delay_study.delay_map`,
and the run is :func:`~strongarm.sim.run.simulate_config`.

The cost of every request is bounded here (grid sizes, locus points, run
length), whatever the page asks: see :data:`LIMITS`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import ConfigError, StrongarmError

__all__ = ["LIMITS", "PART_KEYS", "tunables", "verdicts", "intervals", "locus", "delay_map", "simulation", "cheap",
           "cheap_parts", "side_parts", "analysis", "cli_line", "design", "DESIGN_OPTIONS"]

#: Upper bounds on the work one request may ask for.
LIMITS = {
    "locus_points": 400,
    "map_points": 80,
    "map_curve_points": 500,
    "map_trace_points": 500_000,  # branches x points per curve of one two-delay map (about 2 s)
    "sim_duration_s": 60.0,
    "sim_steps": 200_000,
    "sim_internal_steps": 2_000_000,  # RK4 steps of one run, a stiff model's sub-steps included
    "plot_points": 500,
    "rate_hz": 1e6,
    "design_samples": 64,
    "design_tune": 4,
}

#: The ``strongarm design`` options the page may give (none reads or writes a file).
DESIGN_OPTIONS = ("--tune", "--human", "--objective", "--amplification", "--delay-margin", "--delay-box", "--rate",
                  "--discretization", "--compute-delay", "--abscissa", "--small-gain", "--seed", "--samples")

# tables whose scalar numbers are model parameters a slider may move
_MODEL_TABLES = ("extender", "human", "environment", "compensator", "device", "controller", "quasipolynomial")


def _walk(node: Any, prefix: str):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _walk(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(node, (int, float)) and not isinstance(node, bool):
        yield prefix, float(node)


def _slider_range(value: float, lo: float, hi: float, lo_open: bool, is_delay: bool) -> tuple[float, float, str]:
    """A slider's span around ``value`` inside the domain ``[lo, hi]``: a decade each way on a
    log scale for positive values, a linear span for zero or signed ones."""
    if value > 0 and lo >= 0:
        a, b = value / 10.0, value * 10.0
        if math.isfinite(hi):
            b = min(b, hi)
        if is_delay:  # a delay slider starts at zero
            return 0.0, max(b, 0.3), "linear"
        return a, b, "log"
    if is_delay:
        return 0.0, 0.3, "linear"
    if value == 0 and lo >= 0:
        return lo, (hi if math.isfinite(hi) else 1.0), "linear"
    span = max(1.0, 10.0 * abs(value))
    a = max(lo, value - span) if math.isfinite(lo) else value - span
    b = min(hi, value + span) if math.isfinite(hi) else value + span
    return a, b, "linear"


def tunables(cfg) -> list[dict]:
    """Every scalar model parameter of the config, with its domain and a slider span.

    A key is tunable when :func:`strongarm.config.param_domain` accepts it (a
    scalar field of a model table); the span is a starting view, not a limit:
    the page accepts any value inside the domain.
    """
    from ..config import build_system, param_domain

    names = set()
    try:
        names = set(build_system(cfg).force_characteristic.names)
    except StrongarmError:
        pass
    out = []
    for table in _MODEL_TABLES:
        if table not in cfg.raw:
            continue
        for key, value in _walk(cfg.raw[table], table):
            try:
                lo, hi, lo_open = param_domain(cfg, key)
            except ConfigError:
                continue
            leaf = key.split(".")[-1]
            a, b, scale = _slider_range(value, lo, hi, lo_open, leaf in names)
            out.append({
                "key": key, "value": value, "domain": [lo, hi], "lo_open": lo_open,
                "min": a, "max": b, "scale": scale, "delay": leaf in names,
            })
    return out


def verdicts(cfg, rate_hz: float | None = None) -> dict:
    """The ``strongarm analyze --json --no-variants [--rate HZ]`` object of ``cfg``, plus the
    curves the page draws from the same results (the small-gain sides and the amplification
    over frequency)."""
    from ..analysis import analyze
    from ..report.jsonout import analysis_to_json

    check_rate(rate_hz)
    a = analyze(cfg, gain=None, include_variants=False, rate_hz=rate_hz)
    out = {"analysis": analysis_to_json(a)}
    sg = a.small_gain
    if sg is not None:
        out["bound"] = _curves(sg.omega, {"lhs": sg.lhs, "rhs": sg.rhs}) | {"form": sg.form}
    amp = a.amplification
    if amp is not None:
        out["amplification_curve"] = _curves(amp.omega, {"ratio": amp.ratio})
    return out


def analysis(cfg, rate_hz: float | None = None) -> dict:
    """The ``strongarm analyze --json --no-variants [--rate HZ]`` object of ``cfg`` alone
    (with the intervals of the config's ``[analysis] gain``): the page asks for it on release."""
    from ..analysis import analyze
    from ..report.jsonout import analysis_to_json

    check_rate(rate_hz)
    return {"analysis": analysis_to_json(analyze(cfg, gain=None, include_variants=False, rate_hz=rate_hz))}


def _curves(x, ys: dict) -> dict:
    x = np.asarray(x, float)
    idx = _thin(len(x), LIMITS["plot_points"], list(ys.values()))
    return {"x": _finite(x[idx])} | {k: _finite(np.asarray(v, float)[idx]) for k, v in ys.items()}


def _thin(n: int, m: int, ys=()) -> np.ndarray:
    """Indices of at most ``m`` of ``n`` samples for drawing: the first and the last, the start
    of each of ``b`` equal buckets, and in each bucket the smallest and the largest sample of
    every curve in ``ys`` (so no peak or trough of a curve is lost; a chart a few hundred pixels
    wide shows no more; a value that is not finite is never an extremum).  ``b`` shrinks until
    the union has at most ``m`` indices (with more curves than ``m / 4``, evenly spaced samples)."""
    if n <= m:
        return np.arange(n)
    curves = []  # (for the maxima, for the minima) of each curve: views of it when all finite
    for y in ys:
        y = np.asarray(y, float).ravel()
        if y.size != n:
            continue
        fin = np.isfinite(y)
        curves.append((y, y) if fin.all() else (np.where(fin, y, -np.inf), np.where(fin, y, np.inf)))
    b = max(2, m // 3)
    while True:
        idx = _bucket_extrema(n, b, curves)
        if idx.size <= m:
            return idx
        if b <= 2:
            return np.unique(np.linspace(0, n - 1, m).round().astype(int))
        b = max(2, int(b * m / idx.size * 0.95))


def _bucket_extrema(n: int, b: int, curves) -> np.ndarray:
    """The sorted union of the first and last sample, each bucket's start and, per curve
    ``(hi, lo)``, the index of the largest value of ``hi`` and of the smallest of ``lo`` in each
    bucket (the first such), for the buckets of ``ceil(n / b)`` samples (the last one may be
    short).  The full buckets as a reshaped view of each curve, the short one on its own: no
    copy of a curve (a few copies of a run's signals cost more than the search)."""
    size = -(-n // b)  # samples per bucket
    starts = np.arange(0, n, size)
    full = n // size  # buckets of ``size`` samples; one more, shorter, when n is not a multiple
    end = full * size
    mark = np.zeros(n + size, bool)  # the sorted union, by marking (no sort)
    mark[starts] = True
    mark[n - 1] = True
    for hi, lo in curves:
        mark[starts[:full] + np.argmax(hi[:end].reshape(full, size), axis=1)] = True
        mark[starts[:full] + np.argmin(lo[:end].reshape(full, size), axis=1)] = True
        if end < n:
            mark[end + int(np.argmax(hi[end:]))] = True
            mark[end + int(np.argmin(lo[end:]))] = True
    return np.flatnonzero(mark[:n])


def _finite(a: np.ndarray) -> list:
    """The values as JSON numbers, None where not finite (JSON has no NaN or infinity)."""
    a = np.asarray(a, float).ravel()
    out = a.tolist()  # Python floats, in C
    for i in np.flatnonzero(~np.isfinite(a)).tolist():
        out[i] = None
    return out


def _iv(iv) -> dict | None:
    from ..report.jsonout import _interval

    return None if iv is None else _interval(iv)


def intervals(cfg, keys, progress=None) -> dict:
    """Exact stable and small-gain intervals of each key (``strongarm analyze --gain KEY``).

    ``progress(done, total, {key: entry})`` is called after each key, so a page can paint
    the intervals as they come."""
    from ..analysis.exact import stable_interval
    from ..analysis.small_gain import small_gain_interval
    from ..config import build_system
    from ..system import QuasiPolynomialSystem

    blockless = isinstance(build_system(cfg), QuasiPolynomialSystem)
    out = {}
    for key in keys:
        entry: dict = {}
        try:
            entry["exact"] = _iv(stable_interval(cfg, key))
        except StrongarmError as e:
            entry["exact_error"] = str(e)
        if not blockless:
            try:
                entry["small_gain"] = _iv(small_gain_interval(cfg, key))
            except StrongarmError as e:
                entry["small_gain_error"] = str(e)
        out[key] = entry
        if progress is not None:
            progress(len(out), len(keys), {key: entry})
    return out


def locus(cfg, key: str, lo: float, hi: float, n: int = 200, scale: str = "log") -> dict:
    """Force-loop poles at ``n`` values of ``key`` over ``[lo, hi]`` (Part II Fig. 11)."""
    from ..analysis.exact import has_active_delays, root_locus
    from ..config import build_system, param_domain

    param_domain(cfg, key)
    if has_active_delays(build_system(cfg)):
        raise ConfigError("the system has non-zero delays: infinitely many poles, no root locus "
                          "(use the delay map)", "locus")
    n = int(n)
    if not 2 <= n <= LIMITS["locus_points"]:
        raise ConfigError(f"must be between 2 and {LIMITS['locus_points']}, got {n}", "locus.points")
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ConfigError("needs finite lo < hi", "locus.range")
    vals = np.geomspace(lo, hi, n) if (scale == "log" and lo > 0) else np.linspace(lo, hi, n)
    rl = root_locus(cfg, key, vals)
    return {
        "key": key,
        "values": _finite(rl.values),
        "roots": [[[float(z.real), float(z.imag)] for z in r] for r in rl.roots],
    }


def delay_map(cfg, d1_max: float | None = None, d2_max: float | None = None, n: int = 40, curve_points: int = 200,
              progress=None) -> dict:
    """The two-delay map (Gadi et al. Fig. 4), in two steps.

    First the exact crossing curves of :func:`~strongarm.analysis.delay_study.delay_map` with
    ``curve_points`` points each and the stable set their root counts give (``region``: on each
    column of ``d1``, the intervals of ``d2`` with no root in ``Re s > 0``, exact in ``d2`` and
    sampled in ``d1``; what ``strongarm delays --map --png`` shades), passed to
    ``progress(1, 2, coarse)`` as soon as they exist; then, returned with them, the rightmost-root
    verdicts on an ``n x n`` grid (:func:`~strongarm.analysis.delays.stability_grid`, a spectral
    check of the shading, slower by an order of magnitude).
    """
    from ..analysis import delays as D
    from ..analysis import delay_study
    from ..config import build_system

    n = int(n)
    if not 4 <= n <= LIMITS["map_points"]:
        raise ConfigError(f"must be between 4 and {LIMITS['map_points']}, got {n}", "map.points")
    curve_points = int(curve_points)
    if not 20 <= curve_points <= LIMITS["map_curve_points"]:
        raise ConfigError(f"must be between 20 and {LIMITS['map_curve_points']}, got {curve_points}",
                          "map.curve_points")
    system = build_system(cfg)
    try:
        m = delay_study.delay_map(system, d1_max, d2_max, points=curve_points, max_points=LIMITS["map_trace_points"])
    except StrongarmError as e:  # the box: named as the page's map request names it
        if e.field not in ("d1_max", "d2_max"):
            raise
        raise ConfigError(e.message, f"map.{e.field}") from None
    rc = m.region
    out = {
        "names": list(m.names),
        "d1_max": m.d1_max,
        "d2_max": m.d2_max,
        "curves": [{"d1": _finite(c.points[:, 0]), "d2": _finite(c.points[:, 1])} for c in m.curves],
        "region": None if rc is None else {
            "d1_s": _finite(rc.d1_s), "width_s": float(rc.width_s), "consistent": bool(rc.consistent),
            "stable": [[float(x), float(lo), float(hi)] for x, lo, hi in rc.stable_intervals()],
        },
        "configured": {k: float(system.delays.get(k, 0.0)) for k in m.names},
        "notes": list(m.notes),
    }
    if progress is not None:
        progress(1, 2, out)
    g = D.stability_grid(system.force_characteristic, np.linspace(0.0, m.d1_max, n),
                         np.linspace(0.0, m.d2_max, n), names=m.names)
    out["grid"] = {"d1_s": _finite(g.d1_s), "d2_s": _finite(g.d2_s),
                   "stable": np.asarray(g.stable, bool).tolist(), "max_real": [_finite(r) for r in g.max_real]}
    if rc is not None:  # where the spectral check and the root counts differ (next to a curve, or a defect)
        shade = rc.stable_at(*np.meshgrid(g.d1_s, g.d2_s, indexing="ij"))
        out["grid"]["differs"] = [[i, j] for i, j in zip(*np.nonzero(shade != np.asarray(g.stable, bool)))]
    out["notes"] = list(m.notes) + list(g.notes)
    return out


def simulation(cfg, duration: float | None = None, stability=None) -> dict:
    """The config's manoeuvre (its ``[simulation]`` table), as ``strongarm simulate --json`` runs it,
    with the signals thinned to at most ``LIMITS['plot_points']`` samples for drawing.
    ``stability``: see :func:`strongarm.sim.run.simulate_config`."""
    from ..sim.run import settings, simulate_config

    st = settings(cfg)
    dur = st["duration"] if duration is None else float(duration)
    if not (math.isfinite(dur) and 0 < dur <= LIMITS["sim_duration_s"]):
        raise ConfigError(f"must be > 0 and at most {LIMITS['sim_duration_s']:g} s in the designer, got {dur:g}",
                          "simulation.duration")
    if dur / st["dt"] > LIMITS["sim_steps"]:
        raise ConfigError(f"{dur / st['dt']:.0f} steps is more than the designer runs "
                          f"({LIMITS['sim_steps']}); raise simulation.dt or shorten the run", "simulation.dt")
    run = simulate_config(cfg, duration=duration, stability=stability, max_steps=LIMITS["sim_internal_steps"])
    r = run.result
    sig = {k: v for k, v in r.signals.items() if np.ndim(v) == 1}
    inp = {k: v for k, v in r.inputs.items() if np.ndim(v) == 1}
    idx = _thin(len(r.t), LIMITS["plot_points"], list(sig.values()) + list(inp.values()))
    sig = {k: _finite(np.asarray(v)[idx]) for k, v in sig.items()}
    inp = {k: _finite(np.asarray(v)[idx]) for k, v in inp.items()}
    from ..report.jsonout import clean

    return {"t": _finite(r.t[idx]), "signals": sig, "inputs": inp, "summary": clean(run.summary)}


#: The keys of the ``analyze --json`` object that each part of :func:`cheap_parts` brings.
PART_KEYS = {
    "stability": ("config", "title", "variant", "overrides", "stable", "rightmost_root", "poles",
                  "position_integrators", "hidden_modes", "characteristic_polynomial", "amplification"),
    "small_gain": ("small_gain",),
    "delay": ("delay",),
    "sampled": ("sampled",),
}


def check_rate(rate_hz):
    """Refuse a sample rate (Hz) the CLI's ``--rate`` or the designer's limit would refuse."""
    if rate_hz is not None and not (math.isfinite(rate_hz) and 0 < rate_hz <= LIMITS["rate_hz"]):
        raise ConfigError(f"must be > 0 and at most {LIMITS['rate_hz']:g}, got {rate_hz}", "--rate")


def cheap_parts(cfg, rate_hz: float | None = None, with_sim: bool = True, delay=None, on_stability=None,
                unequal: bool = True):
    """What the page recomputes on every slider event, one part as soon as it is ready.

    Yields ``(part, data)``: ``stability`` (roots and amplification, with the amplification over
    frequency), ``small_gain`` (the verdict, with its two sides over frequency), ``delay`` (the
    equal-delay study), ``simulation`` (one run, or ``simulation_error``), ``sampled`` (with a
    rate), each ``data["analysis"]`` holding the keys :data:`PART_KEYS` of the ``analyze --json``
    object; then ``final``: that whole object, cross-checked, from
    :func:`strongarm.analysis.quick.stages`.  Left out of it (null) are the intervals of the
    config's ``[analysis] gain`` (``exact``, ``small_gain.range``/``interval``, the amplification
    slope), and with ``unequal=False`` the stable square of independent delays: the page gets
    them on release (:func:`analysis`, in the background).  ``delay``: see :func:`strongarm.analysis.quick.stages` (the server runs :func:`side_parts`
    in two other processes meanwhile).  ``on_stability``: called with the
    :class:`~strongarm.analysis.exact.StabilityResult` once it exists, before the ``stability`` part
    is yielded (the server hands it to the run's process, :func:`side_parts`).  ``unequal``: see
    :func:`strongarm.analysis.quick.stages` (the server leaves the stable square of independent
    delays, two thirds of the delay study, to the ``analysis`` op on release).
    """
    from ..analysis.quick import stages
    from ..report.jsonout import analysis_to_json

    check_rate(rate_hz)
    sim_done = not with_sim or cfg.model.model == "quasipolynomial"
    for stage, a in stages(cfg, rate_hz, delay, unequal):
        if stage in ("sampled", "final") and not sim_done:
            sim_done = True
            try:
                yield "simulation", {"simulation": simulation(cfg)}
            except StrongarmError as e:
                yield "simulation", {"simulation_error": str(e)}
        if stage == "stability" and on_stability is not None:
            on_stability(a.stability)
        js = analysis_to_json(a)
        if stage == "final":
            yield "final", {"analysis": js}
            continue
        data = {"analysis": {k: js[k] for k in PART_KEYS[stage]}}
        if stage == "stability" and a.amplification is not None:
            data["amplification_curve"] = _curves(a.amplification.omega, {"ratio": a.amplification.ratio})
        if stage == "small_gain":
            sg = a.small_gain
            data["bound"] = _curves(sg.omega, {"lhs": sg.lhs, "rhs": sg.rhs}) | {"form": sg.form}
        yield stage, data


def side_parts(cfg, parts=("delay", "simulation"), stability=None, unequal: bool = True):
    """The parts of :func:`cheap_parts` that do not need its other results, for other processes:
    ``delay`` (``data["analysis"]["delay"]`` None without delays; ``unequal`` as in
    :func:`cheap_parts`) and ``simulation``, those of them named in ``parts``.  ``stability``: the
    config's :class:`~strongarm.analysis.exact.StabilityResult` if known (see :func:`simulation`)."""
    from ..analysis.quick import delay_part
    from ..config import build_system

    unknown = set(parts) - {"delay", "simulation"}
    if unknown:
        raise ConfigError(f"no such side part: {', '.join(sorted(unknown))}", "parts")
    if "delay" in parts:
        yield "delay", {"analysis": {"delay": delay_part(build_system(cfg), unequal)}}
    if "simulation" in parts and cfg.model.model != "quasipolynomial":
        try:
            yield "simulation", {"simulation": simulation(cfg, stability=stability)}
        except StrongarmError as e:
            yield "simulation", {"simulation_error": str(e)}


def cheap(cfg, rate_hz: float | None = None, with_sim: bool = True) -> dict:
    """The parts of :func:`cheap_parts` merged into one dict (``analysis`` the final object)."""
    out: dict = {}
    for part, data in cheap_parts(cfg, rate_hz, with_sim):
        out |= data
    return out


def design(cfg, options: list, progress=None) -> dict:
    """``strongarm design CONFIG --set ... OPTIONS --json`` for the page's design panel: the same
    parser, search and certificate as the CLI (the values on screen are the ``--set`` overrides)."""
    from ..cliutil import Parser as _Parser, UsageError as _UsageError
    from ..design import cli as design_cli

    opts = [str(o) for o in options]
    for o in opts:
        if o.startswith("-") and o.split("=")[0] not in DESIGN_OPTIONS:
            raise ConfigError(f"{o} is not a design option the designer runs (allowed: {', '.join(DESIGN_OPTIONS)})",
                              "design")
    if sum(o == "--tune" for o in opts) > LIMITS["design_tune"]:
        raise ConfigError(f"at most {LIMITS['design_tune']} --tune variables in the designer", "design")
    parser = _Parser(prog="strongarm")
    design_cli.add_parser(parser.add_subparsers(dest="command", parser_class=_Parser))
    sets = []
    for item in cfg.sets:
        k, v = item if not isinstance(item, str) else item.split("=", 1)
        sets += ["--set", f"{k}={v!r}" if isinstance(v, float) else f"{k}={v}"]
    try:
        args = parser.parse_args(["design", cfg.source, *(["--variant", cfg.variant] if cfg.variant else []),
                                  *sets, *opts, "--scheduler", "serial", "--json"])
    except _UsageError as e:
        raise ConfigError(e.message, e.field or "design") from None
    # serially: the design already runs in the server's background (daemonic) process, which may
    # start no pool of its own, and the page's cores are the user's
    if args.samples > LIMITS["design_samples"]:
        raise ConfigError(f"at most {LIMITS['design_samples']} in the designer, got {args.samples}", "--samples")
    if getattr(args, "rate", None) is not None and not args.rate <= LIMITS["rate_hz"]:
        raise ConfigError(f"at most {LIMITS['rate_hz']:g} in the designer, got {args.rate}", "--rate")
    prob, res, cert, pareto, notes = design_cli.design_from_args(
        args, progress, min(LIMITS["map_trace_points"], design_cli.MAP_POINTS))
    return design_cli.to_json(prob, res, cert, pareto, notes)


def cli_line(source: str, params: dict, base: dict, rate_hz: float | None = None, variant: str | None = None) -> str:
    """The ``strongarm analyze`` command that reproduces the page's design (``variant``: the
    config's variant the server was started with)."""
    import shlex

    check_rate(rate_hz)
    sets = [f"--set {k}={_num(v)}" for k, v in params.items() if base.get(k) != v]
    rate = [f"--rate {_num(rate_hz)}"] if rate_hz else []
    var = ["--variant", shlex.quote(variant)] if variant else []
    return " ".join(["strongarm", "analyze", shlex.quote(source)] + var + sets + rate)


def _num(v: float) -> str:
    return repr(float(v)) if not float(v).is_integer() else f"{float(v):.1f}"
