"""``strongarm design``: the command line of the robust design (see :mod:`strongarm.design`).

``add_parser(subparsers)`` declares the command; ``run(args) -> int`` runs it.
Bad requests raise the project's errors (one line, exit 2 from the CLI's main).
"""

from __future__ import annotations

import json
import math
import sys

from ..errors import ConfigError

__all__ = ["add_parser", "run", "design_from_args", "to_json"]

HELP = "robust design: the most amplification stable for every person, delay and sample rate, with a certificate"


def add_parser(sub) -> None:
    p = sub.add_parser("design", help=HELP, description=HELP)
    p.add_argument("config", nargs="?", default=None,
                   help="a TOML config, or the name of a built-in example (see `strongarm examples`)")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value before designing (repeatable)")
    p.add_argument("--variant", default=None, help="merge [variants.NAME] over the base config")
    p.add_argument("--tune", action="append", default=[], metavar="KEY=LO:HI",
                   help="a design variable and its bounds, e.g. compensator.Kh=1:200 (repeatable, at least one)")
    p.add_argument("--human", action="append", default=[], metavar="KEY=LO:HI|KEY=-P%:+P%",
                   help="an uncertain parameter of the person (or load, environment), e.g. human.K=-50%%:+50%%")
    p.add_argument("--people", default=None, metavar="FILE.csv", help="a table of people, columns named as config keys")
    p.add_argument("--objective", default="static", metavar="static|band:W|load_share|delay_margin",
                   help="what to maximise in the worst case (default static |f_en/f_eh|); delay_margin: the "
                        "equal-delay critical delay, with --amplification A fixing the amplification")
    p.add_argument("--amplification", type=float, default=None, metavar="A",
                   help="require static |f_en/f_eh| >= A for every person (with --objective delay_margin)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--delay-margin", type=float, default=None, metavar="D",
                   help="stable for equal reflex delays d1 = d2 up to D seconds")
    g.add_argument("--delay-box", default=None, metavar="D1,D2", help="stable for every (d1, d2) in [0,D1]x[0,D2] s")
    p.add_argument("--rate", type=float, default=None, metavar="HZ", help="the sampled loop at HZ must be stable")
    p.add_argument("--discretization", choices=["zoh", "tustin"], default=None,
                   help="of the sampled controller (default [simulation] discretization)")
    p.add_argument("--compute-delay", action="store_true", help="with --rate: one-sample computation delay")
    p.add_argument("--abscissa", type=float, default=0.0, metavar="SIGMA",
                   help="spectral abscissa at most -SIGMA (1/s) for every person (default 0: stability); with --rate also the sampled loop, |z| <= exp(-SIGMA Ts)")
    p.add_argument("--small-gain", action="store_true", help="require the small-gain condition (Part I eqs 29-36)")
    p.add_argument("--limits", action="store_true",
                   help="command peak and rate within [simulation.limits] during the config's manoeuvre")
    p.add_argument("--pareto", type=int, default=None, metavar="N",
                   help="with --delay-margin D: the front over N delay margins from D/2 to 3D/2")
    p.add_argument("--pareto-spread", type=int, default=None, metavar="N",
                   help="the front against the human spread: the --human box shrunk about the configured person "
                        "by 1, (N-1)/N, ..., 1/N")
    p.add_argument("--seed", type=int, default=0, help="seed of the search and the adversary (default 0)")
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="where the candidate designs and the adversary's people are evaluated: tcp://HOST:PORT "
                        "(a Dask scheduler), cluster (an embedded Dask LocalCluster), local (process pool, the "
                        "default) or serial; default $STRONGARM_SCHEDULER. The design is the same on every one")
    p.add_argument("--samples", type=int, default=64, metavar="N", help="people simulated in the re-verification")
    p.add_argument("-o", "--output", default=None, metavar="FILE.toml", help="write the designed config")
    p.add_argument("--png", default=None, metavar="FILE", help="figure: the Pareto front, or the margins")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--force", action="store_true", help="overwrite output files")


def _num(v, field: str, positive: bool = True) -> float:
    if v is None or not math.isfinite(v) or (positive and not v > 0) or (not positive and v < 0):
        raise ConfigError(f"must be a {'positive' if positive else 'non-negative'} finite number, got {v}", field)
    return float(v)


#: The most people one re-verification simulates, and points one Pareto front searches.
MAX_SAMPLES = 100_000
MAX_FRONT = 200
#: The most points one two-delay map of ``--delay-box`` may trace (about 1 s; a design traces one
#: per evaluation): a box whose map would hold more is refused before the search.
MAP_POINTS = 300_000


def design_from_args(args, progress=None, map_points: int | None = None):
    """Parse and check a request, search, certify: ``(problem, result, certificate, pareto, notes)``.
    ``map_points``: the most points one two-delay map of ``--delay-box`` may trace (None:
    :data:`MAP_POINTS`; the designer passes its smaller one)."""
    from ..config import load_config
    from .builder import Builder
    from .certificate import certify
    from .objectives import parse_objective
    from .requirements import AmplificationFloor, DelayBox, DelayMargin, Limits, Sampled, SmallGain, Stability
    from .search import Problem, nominal_person, robust_search
    from .uncertainty import UncertaintySet, load_people, parse_human
    from .variables import parse_tune

    if not args.tune:
        raise ConfigError("give at least one design variable, e.g. --tune compensator.Kh=1:200", "--tune")
    if isinstance(args.seed, bool) or not 0 <= args.seed < 2**32:
        raise ConfigError(f"must be an integer from 0 to 2^32 - 1, got {args.seed}", "--seed")
    if not 1 <= args.samples <= MAX_SAMPLES:
        raise ConfigError(f"must be an integer from 1 to {MAX_SAMPLES}, got {args.samples}", "--samples")
    for opt, n in (("--pareto", args.pareto), ("--pareto-spread", args.pareto_spread)):
        if n is not None and n > MAX_FRONT:
            raise ConfigError(f"at most {MAX_FRONT} points (each is a whole search), got {n}", opt)
    _num(args.abscissa, "--abscissa", positive=False)
    if args.compute_delay and args.rate is None:
        raise ConfigError("needs --rate HZ", "--compute-delay")
    if args.discretization and args.rate is None:
        raise ConfigError("needs --rate HZ", "--discretization")
    if args.pareto is not None and (args.delay_margin is None or args.pareto < 2):
        raise ConfigError("needs --delay-margin D and N >= 2", "--pareto")
    if args.pareto_spread is not None and (not args.human or args.pareto_spread < 2):
        raise ConfigError("needs a --human box and N >= 2", "--pareto-spread")
    cfg = load_config(args.config or "kazerooni_part2", args.sets, args.variant)
    if cfg.model.model == "quasipolynomial":
        raise ConfigError("a [quasipolynomial] config has no blocks to design or amplification to maximise", "CONFIG")
    variables = [parse_tune(t, cfg) for t in args.tune]
    keys = [v.key for v in variables]
    for k in keys:
        if keys.count(k) > 1:
            raise ConfigError("given more than once", f"--tune {k}")
    box = [parse_human(h, cfg) for h in args.human]
    bk = [i.key for i in box]
    for k in bk:
        if bk.count(k) > 1:
            raise ConfigError("given more than once", f"--human {k}")
        if k in keys:
            raise ConfigError("is both a design variable (--tune) and uncertain (--human)", f"--human {k}")
    people = load_people(args.people, cfg) if args.people else []
    for p in people[:1]:
        for k in p:
            if k in keys:
                raise ConfigError(f"column {k} is a design variable (--tune)", "--people")
    uset = UncertaintySet(tuple(box), tuple(people))
    b = Builder(cfg)
    objective = parse_objective(args.objective, b)
    reqs = [Stability(b, sigma_min=float(args.abscissa))]
    if args.delay_margin is not None:
        reqs.append(DelayMargin(b, D=_num(args.delay_margin, "--delay-margin")))
    if args.delay_box is not None:
        parts = args.delay_box.split(",")
        if len(parts) != 2:
            raise ConfigError(f"expected D1,D2 in seconds, got {args.delay_box!r}", "--delay-box")
        try:
            D1, D2 = (float(x) for x in parts)
        except ValueError:
            raise ConfigError(f"expected D1,D2 in seconds, got {args.delay_box!r}", "--delay-box") from None
        reqs.append(DelayBox(b, D1=_num(D1, "--delay-box"), D2=_num(D2, "--delay-box"), max_points=map_points or MAP_POINTS))
    if args.rate is not None:
        sm = cfg.model.simulation
        reqs.append(Sampled(b, rate_hz=_num(args.rate, "--rate"), discretization=args.discretization or sm.discretization,
                            prewarp_rad_s=sm.prewarp_rad_s, computation_delay=bool(args.compute_delay),
                            sigma_min=float(args.abscissa)))
    if args.amplification is not None:
        reqs.insert(1, AmplificationFloor(b, A=_num(args.amplification, "--amplification")))
    elif objective.kind == "delay_margin":
        raise ConfigError("maximising the delay margin needs a fixed amplification: give --amplification A",
                          "--objective")
    if objective.kind == "delay_margin" and args.delay_margin is not None:
        raise ConfigError("a delay margin is the objective here; drop --delay-margin", "--delay-margin")
    if args.small_gain:
        reqs.append(SmallGain(b))
    if args.limits:
        reqs.append(Limits(b))
    from .variables import configured_value

    start = {v.key: min(v.hi, max(v.lo, configured_value(cfg, v.key))) for v in variables}
    nominal = nominal_person(uset, cfg, uset.rows()[0])
    # refuse requests that cannot apply before searching (one line naming the option)
    objective.check(start, nominal)
    for r in reqs:
        r.check(start, nominal)
    from ..executors import make_executor

    # one task per candidate design (20-100 ms of analyses each): starting a Dask cluster (1-10 s)
    # is worth it only when asked for, so the default is the process pool
    with make_executor(getattr(args, "scheduler", None), default="local") as ex:
        prob = Problem(b, variables, uset, objective, reqs, seed=int(args.seed), progress=progress, executor=ex)
        pareto = None
        notes = list(ex.notes) or [f"the candidate designs and the adversary's people were evaluated on {ex.name} "
                                   f"({ex.workers} worker(s)); the design is the same on every executor"]
        delay_keys = [k for k in uset.keys if k.split(".")[-1] in ("d1", "d2")]
        if delay_keys and any(isinstance(r, (DelayMargin, DelayBox)) for r in reqs):
            notes.append(f"the delay requirements vary the reflex delays themselves; the uncertain "
                         f"{', '.join(delay_keys)} count only in the stability requirement")
        if args.pareto:
            from .pareto import pareto_front

            pareto, pnotes = pareto_front(prob, start, float(args.delay_margin), int(args.pareto),
                                          verify_samples=min(args.samples, 32))
            notes += pnotes
        if args.pareto_spread:
            from .pareto import spread_front

            spread, snotes = spread_front(prob, start, int(args.pareto_spread), verify_samples=min(args.samples, 32))
            notes += snotes
            prob.spread_front = spread
        res = robust_search(prob, start)
        cert = certify(prob, res.design, verify_samples=args.samples, notes=res.notes)
    prob.executor = None
    return prob, res, cert, pareto, notes


def to_json(prob, res, cert, pareto=None, notes=()) -> dict:
    """The documented JSON object (design, objective, worst_person, requirements, verified, notes, pareto)."""
    from ..report.jsonout import clean

    d = {
        "design": dict(cert.design),
        "objective": dict(cert.objective),
        "worst_person": dict(cert.worst_person),
        "requirements": [dict(name=r.name, holds=r.holds, margin=r.margin, unit=r.unit, method=r.method,
                              evaluation_method=r.evaluation_method, worst_person=r.worst_person, where=r.where,
                              evaluations=r.evaluations, tolerance=r.tolerance, description=r.description)
                         for r in cert.requirements],
        "verified": ({"spectral": cert.verified.spectral, "simulated": cert.verified.simulated}
                     if cert.verified else None),
        "search": {"rounds": res.rounds, "converged": res.converged, "evaluations": res.evaluations,
                   "active_people": len(res.active), "variables": [dict(key=v.key, lo=v.lo, hi=v.hi, log=v.log)
                                                                 for v in prob.variables]},
        "seed": cert.seed,
        "tolerances": cert.tolerances,
        "versions": cert.versions,
        "notes": list(cert.notes) + list(notes),
    }
    if pareto is not None:
        d["pareto"] = [{"delay_margin_s": p.delay_margin_s, "objective": p.objective, "design": p.design,
                        "holds": p.certificate.holds,
                        "verified": {"spectral": p.certificate.verified.spectral,
                                     "simulated": p.certificate.verified.simulated} if p.certificate.verified else None}
                       for p in pareto]
    spread = getattr(prob, "spread_front", None)
    if spread is not None:
        d["pareto_spread"] = [{"scale": p.scale, "box": {i.key: [i.lo, i.hi] for i in p.box}, "objective": p.objective,
                               "design": p.design, "holds": p.certificate.holds,
                               "verified": {"spectral": p.certificate.verified.spectral,
                                            "simulated": p.certificate.verified.simulated}
                               if p.certificate.verified else None} for p in spread]
    return clean(d)


def _text(d: dict) -> str:
    def fmt(p):
        return ", ".join(f"{k} = {v:.6g}" for k, v in p.items()) or "nominal"

    L = ["strongarm design", "  design:     " + fmt(d["design"]),
         f"  objective:  {d['objective']['kind']} = {d['objective']['value']:.6g} ({d['objective']['unit']}, worst case, "
         f"{d['objective']['method']})", "  worst person for the objective: " + fmt(d["worst_person"]), "  requirements:"]
    for r in d["requirements"]:
        where = "" if r["where"] == "nominal" else f"; worst at {r['where']}: {fmt(r['worst_person'])}"
        L.append(f"    [{'holds' if r['holds'] else 'FAILS'}] {r['name']}: margin {r['margin']:.6g} {r['unit']} "
                 f"({r['method']}{where})")
    v = d.get("verified")
    if v:
        L.append(f"  re-verified: spectral {v['spectral']['unstable']} unstable of {v['spectral']['people']} people; "
                 f"simulated {v['simulated']['unstable']} unstable of {v['simulated']['samples']}")
    if "pareto" in d:
        L.append("  Pareto front (delay margin -> objective):")
        for p in d["pareto"]:
            L.append(f"    {p['delay_margin_s']:.6g} s -> {p['objective']:.6g}  ({fmt(p['design'])})")
    if "pareto_spread" in d:
        L.append("  Pareto front (box scale -> objective):")
        for p in d["pareto_spread"]:
            L.append(f"    {p['scale']:.4g} -> {p['objective']:.6g}  ({fmt(p['design'])})")
    s = d["search"]
    L.append(f"  search: {s['rounds']} round(s), {s['evaluations']} evaluations, {s['active_people']} active people, "
             f"seed {d['seed']}")
    for n in d["notes"]:
        L.append(f"  note: {n}")
    return "\n".join(L) + "\n"


def _progress():
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    bar = {"b": None}

    def cb(done, total):
        if bar["b"] is None:
            bar["b"] = tqdm(total=total, desc="design", file=sys.stderr, leave=False)
        bar["b"].n = min(done, total)
        bar["b"].refresh()

    cb.bar = bar
    return cb


def _figure(d: dict, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    if d.get("pareto"):
        x = [p["delay_margin_s"] for p in d["pareto"]]
        y = [p["objective"] for p in d["pareto"]]
        ax.plot(x, y, "o-")
        ax.set_xlabel("required delay margin D (s)")
        ax.set_ylabel(f"worst-case {d['objective']['kind']}")
        ax.set_title("Pareto front: amplification against delay margin")
    else:
        names = [r["name"] for r in d["requirements"]]
        ax.barh(names, [r["margin"] for r in d["requirements"]])
        ax.axvline(0, color="k", lw=0.8)
        ax.set_xlabel("margin at the worst person (units per requirement)")
        ax.set_title("requirements of the design")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def run(args) -> int:
    """Run ``strongarm design``; returns the exit status."""
    from ..cliutil import outputs as _outputs
    from .output import write_config

    out, png = _outputs(args)
    if out is not None and out.suffix.lower() != ".toml":
        raise ConfigError("the designed config must end in .toml", "-o")
    cb = _progress()
    try:
        prob, res, cert, pareto, notes = design_from_args(args, cb)
    finally:
        if cb is not None and cb.bar["b"] is not None:
            cb.bar["b"].close()
    if not cert.holds:
        from .search import InfeasibleError

        bad = next(r for r in cert.requirements if not r.holds)
        who = ", ".join(f"{k} = {v:.6g}" for k, v in bad.worst_person.items())
        raise InfeasibleError(f"the best design found fails {bad.name} for a person of the set: margin "
                              f"{bad.margin:.6g} {bad.unit} at {who or 'the nominal person'}", "--tune")
    d = to_json(prob, res, cert, pareto, notes)
    if out is not None:
        header = (f"Designed by strongarm design (seed {cert.seed}) from {prob.builder.cfg.source}\n"
                  + "".join(f"{k} = {v!r}\n" for k, v in cert.design.items())
                  + f"worst-case objective {cert.objective['kind']} = {cert.objective['value']:.6g}; requirements: "
                  + "; ".join(f"{r.name} {'holds' if r.holds else 'FAILS'} ({r.method})" for r in cert.requirements)
                  + "\nthe base config's [variants] are left out")
        write_config(out, prob.builder.cfg, cert.design, header)
    if png is not None:
        _figure(d, png)
    if args.json:
        print(json.dumps(d, indent=2))
    else:
        sys.stdout.write(_text(d))
        for p in (out, png):
            if p is not None:
                print(f"wrote {p}")
    return 0
