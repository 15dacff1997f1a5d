"""``strongarm identify``: fit a model to recordings and write it as a config.

``strongarm identify DATA.csv [DATA2.csv ...] --model MODEL [options]``; see
docs/cli.md.  This module only parses, calls the identification API and
presents its results; errors are :class:`~strongarm.errors.StrongarmError` and
the main CLI prints them as one line with exit status 2.
"""

from __future__ import annotations

import json
import math

import numpy as np

from ..errors import InputError

__all__ = ["add_parser", "run", "identify_one", "result_to_json"]

#: default time-series columns (input, output, sign) of each model: the response is sign * output / input
_COLUMNS = {
    "human": ("y_e", "f_eh", -1.0),  # S_h = -f_eh / y_e (Part I eq. 3)
    "actuator": ("i", "v_e", 1.0),
    "actuator.G_d": ("f_l", "v_e", 1.0),  # v_e per external torque f l (lbf in)
    "primary_loop": ("u_e", "y_e", 1.0),
    "primary_loop.S_en": ("f_en", "y_e", 1.0),
    "tf": ("u", "y", 1.0),
}


def add_parser(subparsers):
    """Register ``identify`` on the main parser's subparsers."""
    p = subparsers.add_parser("identify", help="fit a model (human arm, actuator, primary loop, tf) to recordings")
    p.add_argument("data", nargs="+", metavar="DATA.csv",
                   help="frequency response (w_rad_s|f_hz, re,im|mag,phase_deg[, coherence|std]) or time series (t, ...)")
    p.add_argument("--model", required=True,
                   help="human.impedance | human.flesh_muscle | human.servo_reflex | actuator | actuator.G_d | primary_loop | "
                        "primary_loop.S_en | tf:NZ/NP")
    p.add_argument("--delay", action="store_true", help="fit a pure delay (human.impedance, tf:)")
    p.add_argument("--delay-max", type=float, default=0.2, metavar="S", help="upper bound of fitted delays (default 0.2 s)")
    p.add_argument("--columns", action="append", default=[], metavar="NAME=COLUMN",
                   help="rename columns: re=real, w_rad_s=omega, input=y, output=F (repeatable or comma-separated)")
    p.add_argument("--instrument", default=None, metavar="COL",
                   help="time series in closed loop: the injected perturbation, for Z = S_rf / S_ry")
    p.add_argument("--fix", action="append", default=[], metavar="KEY=V", help="hold a parameter, e.g. --fix la=0.35")
    p.add_argument("--into", default=None, metavar="CONFIG", help="config whose block is replaced by the fit (with -o)")
    p.add_argument("-o", "--output", default=None, metavar="FILE", help="write the fitted config here (needs --into)")
    p.add_argument("--people-out", default=None, metavar="FILE", help="several DATA files: write the people table (CSV)")
    p.add_argument("--png", default=None, metavar="FILE", help="figure: Bode overlay (and time-domain comparison)")
    p.add_argument("--json", action="store_true", help="print JSON instead of the report")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    p.add_argument("--residual", default="complex", choices=["complex", "log"], help="complex (default) or log-magnitude/phase")
    p.add_argument("--starts", type=int, default=4, metavar="N", help="starts of the multi-start fit (default 4)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random starts and the bootstrap")
    p.add_argument("--min-coherence", type=float, default=0.5, metavar="G2",
                   help="drop bins whose coherence is below this (default 0.5)")
    p.add_argument("--band", default=None, metavar="LO:HI", help="fit only bins in [LO, HI] rad/s")
    p.add_argument("--segment", type=int, default=None, metavar="N", help="time series: samples per Welch segment")
    p.add_argument("--overlap", type=int, default=None, metavar="N", help="time series: samples of overlap (default N/2)")
    p.add_argument("--window", default="hann", help="time series: Welch window (hann; boxcar for periodic excitation)")
    p.add_argument("--bootstrap", default="auto", metavar="N|auto|0",
                   help="intervals by resampling segments (time series): N refits; auto = 100 when parameters "
                        "correlate beyond 0.95; 0 = never")
    p.add_argument("--profile", default="auto", choices=["auto", "always", "never"],
                   help="profile-likelihood intervals: auto (default) checks every linearised interval and "
                        "profiles the doubtful ones; always profiles every free parameter; never keeps the "
                        "Jacobian ones")
    p.add_argument("--select-order", action="store_true",
                   help="tf:NZ/NP: fit every order up to NP poles and choose by BIC (reports the table)")
    p.add_argument("--time-domain", action="store_true",
                   help="time series: refine the spectral fit by an output-error fit on the samples (tf: open loop, "
                        "or any block simulated in the --into config)")
    p.add_argument("--load-col", default="r", metavar="COL",
                   help="--time-domain with --into: the recorded load driving the simulation (default r)")
    p.add_argument("--hold", default="foh", choices=["foh", "zoh"],
                   help="--time-domain, tf: open loop: the input between samples (default foh)")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override a value of the --into config")
    p.add_argument("--variant", default=None, help="variant of the --into config")
    return p


def _parse_fix(items) -> dict:
    out = {}
    for item in items:
        k, sep, v = item.partition("=")
        k = k.strip()
        if not sep or not k:
            raise InputError(f"expected KEY=VALUE, got {item!r}", "--fix")
        if "." in k:
            k = k.split(".")[-1]  # human.la -> la
        try:
            out[k] = float(v)
        except ValueError:
            raise InputError(f"must be a number, got {v.strip()!r}", f"--fix {k}") from None
        if not math.isfinite(out[k]):
            raise InputError(f"must be finite, got {v.strip()!r}", f"--fix {k}")
    return out


def _parse_band(text):
    if text is None:
        return None
    lo, sep, hi = text.partition(":")
    try:
        lo, hi = float(lo), float(hi)
    except ValueError:
        raise InputError(f"expected LO:HI in rad/s, got {text!r}", "--band") from None
    if not sep or not (0 <= lo < hi) or not math.isfinite(hi):
        raise InputError(f"expected 0 <= LO < HI, got {text!r}", "--band")
    return lo, hi


def _columns_for(model_name: str):
    if model_name.startswith("tf:"):
        return _COLUMNS["tf"]
    if model_name.startswith("human."):
        return _COLUMNS["human"]
    return _COLUMNS[model_name]


def identify_one(path, args, cfg=None, fixed=None):
    """Load one recording and fit it: ``(FitResult, extras)`` where extras holds the comparison,
    the order selection and the time data (for figures)."""
    from .bootstrap import apply_bootstrap, bootstrap
    from .compare import compare
    from .data import FrequencyData, TimeData, load_data, parse_columns
    from .fit import fit
    from .models import make_model, parse_tf_order
    from .order import overfit_reasons, select_order
    from .spectra import frf_from_time

    columns = parse_columns(args.columns)
    data = load_data(path, columns)
    extras: dict = {"time": None, "comparison": None, "selection": None}
    name = args.model
    if name.startswith("tf:"):
        parse_tf_order(name)
    elif name not in ("human.impedance", "human.flesh_muscle", "human.servo_reflex", "actuator", "actuator.G_d",
                      "primary_loop",
                      "primary_loop.S_en"):
        make_model(name)  # raises the unknown-model error
    n_samples = None
    if isinstance(data, TimeData):
        inp, out, sign = _columns_for(name)
        inp, out = columns.get("input", inp), columns.get("output", out)
        freq = frf_from_time(data, inp, out, instrument=args.instrument, nperseg=args.segment,
                             noverlap=args.overlap, window=args.window, sign=sign)
        extras["time"] = (data, inp, out, sign)
        n_samples = data.n_samples
    else:
        if args.instrument is not None:
            raise InputError("applies to time series; the data are a frequency response", "--instrument")
        for opt, v in (("--segment", args.segment), ("--overlap", args.overlap)):
            if v is not None:
                raise InputError("applies to time series; the data are a frequency response", opt)
        freq = data
    notes_pre = []
    if freq.n_bins == 0 or (freq.coherence is not None and not np.any(np.isfinite(freq.coherence))):
        raise InputError(f"{freq.source}: no usable frequency bin (the columns' spectra overflow or vanish: are the "
                         "values in a physical range?)", "DATA")
    band = _parse_band(args.band)
    if band is not None:
        m = (freq.w >= band[0]) & (freq.w <= band[1])
        if not m.any():
            raise InputError(f"no bins of {freq.source} in {band[0]:g}..{band[1]:g} rad/s", "--band")
        freq = freq.subset(m)
    if not (0.0 <= args.min_coherence < 1.0):
        raise InputError(f"must be in [0, 1), got {args.min_coherence:g}", "--min-coherence")
    if freq.coherence is not None:
        keep = freq.coherence >= args.min_coherence
        if not keep.any():
            raise InputError(f"{freq.source}: coherence below {args.min_coherence:g} in every bin (max "
                             f"{freq.coherence.max():.3g}): the output is not explained by the input; excite more "
                             "or lower --min-coherence", "DATA")
        if (~keep).any():
            notes_pre.append(f"{int((~keep).sum())} of {freq.n_bins} bins dropped for coherence below "
                             f"{args.min_coherence:g}")
        freq = freq.subset(keep)
    if freq.n_bins < 3:
        raise InputError(f"{freq.source}: too short: {freq.n_bins} usable frequency bins", "DATA")
    if np.any(freq.H == 0) or not np.all(np.isfinite(freq.H)):
        raise InputError(f"{freq.source}: the response is zero or non-finite at some bins", "DATA")
    freq = FrequencyData(freq.w, freq.H, freq.coherence, freq.std, freq.source, freq.n_avg, freq.segments,
                         tuple(freq.notes) + tuple(notes_pre))
    fixed = dict(fixed or {})
    if name == "human.servo_reflex" and "la" not in fixed and cfg is not None \
            and getattr(cfg.model.human, "type", None) == "servo_reflex":
        fixed["la"] = cfg.model.human.la  # the arm length of the config (measured, not identifiable)
    holdout = _holdout_split(extras["time"], freq, args) if name.startswith("tf:") else None
    if name.startswith("tf:") and args.select_order:
        nz, npl = parse_tf_order(name)
        est, val = holdout if holdout is not None else (freq, None)
        sel = select_order(est, npl, delay=args.delay, delay_max=args.delay_max, validation=val, max_nz=nz,
                           seed=args.seed)
        extras["selection"] = sel
        name = f"tf:{sel.chosen[0]}/{sel.chosen[1]}"
    model = make_model(name, freq, delay=args.delay, delay_max=args.delay_max, cfg=cfg)
    # --time-domain replaces the spectral fit's intervals by its own: no profile of the spectral fit then
    prof_mode = "never" if getattr(args, "time_domain", False) else getattr(args, "profile", "auto")
    result = fit(model, freq, fixed=fixed, n_starts=args.starts, seed=args.seed, residual=args.residual,
                 n_samples=n_samples, profile=prof_mode)
    if args.model.startswith("tf:"):
        from .order import select_order as _sel

        sel = extras["selection"]
        nz, npl = result.order
        if sel is None and npl >= 2:
            # the over-fit check: this order against the smaller ones
            est, val = holdout if holdout is not None else (freq, None)
            sel = _sel(est, npl, delay=args.delay, delay_max=args.delay_max, validation=val, max_nz=nz,
                       seed=args.seed)
            extras["selection"] = sel
        reasons = overfit_reasons(sel, nz, npl, result) if sel is not None else []
        extras["overfit"] = reasons
        for r in reasons:
            result.notes.append("over-fit: " + r)
    boot = args.bootstrap
    if boot not in ("auto", "0"):
        try:
            nboot = int(boot)
        except ValueError:
            raise InputError(f"expected N, auto or 0, got {boot!r}", "--bootstrap") from None
        result = apply_bootstrap(result, bootstrap(result, nboot, args.seed))
    elif boot == "auto" and freq.segments is not None and freq.segments.n_segments >= 4:
        c = np.abs(result.correlation - np.eye(len(result.free)))
        if c.size and c.max() > 0.95:
            result = apply_bootstrap(result, bootstrap(result, 100, args.seed))
    if getattr(args, "time_domain", False):
        if extras["time"] is None:
            raise InputError("applies to time series; the data are a frequency response", "--time-domain")
        from .timefit import ConfigPredictor, LtiPredictor, refine

        d, inp, out, sign = extras["time"]
        if cfg is None and result.model.startswith("tf:"):
            pred = LtiPredictor(result.model_obj, d, inp, out, hold=args.hold)
        else:
            outs = [c for c in dict.fromkeys((inp, out)) if c in d.signals and c != args.load_col]
            pred = ConfigPredictor(result.model_obj, cfg, d, load=args.load_col, outputs=outs)
        result = refine(result, pred, n_starts=args.starts)
    if extras["time"] is not None:
        d, inp, out, sign = extras["time"]
        cmp = compare(result, d, inp, out, sign)
        extras["comparison"] = cmp
        result.time_vaf_pct, result.time_nrmse = cmp.vaf_pct, cmp.nrmse
    return result, extras


def _holdout_split(time_info, freq, args):
    """For a time series: the response of the first two thirds (estimation) and of the last third
    (validation), on the bins kept in ``freq``; None when the record is too short for that."""
    if time_info is None:
        return None
    from .data import TimeData
    from .spectra import default_nperseg, frf_from_time

    data, inp, out, sign = time_info
    n = data.n_samples
    cut = (2 * n) // 3
    nper = args.segment or default_nperseg(n)  # the bins of the full estimate
    parts = []
    for a, b in ((0, cut), (cut, n)):
        sub = TimeData(data.t[a:b], {k: v[a:b] for k, v in data.signals.items()}, data.source)
        try:
            f = frf_from_time(sub, inp, out, instrument=args.instrument, nperseg=nper,
                              noverlap=args.overlap, window=args.window, sign=sign)
        except InputError:
            return None
        keep = np.isclose(f.w[:, None], freq.w[None, :], rtol=1e-12, atol=0).any(axis=1)
        if keep.sum() < 3:
            return None
        parts.append(f.subset(keep))
    return parts[0], parts[1]


def result_to_json(result, extras=None) -> dict:
    """The JSON object of one fit (see docs/cli.md)."""
    from ..report.jsonout import clean

    params = {k: {"value": p.value, "ci95": [p.ci95[0], p.ci95[1]], "unit": p.unit, "std": p.std,
                  "fixed": p.fixed, "at_bound": p.at_bound, "interval": p.interval}
              for k, p in result.parameters.items()}
    prof = getattr(result, "profile", None)
    if prof is not None:
        for k, iv in prof.intervals.items():
            params[k]["profile"] = {"end_kind": [iv.lo.kind, iv.hi.kind],
                                    "linearised_ci95": [iv.lo.linear, iv.hi.linear],
                                    "dchi2_at_linearised_ends": [iv.lo.dchi2_linear, iv.hi.dchi2_linear],
                                    "refits": iv.refits}
    time_domain = result.time_vaf_pct is not None
    d = {
        "model": result.model,
        "block": result.block,
        "source": result.data.source if result.data is not None else "",
        "parameters": params,
        "vaf_pct": result.time_vaf_pct if time_domain else result.vaf_pct,
        "nrmse": result.time_nrmse if time_domain else result.nrmse,
        "fit_pct": 100.0 * (1.0 - (result.time_nrmse if time_domain else result.nrmse)),
        "vaf_domain": "time" if time_domain else "frequency",
        "frequency_vaf_pct": result.vaf_pct,
        "frequency_nrmse": result.nrmse,
        "order": list(result.order) if result.order is not None else None,
        "delay_s": result.delay_s or None,
        "n_bins": result.n_bins,
        "n_samples": result.n_samples,
        "sigma": result.sigma,
        "residual": result.residual,
        "chi2_per_dof": result.cost / result.dof if result.dof > 0 else None,
        "whiteness": {"lags": result.whiteness.lags, "ljung_box_q": result.whiteness.statistic,
                      "p_value": result.whiteness.p_value, "white": result.whiteness.white},
        "correlation": {"parameters": result.free, "matrix": result.correlation.tolist()},
        "ci_method": {k: result.parameters[k].interval for k in result.free},
        "profile": None if prof is None else {"mode": prof.mode, "threshold_dchi2": prof.q2, "noise_variance": prof.s2,
                                              "refits": prof.refits, "nfev": prof.nfev},
        "starts": result.starts,
        "starts_at_best": result.starts_at_best,
        "notes": list(result.notes),
    }
    sel = (extras or {}).get("selection")
    if sel is not None:
        d["order_selection"] = {
            "chosen": list(sel.chosen), "criterion": sel.criterion, "notes": sel.notes,
            "rows": [{"nz": r.nz, "np": r.np, "n_params": r.n_params, "aic": r.aic, "bic": r.bic,
                      "holdout_nrmse": r.holdout_nrmse, "stable": r.stable} for r in sel.rows],
        }
        d["overfit"] = list((extras or {}).get("overfit", []))
    return clean(d)


def _text(result, extras) -> str:
    lines = [f"strongarm identify: {result.model} ({result.block or 'black box'}) from {result.data.source}",
             f"  {result.n_bins} bins" + (f" from {result.n_samples} samples" if result.n_samples else "")
             + f"; {result.starts} starts, {result.starts_at_best} at the best fit",
             f"  {'parameter':<12} {'value':>12} {'95 % interval':>29}  unit  (interval)"]
    for k, p in result.parameters.items():
        ci = "fixed" if p.fixed else f"[{p.ci95[0]:.6g}, {p.ci95[1]:.6g}]"
        lines.append(f"  {k:<12} {p.value:>12.6g} {ci:>29}  {p.unit}" + ("" if p.fixed else f"  ({p.interval})"))
    lines.append(f"  frequency response: VAF {result.vaf_pct:.2f} %, NRMSE {result.nrmse:.4g}, whiteness p = "
                 f"{result.whiteness.p_value:.3g}")
    cmp = extras.get("comparison")
    if cmp is not None:
        lines.append(f"  time domain ({cmp.output}): VAF {cmp.vaf_pct:.2f} %, fit {cmp.fit_pct:.2f} % (NRMSE {cmp.nrmse:.4g})")
    sel = extras.get("selection")
    if sel is not None:
        lines.append(f"  orders (BIC): chosen tf:{sel.chosen[0]}/{sel.chosen[1]}")
        for r in sorted(sel.rows, key=lambda r: r.bic)[:5]:
            lines.append(f"    tf:{r.nz}/{r.np}  k={r.n_params}  BIC {r.bic:.5g}  holdout NRMSE {r.holdout_nrmse:.4g}")
    for n in result.notes:
        lines.append(f"  note: {n}")
    return "\n".join(lines) + "\n"


#: The most bootstrap refits and multi-start starts one run may ask for (each is a whole fit).
MAX_BOOTSTRAP = 10_000
MAX_STARTS = 1_000


def _check_options(args) -> None:
    """Refuse, naming the option, what the fit would otherwise fail on deep inside (scipy's
    messages, exit 1) or run for hours on."""
    if isinstance(args.seed, bool) or not 0 <= args.seed < 2**32:
        raise InputError(f"must be an integer from 0 to 2^32 - 1, got {args.seed}", "--seed")
    if not 1 <= args.starts <= MAX_STARTS:
        raise InputError(f"must be an integer from 1 to {MAX_STARTS}, got {args.starts}", "--starts")
    if args.bootstrap not in ("auto", "0"):
        try:
            n = int(args.bootstrap)
        except ValueError:
            raise InputError(f"expected N, auto or 0, got {args.bootstrap!r}", "--bootstrap") from None
        if not 0 <= n <= MAX_BOOTSTRAP:
            raise InputError(f"N must be from 0 to {MAX_BOOTSTRAP}, got {n}", "--bootstrap")
    from scipy.signal import get_window

    try:
        get_window(args.window, 16)
    except (ValueError, TypeError) as e:
        raise InputError(f"not a window scipy.signal.get_window takes ({e})", "--window") from None


def run(args) -> int:
    """Run ``strongarm identify`` (see :func:`add_parser`)."""
    from ..cliutil import figure_path, output_path

    _check_options(args)
    fixed = _parse_fix(args.fix)
    cfg = None
    if args.output and not args.into:
        raise InputError("writing a fitted config needs --into CONFIG (the config to put the fit into)", "-o")
    if args.into:
        from ..config import load_config

        cfg = load_config(args.into, args.sets, args.variant)
    elif args.sets or args.variant:
        raise InputError("applies to the --into config", "--set" if args.sets else "--variant")
    out = output_path(args.output, args.force) if args.output else None
    png = figure_path(args.png, args.force) if args.png else None
    people = output_path(args.people_out, args.force, "--people-out") if args.people_out else None
    if people is not None and len(args.data) < 2:
        raise InputError("the people table needs several DATA files (one per person)", "--people-out")
    if out is not None and len(args.data) > 1:
        raise InputError("one fitted config from several recordings is ambiguous; give one DATA file, or "
                         "--people-out for a population", "-o")
    written = [p for p in (out, png, people) if p is not None]
    if len({p.resolve() for p in written}) < len(written):
        raise InputError("two outputs name the same file", "-o")
    fits = []
    for path in args.data:
        fits.append(identify_one(path, args, cfg, fixed))
    pop = None
    if people is not None:
        from .population import population, write_people_csv

        pop = population([f[0] for f in fits], list(args.data))
    # every check passed: write
    if out is not None:
        from .writeconfig import write_fitted_config

        write_fitted_config(fits[0][0], cfg, out)
    if pop is not None:
        write_people_csv(pop, people)
    if png is not None:
        from ..report.identify_figures import save_identify_figure

        save_identify_figure(fits[0][0], fits[0][1].get("comparison"), png)
    if args.json:
        objs = [result_to_json(r, e) for r, e in fits]
        if len(objs) == 1 and pop is None:
            obj = objs[0]
        else:
            obj = {"fits": objs}
            if pop is not None:
                obj["population"] = {"keys": pop.keys, "sources": pop.sources, "estimate_range": pop.estimate_range,
                                     "covering_ci95": pop.covering, "human_options": pop.human_options(),
                                     "notes": pop.notes}
        if out is not None:
            obj["written_config"] = str(out)
        print(json.dumps(obj, indent=2))
    else:
        for r, e in fits:
            print(_text(r, e), end="")
        if pop is not None:
            print(f"people table: {len(pop.rows)} rows -> {people}")
            for k, (lo, hi) in pop.covering.items():
                print(f"  {k:<24} estimates {pop.estimate_range[k][0]:.6g}..{pop.estimate_range[k][1]:.6g}; "
                      f"intervals cover {lo:.6g}..{hi:.6g}")
        for p in written:
            print(f"wrote {p}")
    return 0
