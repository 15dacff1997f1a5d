"""strongarm: design, verify and simulate the controllers of human strength amplifiers.

Commands: ``analyze | plot | simulate | delays | export-c | reproduce | examples | design |
identify | serve``.

Every error a user can cause exits with status 2 and one line on stderr
(``strongarm: error: <field>: <problem>``), never a traceback.  Output files
are never overwritten unless ``--force`` is given.  ``strongarm`` with no
arguments analyses the built-in Part II example and prints its report.
"""

from __future__ import annotations

import os

# The matrices here are small: BLAS threads only compete with the simulation kernel's own
# threads and processes.  (Set before numpy is first imported; an explicit setting wins.)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from .cliutil import Parser as _Parser
from .cliutil import UsageError as _UsageError
from .cliutil import figure_path
from .cliutil import outputs as _outputs
from .errors import ConfigError, StrongarmError

__all__ = ["main"]

DEFAULT_EXAMPLE = "kazerooni_part2"


class _options:
    """Re-raise errors about an API argument under the command-line option the user typed
    (``d1_max`` -> ``--d1-max``)."""

    def __init__(self, names: dict):
        self.names = names

    def __enter__(self):
        return self

    def __exit__(self, typ, e, tb):
        if isinstance(e, StrongarmError) and e.field in self.names:
            raise type(e)(e.message, self.names[e.field]) from None
        return False


_DELAY_OPTIONS = {"d1_max": "--d1-max", "d2_max": "--d2-max", "points_per_curve": "--points", "horizon_s": "--horizon"}
_SIM_OPTIONS = {"method": "--method", "initial": "simulation.initial"}


def _config_arg(p: argparse.ArgumentParser, optional: bool = False):
    p.add_argument(
        "config",
        nargs="?" if optional else None,
        default=None,
        help="a TOML config, or the name of a built-in example (see `strongarm examples`)",
    )
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value, e.g. --set controller.KA=77 or a list entry --set human.S_h.num[2]=80 "
                        "(repeatable; keys: docs/config.md)")
    p.add_argument("--variant", default=None, help="merge [variants.NAME] over the base config")


def _did_you_mean(name: str, known) -> str:
    """" (did you mean 'u_max'?)", or the known names when none is near."""
    import difflib

    near = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    return f" (did you mean {near[0]!r}?)" if near else f"; known: {', '.join(known)}"


def _label(cfg) -> str:
    return cfg.label


#: What each command needs of a config's model family (None: every family).  A
#: [quasipolynomial] config is only a characteristic function: no blocks to simulate,
#: export or draw a small-gain bound or an amplification of.
_BLOCKLESS_OK = {"analyze", "delays", ("plot", "rootlocus")}


def _load(args):
    from .config import load_config

    cfg = load_config(args.config or DEFAULT_EXAMPLE, args.sets, args.variant)
    args.loaded_config = cfg  # for the message of a numerical failure (main)
    what = (args.command, args.what) if args.command == "plot" else args.command
    if cfg.model.model == "quasipolynomial" and what not in _BLOCKLESS_OK:
        name = " ".join(what) if isinstance(what, tuple) else what
        raise ConfigError(f"a [quasipolynomial] config is only a characteristic function, with no blocks: "
                          f"`{name}` does not apply (analyze, delays and plot --what rootlocus do)", "model")
    return cfg


def _scheduler_arg(p: argparse.ArgumentParser):
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="where a batch or sweep runs: tcp://HOST:PORT (a Dask scheduler), cluster (an embedded "
                        "Dask LocalCluster, the default with the dask extra), local (process pool) or serial; "
                        "default $STRONGARM_SCHEDULER")


def _executor(args, tasks: int, default: str = "cluster"):
    """The executor of ``--scheduler`` for ``tasks`` tasks (see strongarm.executors)."""
    from .executors import make_executor

    return make_executor(args.scheduler, tasks=tasks, default=default)


def _notes(notes):
    """Print an executor's notes once, on stderr."""
    for n in notes:
        print(f"strongarm: note: {n}", file=sys.stderr)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="strongarm", description=__doc__.splitlines()[0])
    from . import __version__

    parser.add_argument("--version", action="version", version=f"strongarm {__version__}")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)

    a = sub.add_parser("analyze", help="stability, small-gain condition and amplification of a config")
    _config_arg(a, optional=True)
    a.add_argument("--gain", default=None, metavar="KEY",
                   help="parameter whose stable and small-gain intervals are computed (default [analysis] gain)")
    a.add_argument("--json", action="store_true", help="print one JSON object instead of the report")
    a.add_argument("--no-variants", action="store_true", help="do not analyse the config's variants")
    a.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help="also analyse the loop with the controller sampled at HZ (default: 1/[simulation] Ts if set)")

    p = sub.add_parser("plot", help="figures: small-gain bound, root locus, amplification")
    _config_arg(p)
    p.add_argument("--what", required=True, choices=["bound", "rootlocus", "amplification"])
    p.add_argument("--gain", default=None, metavar="KEY")
    p.add_argument("-o", "--output", required=True, metavar="FILE.png")
    p.add_argument("--force", action="store_true", help="overwrite the output file")

    m = sub.add_parser("simulate", help="time-domain simulation (delays, nonlinear loads, sampled control)")
    _config_arg(m)
    m.add_argument("--duration", type=float, default=None, help="seconds (default [simulation] duration)")
    m.add_argument("--dt", type=float, default=None, help="integration step, s (default 0.001)")
    m.add_argument("--input", default=None, metavar="SPEC",
                   help="the person's input (u_h or theta_vd), e.g. pulses:amp=3,width=2,period=4,count=2,rise=0.3")
    m.add_argument("--load", default=None, metavar="SPEC", help="external force f_ext added to the model's load")
    m.add_argument("--replay", default=None, metavar="FILE.csv", help="drive the model by a recorded f_eh (columns t, f_eh)")
    m.add_argument("--replay-column", default="f_eh")
    m.add_argument("--replay-time", default="t", help="time column of the replayed CSV (default t)")
    m.add_argument("--Ts", type=float, default=None, help="controller sample time, s (0: continuous)")
    m.add_argument("--method", choices=["rk4", "adaptive"], default=None)
    m.add_argument("-o", "--output", default=None, metavar="FILE.csv", help="write every signal to a CSV")
    m.add_argument("--png", default=None, metavar="FILE", help="plot the run")
    m.add_argument("--json", action="store_true", help="print the summary as JSON")
    m.add_argument("--force", action="store_true", help="overwrite output files")
    m.add_argument("--samples", type=int, default=None, metavar="N", help="batch: N parameter sets")
    m.add_argument("--spread", action="append", default=[], metavar="KEY=PCT%",
                   help="batch: spread a parameter, e.g. human.K=30%% or human.S_h.num[2]=30%% (uniform +-30%%; "
                        "repeatable)")
    m.add_argument("--seed", type=int, default=0, help="batch: random seed")
    _scheduler_arg(m)

    d = sub.add_parser("delays", help="stability under reflex delays: critical delay, switches, two-delay maps, sweeps")
    _config_arg(d)
    d.add_argument("--json", action="store_true", help="print one JSON object")
    d.add_argument("--horizon", type=float, default=None, metavar="S", help="list stability switches up to S seconds")
    d.add_argument("--map", action="store_true", help="two-delay crossing curves (d1, d2) -> CSV (-o) and figure (--png)")
    d.add_argument("--d1-max", type=float, default=None)
    d.add_argument("--d2-max", type=float, default=None)
    d.add_argument("--points", type=int, default=None, help="points per curve (default 500)")
    d.add_argument("--sweep", default=None, metavar="KEY=LO:HI:N",
                   help="critical delay against a parameter, e.g. controller.KA=50:200:151")
    d.add_argument("--maps", action="store_true", help="with --sweep: two-delay curves for each value (Gadi Fig. 5)")
    d.add_argument("-o", "--output", default=None, metavar="FILE.csv")
    d.add_argument("--png", default=None, metavar="FILE")
    d.add_argument("--force", action="store_true")
    _scheduler_arg(d)

    x = sub.add_parser(
        "export-c",
        help="write the designed controller as C for the runtime (header with coefficients and limits)",
        description=(
            "Write DIR/strongarm_design.h (the coefficients of the simulator's discretisation at HZ, the "
            "limits and supervisor values, each with its origin) and DIR/strongarm_design.c "
            "(strongarm_design_config() fills an sa_config_t). Compile with runtime/include, "
            "runtime/src/*.c and -ffp-contract=off. Values marked [envelope] come from the config's own "
            "simulated manoeuvre, not from the device: give the device's limits in the config's [runtime] "
            "table or with --rt, and review the header before use."
        ),
    )
    _config_arg(x)
    x.add_argument("--rate", type=float, default=1000.0, metavar="HZ", help="controller rate (default 1000)")
    x.add_argument("-o", "--output", required=True, metavar="DIR", help="output folder (created with any missing parents)")
    x.add_argument("--force", action="store_true", help="overwrite existing files")
    x.add_argument("--rt", action="append", default=[], metavar="FIELD=VALUE",
                   help="set an sa_config_t field, e.g. --rt u_max=600 (repeatable)")

    r = sub.add_parser("reproduce", help="write docs/reproduction.md and its figures from the seed papers")
    r.add_argument("-o", "--output", required=True, metavar="DIR")
    r.add_argument("--force", action="store_true", help="overwrite existing files in DIR")

    e = sub.add_parser("examples", help="list the built-in example configs, or print one")
    e.add_argument("name", nargs="?", default=None)
    from .design import cli as design_cli
    from .identify import cli as identify_cli
    from .serve import cli as serve_cli

    design_cli.add_parser(sub)
    identify_cli.add_parser(sub)
    serve_cli.add_parser(sub, _config_arg)
    return parser


def cmd_analyze(args) -> int:
    from .analysis import analyze
    from .report.jsonout import analysis_to_json
    from .report.text import format_analysis

    cfg = _load(args)
    if args.rate is not None and not (args.rate > 0 and np.isfinite(args.rate)):
        raise ConfigError(f"must be > 0, got {args.rate}", "--rate")
    with _options({"Ts": "--rate"} if args.rate is not None else {}):
        result = analyze(cfg, gain=args.gain, include_variants=not args.no_variants, rate_hz=args.rate)
    if args.json:
        print(json.dumps(analysis_to_json(result), indent=2))
    else:
        sys.stdout.write(format_analysis(result))
    return 0


def cmd_plot(args) -> int:
    from .report import figures

    out = figure_path(args.output, args.force, "-o")
    cfg = _load(args)
    figures.plot(cfg, args.what, out, gain=args.gain)
    print(f"wrote {out}")
    return 0


def cmd_simulate(args) -> int:
    from .report.jsonout import clean
    from .sim.run import simulate_config, write_csv

    out, png = _outputs(args)
    if args.samples is not None:
        for flag, given in (("--png", png), ("--replay", args.replay), ("--load", args.load),
                            ("--method", args.method if args.method not in (None, "rk4") else None)):
            if given is not None:
                raise ConfigError("is for a single run, not a batch (--samples)", flag)
    cfg = _load(args)
    if args.samples is not None:
        from .sim.batch import batch_tasks, run_batch

        with _executor(args, batch_tasks(cfg, args.samples, args.spread, args.seed, args.duration, args.dt,
                                          args.input, args.Ts)) as ex:  # its notes are in the summary
            res = run_batch(cfg, args.samples, args.spread, seed=args.seed, duration=args.duration, dt=args.dt,
                            input_spec=args.input, Ts=args.Ts, executor=ex, out=out, progress=_progress("batch"))
        if args.json:
            print(json.dumps(clean(res.summary), indent=2))
        else:
            sys.stdout.write(res.text())
        return 0
    if args.spread:
        raise ConfigError("--spread needs --samples N", "--spread")
    run = simulate_config(
        cfg, duration=args.duration, dt=args.dt, input_spec=args.input, load_spec=args.load,
        replay=args.replay, replay_column=args.replay_column, replay_time=args.replay_time, Ts=args.Ts,
        method=args.method,
    )
    if out is not None:
        write_csv(run, out)
    if png is not None:
        from .report.figures import config_label, plot_run, signal_units

        plot_run(run, png, config_label(cfg), units=signal_units(cfg))
    if args.json:
        print(json.dumps(clean(run.summary), indent=2))
    else:
        from .report.text import format_summary

        sys.stdout.write(format_summary(run.summary, _label(cfg)))
        for p in (out, png):
            if p is not None:
                print(f"wrote {p}")
    return 0


def _progress(total_label: str):
    """A tqdm bar on stderr for long sweeps (only on a terminal)."""
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    bar = {"b": None}

    def cb(done, total):
        if bar["b"] is None:
            bar["b"] = tqdm(total=total, desc=total_label, file=sys.stderr, leave=False)
        bar["b"].n = done
        bar["b"].refresh()
        if done >= total:
            bar["b"].close()

    return cb


def cmd_delays(args) -> int:
    from .analysis import delay_study as DS
    from .config import build_system
    from .report.jsonout import clean

    out, png = _outputs(args)
    if args.map and args.sweep:
        raise ConfigError("give --map or --sweep, not both", "--map")
    if not (args.map or args.sweep):
        for given, flag in ((out, "-o"), (png, "--png")):
            if given is not None:
                raise ConfigError("writes the curves of --map or --sweep; give one of them", flag)
    maps = args.map or (args.sweep and args.maps)
    for flag, given, ok in (("--maps", args.maps or None, bool(args.sweep)),
                            ("--d1-max", args.d1_max, maps), ("--d2-max", args.d2_max, maps),
                            ("--points", args.points, maps), ("--horizon", args.horizon, not (args.map or args.sweep)),
                            ("--scheduler", args.scheduler, bool(args.sweep))):
        if given is not None and not ok:
            need = {"--maps": "--sweep", "--horizon": "neither --map nor --sweep", "--scheduler": "--sweep"}.get(
                flag, "--map or --sweep --maps")
            raise ConfigError(f"has no effect here: it needs {need}", flag)
    cfg = _load(args)
    system = build_system(cfg)
    if args.map:
        if out is None and png is None:
            raise ConfigError("--map needs -o FILE.csv and/or --png FILE", "--map")
        m = DS.delay_map(system, args.d1_max, args.d2_max, args.points or 500)
        if out is not None:
            rows = m.rows()
            np.savetxt(out, rows, delimiter=",", header="curve,d1_s,d2_s,w_rad_s,n1,n2", comments="", fmt="%.10g")
        if png is not None:
            from .report.figures import plot_delay_map

            plot_delay_map(m, png, system)
        from .analysis.delays import stable_square

        sq = stable_square(m) if m.stable_at_origin else None
        frac = float(m.region.stable_mask(rows=400).mean()) if m.region is not None else None
        summary = {
            "curves": len(m.curves), "points": int(sum(len(c.points) for c in m.curves)),
            "crossing_set_rad_s": [list(iv) for iv in m.crossing_set_rad_s], "stable_at_origin": m.stable_at_origin,
            "box_s": [m.d1_max, m.d2_max],
            "stable_fraction_of_box": frac,
            "stable_square_s": None if sq is None else sq.d_s,
            "nearest_crossing_s": None if sq is None or sq.point_s is None else dict(zip(m.names, sq.point_s)),
            "notes": list(m.notes) + ([] if sq is None else list(sq.notes)),
        }
        if args.json:
            print(json.dumps(clean(summary), indent=2))
        else:
            print(f"{summary['curves']} crossing curve(s), {summary['points']} points, box d1 <= {m.d1_max:g} s, d2 <= {m.d2_max:g} s")
            if frac is not None:
                print(f"stable (no root in Re s > 0) on {100 * frac:.3g} % of the box, shaded from the root counts")
            if sq is not None and sq.d_s is not None:
                pt = ", ".join(f"{k} = {v:.6g}" for k, v in summary["nearest_crossing_s"].items())
                print(f"stable for every {m.names[0]}, {m.names[1]} <= {sq.d_s:.6g} s (nearest crossing {pt} s)")
            for p in (out, png):
                if p is not None:
                    print(f"wrote {p}")
        return 0
    if args.sweep:
        if out is None and png is None:
            raise ConfigError("--sweep needs -o FILE.csv and/or --png FILE", "--sweep")
        key, values = DS.parse_sweep(args.sweep)
        if args.maps:
            d1m = args.d1_max or 1.0
            d2m = args.d2_max or 0.5
            with _executor(args, len(values), "local") as ex:
                _notes(ex.notes)
                sw = DS.sweep_maps(cfg, key, values, d1m, d2m, args.points or 500, progress=_progress("two-delay maps"),
                                   executor=ex)
            if out is not None:
                parts = [np.column_stack([np.full(len(r), v), r]) for v, mp in zip(sw.values, sw.maps) for r in [mp.rows()]]
                np.savetxt(out, np.vstack(parts), delimiter=",", header=f"{key},curve,d1_s,d2_s,w_rad_s,n1,n2",
                           comments="", fmt="%.10g")
            if png is not None:
                from .report.figures import plot_map_sweep

                plot_map_sweep(sw, key, png)
        else:
            with _executor(args, len(values), "local") as ex:
                _notes(ex.notes)
                sw = DS.sweep_critical(cfg, key, values, progress=_progress("critical delay"), executor=ex)
            if out is not None:
                np.savetxt(out, np.column_stack([sw.values, sw.critical_delay_s, sw.crossing_frequency_rad_s]),
                           delimiter=",", header=f"{key},critical_delay_s,crossing_frequency_rad_s", comments="", fmt="%.10g")
            if png is not None:
                from .report.figures import plot_critical_sweep

                plot_critical_sweep(sw, key, png)
        for p in (out, png):
            if p is not None:
                print(f"wrote {p}")
        return 0
    st = DS.delay_study(system, horizon_s=args.horizon)
    d = st.to_json()
    if args.json:
        print(json.dumps(clean(d), indent=2))
    else:
        from .report.text import format_delays

        sys.stdout.write(format_delays(d, _label(cfg)))
    return 0


def cmd_export_c(args) -> int:
    from .config import parse_set
    from .export import export_c

    from .runtime import CONFIG_DOUBLES, CONFIG_INTS

    known = sorted(set(CONFIG_DOUBLES) | {n for n, _ in CONFIG_INTS})
    overrides = {}
    for item in args.rt:  # the options' syntax and names before any file is read
        k, v = parse_set(item, "--rt")
        if k in overrides:
            raise ConfigError("given more than once", f"--rt {k}")
        if k not in known:
            raise ConfigError(f"unknown sa_config_t field{_did_you_mean(k, known)}", f"--rt {k}")
        overrides[k] = v
    cfg = _load(args)
    try:
        written = export_c(cfg, args.rate, args.output, force=args.force, overrides=overrides)
    except StrongarmError as e:
        if e.field in overrides:  # name the option the value came from
            raise type(e)(e.message, f"--rt {e.field}") from None
        if overrides and e.field is not None:  # a field the user did not set, checked against one they did
            given = ", ".join(f"--rt {k}={v}" for k, v in overrides.items())
            raise type(e)(f"{e.message} (with {given})", e.field) from None
        raise
    for p in written:
        print(f"wrote {p}")
    return 0


def cmd_reproduce(args) -> int:
    from .report.reproduce import write_reproduction

    d = Path(args.output)
    if d.exists() and not d.is_dir():
        raise ConfigError(f"{d} exists and is not a folder", "-o")
    d.mkdir(parents=True, exist_ok=True)
    written = write_reproduction(d, force=args.force)
    for w in written:
        print(f"wrote {w}")
    return 0


def cmd_examples(args) -> int:
    from .config import example_names, example_path

    if args.name is None:
        for n in example_names():
            print(n)
        return 0
    sys.stdout.write(example_path(args.name).read_text())
    return 0


def _run_design(args) -> int:
    from .design import cli as design_cli

    return design_cli.run(args)


def _run_identify(args) -> int:
    from .identify import cli as identify_cli

    return identify_cli.run(args)


def cmd_serve(args) -> int:
    from .serve import cli as serve_cli

    return serve_cli.run(args, DEFAULT_EXAMPLE)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    with warnings.catch_warnings(), np.errstate(all="warn", under="ignore"):  # numpy's default, whoever calls
        if not os.environ.get("STRONGARM_DEBUG"):
            # overflow warnings from extreme parameters would break "one line on stderr"; the
            # results carry their own notes, and an unusable result raises
            warnings.simplefilter("ignore", RuntimeWarning)
        return _main(argv)


def _main(argv) -> int:
    parser = build_parser()
    args = None
    try:
        if not argv:
            argv = ["analyze"]
        args = parser.parse_args(argv)
        if args.command is None:
            args = parser.parse_args(["analyze"] + argv)
        handler = {
            "analyze": cmd_analyze,
            "plot": cmd_plot,
            "simulate": cmd_simulate,
            "delays": cmd_delays,
            "export-c": cmd_export_c,
            "reproduce": cmd_reproduce,
            "examples": cmd_examples,
            "identify": _run_identify,
            "design": _run_design,
            "serve": cmd_serve,
        }[args.command]
        with _options({"delays": _DELAY_OPTIONS, "simulate": _SIM_OPTIONS}.get(args.command, {})):
            return handler(args)
    except _UsageError as e:
        print(f"strongarm: error: {e} (see {e.prog} --help)", file=sys.stderr)
        return 2
    except StrongarmError as e:
        cfg = getattr(args, "loaded_config", None) if args is not None else None
        key = cfg.key_of(e.field) if cfg is not None else e.field
        print(f"strongarm: error: {e if key == e.field else f'{key}: {e.message}'}", file=sys.stderr)
        return 2
    except (np.linalg.LinAlgError, OverflowError, FloatingPointError) as e:
        # extreme parameter values (e.g. --set human.E=1e300) overflow the numerics
        if os.environ.get("STRONGARM_DEBUG"):
            raise
        hint, field = "are the parameters in a physical range?", ""
        cfg = getattr(args, "loaded_config", None) if args is not None else None
        if cfg is not None:
            from .config import extreme_hint

            blame = extreme_hint(cfg.model)
            if blame is not None:
                field, hint = f"{blame[0]}: ", blame[1]
        print(f"strongarm: error: {field}numerical failure ({type(e).__name__}: {e}); {hint}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("strongarm: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except OSError as e:  # a file that cannot be written or read where its folder exists (/proc, a full disk)
        if os.environ.get("STRONGARM_DEBUG"):
            raise
        where = e.filename if e.filename is not None else "file"
        print(f"strongarm: error: {where}: cannot be written or read ({e.strerror or e})", file=sys.stderr)
        return 2
    except Exception as e:  # a bug: still one line, unless debugging
        if os.environ.get("STRONGARM_DEBUG"):
            raise
        print(f"strongarm: internal error (please report; STRONGARM_DEBUG=1 shows the traceback): "
              f"{type(e).__name__}: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
