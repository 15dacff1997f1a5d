"""Readable text reports of analysis results."""

from __future__ import annotations

import math
import textwrap

__all__ = ["format_analysis", "format_summary", "format_delays", "fmt_root", "fmt_range"]


def fmt_num(x, digits: int = 6) -> str:
    if x is None:
        return "-"
    if isinstance(x, float) and math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:.{digits}g}"


def fmt_root(z, digits: int = 5) -> str:
    z = complex(z)
    if not math.isfinite(z.real):
        return "none"
    if abs(z.imag) <= 1e-12 * max(1.0, abs(z)):
        return f"{z.real:.{digits}g}"
    return f"{z.real:.{digits}g} ± {abs(z.imag):.{digits}g}j"


def fmt_range(iv, name: str) -> str:
    if iv is None:
        return ""
    if iv.range is None:
        return f"{name}: fails at the configured value {fmt_num(iv.value)}"
    lo, hi = iv.range
    kl, kh = iv.end_kind
    lo_s = "-inf" if lo is None else fmt_num(lo) + (" (searched)" if kl == "searched" else "")
    hi_s = "inf" if hi is None else fmt_num(hi) + (" (searched)" if kh == "searched" else "")
    lo_op = "<=" if iv.closed[0] else "<"
    hi_op = "<=" if iv.closed[1] else "<"
    text = f"{lo_s} {lo_op} {name} {hi_op} {hi_s}"
    w = [f"{fmt_num(x, 5)} rad/s" for x in iv.crossing_frequency_rad_s if x is not None and math.isfinite(x)]
    if w:
        text += f"   (boundary at {', '.join(w)})"
    return text


def _poles(poles, limit=8) -> str:
    seen = []
    for p in poles:
        if p.imag < -1e-12 * max(1.0, abs(p)):
            continue
        seen.append(fmt_root(p, 4))
    more = "" if len(seen) <= limit else f", ... ({len(seen) - limit} more)"
    return ", ".join(seen[:limit]) + more


def format_analysis(a) -> str:
    """The ``strongarm analyze`` report."""
    sys = a.system
    st, sg = a.stability, a.small_gain
    L = []
    L.append(f"strongarm analyze: {a.title or a.source}")
    L.append(f"config: {a.source}" + (f"  [variant {a.variant}]" if a.variant else "")
             + (f"  --set {' '.join(a.overrides)}" if getattr(a, "overrides", None) else ""))
    L.append("")
    L.append("System")
    if hasattr(sys, "extender"):
        L.append(f"  extender     {sys.extender.description}")
        L.append(f"  human        {sys.human.description}")
        env = sys.environment
        env_p = ", ".join(f"{k}={fmt_num(v)}" for k, v in env.params.items())
        L.append(f"  environment  {env.kind}" + (f" ({env_p})" if env_p else ""))
        comp = sys.compensators
        cp = ", ".join(f"{k}={fmt_num(v)}" for k, v in comp.params.items() if isinstance(v, (int, float)))
        L.append(f"  compensator  {comp.kind}" + (f" ({cp})" if cp else ""))
    else:
        L.append(f"  characteristic function {sys.characteristic!r}")
    if sys.delays:
        L.append("  delays       " + ", ".join(f"{k} = {fmt_num(v)} s" for k, v in sorted(sys.delays.items())))
    L.append("")
    verdict = "STABLE" if st.stable else "UNSTABLE"
    L.append(f"Exact stability: {verdict}")
    L.append(f"  rightmost root   {fmt_root(st.rightmost_root)}")
    L.append(f"  poles            {_poles(st.poles)}")
    if st.position_integrators:
        L.append(f"  position mode    {st.position_integrators} integrator(s) at s = 0, unseen by every force (marginal)")
    if st.hidden:
        L.append(f"  cancelled modes  {_poles(st.hidden)}")
    if a.exact_range is not None:
        L.append(f"  stable for       {fmt_range(a.exact_range, a.gain)}")
    L.append("")
    if sg is not None:
        holds = "HOLDS" if sg.holds else ("FAILS" if sg.premise_holds else "NOT APPLICABLE (premise fails)")
        L.append(f"Small-gain condition ({'Part I ineq. 34' if sg.form == 'siso' else 'Part I ineq. 32'}): {holds}")
        wf = sg.worst_frequency_rad_s
        wf_s = "w -> inf" if math.isinf(wf) else f"{fmt_num(wf, 5)} rad/s"
        L.append(f"  sup LHS/RHS      {fmt_num(sg.worst_ratio, 5)} at {wf_s}  (must be < 1)")
        if a.small_gain_range is not None:
            L.append(f"  holds for        {fmt_range(a.small_gain_range, a.gain)}")
        L.append("")
    amp = a.amplification
    if amp is not None:
        L.append("Amplification |f_en / f_eh|" + (" (load held: f_ext drives)" if amp.excitation == "f_ext" else " (person drives: u_h)"))
        if not st.stable:
            L.append("  static           n/a (the system is unstable: there is no steady state)")
        else:
            why = ""
            if amp.static == 0:
                why = ("  (free space: no force on the environment side at steady state)"
                       if getattr(getattr(sys, "environment", None), "kind", "") == "free"
                       else "  (f_en / f_eh vanishes at s = 0)")
            L.append(f"  static           {fmt_num(amp.static, 5)}{why}")
            if amp.load_share is not None:
                L.append(f"  load share       {fmt_num(amp.load_share, 5)} of the load felt by the person")
            if amp.human_force is not None:
                L.append(f"  person's force   {fmt_num(amp.human_force, 4)} for a load of {fmt_num(abs(sys.load), 5)}")
            sl = getattr(a, "amplification_slope", None)
            if sl is not None:
                from ..analysis.amplification import AFFINE_TOL

                if sl.max_deviation <= AFFINE_TOL:
                    L.append(f"  slope vs gain    {fmt_num(sl.slope, 5)} per unit of {sl.parameter}, intercept "
                             f"{fmt_num(sl.intercept, 4)} (affine over {fmt_num(sl.values[0], 4)} to "
                             f"{fmt_num(sl.values[-1], 4)})")
                else:
                    L.append(f"  slope vs gain    not affine in {sl.parameter}; "
                             f"{fmt_num(sl.local_slope, 5)} per unit at the configured value")
        L.append("")
    if a.delay is not None:
        d = a.delay
        L.append("Delays (" + ", ".join(d["delays"]) + ")")
        eq = " = ".join(d["delays"])
        if d["stable_for_all_delays"]:
            L.append(f"  all equal        stable for every delay {eq}")
        elif d["critical_delay_s"] is not None:
            L.append(f"  critical delay   {fmt_num(d['critical_delay_s'], 6)} s for equal delays ({eq}) at "
                     f"{fmt_num(d['crossing_frequency_rad_s'], 6)} rad/s")
        else:
            L.append("  critical delay   none (not stable without delay)")
        if d.get("stability_returns"):
            L.append(f"  stable, equal    {_ivs(d['stable_intervals_s'][:6])}"
                     + (" ..." if len(d["stable_intervals_s"]) > 6 else "") + ": stability returns beyond the critical delay")
        u = d.get("unequal_delays")
        if u is not None and u.get("stable_square_s") is not None:
            L.append(f"  unequal delays   stable for every {', '.join(d['delays'])} <= {fmt_num(u['stable_square_s'], 6)} s "
                     "(see `delays --map`)")
        rr = d["rightmost_root"]
        L.append(f"  configured       {'stable' if d['stable_at_configured_delays'] else 'UNSTABLE'} at "
                 + ", ".join(f"{k} = {fmt_num(v)} s" for k, v in d["configured_delays_s"].items())
                 + (f", rightmost root {fmt_root(complex(rr[0], rr[1]))}" if rr else ""))
        L.append("")
    if a.sampled is not None:
        r = a.sampled
        L.append(f"Sampled control at {fmt_num(1.0 / r.Ts, 6)} Hz ({r.method}"
                 + (", one-sample computation delay" if r.computation_delay else "") + f"): {'STABLE' if r.stable else 'UNSTABLE'}")
        L.append(f"  rightmost root   {fmt_root(r.rightmost_root)} (equivalent, log(z)/Ts; |z| = {r.spectral_radius:.6f})"
                 f"   continuous: {fmt_root(r.continuous_rightmost_root)}")
        def gm(v, stable):
            if v is None:
                return "> 1e6" if stable else "none (unstable at any gain)"
            return fmt_num(v, 5) + ("" if v >= 1 else " (< 1: stable only below this factor)")

        cstable = r.continuous_rightmost_root.real < 0
        L.append(f"  gain margin      {gm(r.gain_margin, r.stable)} at the command "
                 f"(continuous: {gm(r.continuous_gain_margin, cstable)})")
        L.append("")
    if a.variants:
        L.append("Variants")
        for name, v in a.variants.items():
            L.append(
                f"  {name:<14} {'stable' if v['stable'] else 'UNSTABLE':<9} rightmost {fmt_root(v['rightmost_root'], 4):<22}"
                f" small-gain {'holds' if v['small_gain_holds'] else 'fails'}   static |f_en/f_eh| "
                + (fmt_num(v['static_amplification'], 5) if v['stable'] and v['static_amplification'] is not None
                   else "n/a" + (" (unstable)" if not v['stable'] else ""))
            )
        L.append("")
    if a.notes:
        L.append("Notes")
        for n in a.notes:
            L.extend(textwrap.wrap(n, width=96, initial_indent="  - ", subsequent_indent="    "))
    return "\n".join(L).rstrip() + "\n"


def format_summary(summ: dict, title: str = "") -> str:
    """The ``strongarm simulate`` report (the JSON summary, readable)."""
    L = [f"strongarm simulate: {title}" if title else "strongarm simulate"]
    L.append(f"  input        {summ['input']['signal']} = {summ['input']['spec']}")
    if summ.get("load"):
        L.append(f"  load         {summ['load']}")
    L.append(f"  run          {fmt_num(summ['duration_s'])} s, dt = {fmt_num(summ['dt_s'])} s, {summ['method']}")
    L.append(f"  bounded      {'yes' if summ['bounded'] else ('undetermined' if summ['bounded'] is None else 'NO')}")
    g = summ.get("growth_rate_per_s")
    w = summ.get("oscillation_frequency_rad_s")
    L.append(f"  growth rate  {fmt_num(g, 4)} 1/s" + (f"  (oscillating at {fmt_num(w, 4)} rad/s)" if w else ""))
    if summ.get("steady_ratio_f_en_f_eh") is not None:
        L.append(f"  |f_en/f_eh|  {fmt_num(summ['steady_ratio_f_en_f_eh'], 5)} at the end")
    L.append("")
    L.append(f"  {'signal':<16}{'peak':>14}{'at (s)':>10}{'final':>14}")
    for name, v in summ["signals"].items():
        L.append(f"  {name:<16}{fmt_num(v['peak'], 6):>14}{fmt_num(v['peak_time_s'], 4):>10}{fmt_num(v['final'], 6):>14}")
    if summ.get("notes"):
        L.append("")
        L.append("Notes")
        for n in summ["notes"]:
            L.extend(textwrap.wrap(n, width=96, initial_indent="  - ", subsequent_indent="    "))
    return "\n".join(L) + "\n"


def _ivs(ivs) -> str:
    return ", ".join(f"[{fmt_num(a, 6)}, {fmt_num(b, 6) if b is not None else 'inf'})" for a, b in ivs)


def format_delays(d: dict, title: str = "") -> str:
    """The ``strongarm delays`` report: what holds for equal delays, said as such, every stable
    interval of the equal delay, and (two delays) the largest stable square of independent ones."""
    L = [f"strongarm delays: {title}" if title else "strongarm delays"]
    names = d["delays"]
    two = len(names) > 1
    eq = " = ".join(names) + " = d" if two else names[0]
    L.append(f"  delays                   {', '.join(names)} (configured: "
             + ", ".join(f"{k} = {fmt_num(v)} s" for k, v in d["configured_delays_s"].items()) + ")")
    L.append(f"  stable without delay     {'yes' if d['stable_at_zero_delay'] else 'NO'}")
    if two:
        L.append(f"  equal delays ({eq})")
    pad = "  " if two else ""
    if d["stable_for_all_delays"]:
        L.append(f"  {pad}stable for every d       (no crossing of the imaginary axis)")
    elif d["critical_delay_s"] is None:
        L.append(f"  {pad}critical delay          none: " + ("unstable without delay (see the stable intervals)"
                                                          if not d["stable_at_zero_delay"] else "not found"))
    else:
        L.append(f"  {pad}critical delay          {fmt_num(d['critical_delay_s'], 7)} s at "
                 f"{fmt_num(d['crossing_frequency_rad_s'], 7)} rad/s (first loss of stability as d grows)")
    if d["switches"]:
        L.append(f"  {pad}stability switches      " + "; ".join(
            f"{fmt_num(w['delay_s'], 6)} s ({w['direction']}, {fmt_num(w['frequency_rad_s'], 5)} rad/s)" for w in d["switches"][:8])
            + (f" ... ({len(d['switches'])} in all)" if len(d["switches"]) > 8 else ""))
    L.append(f"  {pad}stable intervals of d   {_ivs(d['stable_intervals_s']) or 'none'}  (examined up to "
             f"{fmt_num(d['horizon_s'], 4)} s" + (", complete)" if d["complete"] else ")"))
    if d.get("stability_returns"):
        un = d.get("unstable_intervals_s") or []
        L.append(f"  {pad}stability returns       yes: unstable on " + ", ".join(
            f"[{fmt_num(a, 6)}, {fmt_num(b, 6) if b is not None else 'inf'})" for a, b, _n in un[:6])
            + (" ..." if len(un) > 6 else "") + "; stable again between them")
    ci = d.get("configured_in_stable_interval_s")
    if ci is not None and d["critical_delay_s"] is not None and ci[0] > 0:
        L.append(f"  {pad}configured delays       lie in the stable window [{fmt_num(ci[0], 6)}, "
                 f"{fmt_num(ci[1], 6) if ci[1] is not None else 'inf'}) beyond the critical delay")
    if two:
        L.append(f"  independent delays ({', '.join(names)})")
        u = d.get("unequal_delays")
        if u is not None and u["stable_square_s"] is not None:
            pt = ", ".join(f"{k} = {fmt_num(v, 6)}" for k, v in u["nearest_crossing_s"].items())
            ratio = u.get("equal_over_unequal")
            L.append(f"    stable for every       {names[0]}, {names[1]} <= {fmt_num(u['stable_square_s'], 6)} s"
                     + (f" ({fmt_num(ratio, 3)}x below the equal-delay critical delay)" if ratio and ratio > 1 + 1e-6 else ""))
            L.append(f"    nearest crossing       {pt} s at {fmt_num(u['frequency_rad_s'], 6)} rad/s")
        elif d.get("unequal_delays_note"):
            L.append(f"    not examined here      {d['unequal_delays_note']}")
        L.append("    the whole plane        strongarm delays CONFIG --map --png MAP.png")
    rr = d["rightmost_root"]
    L.append(f"  at the configured delays {'stable' if d['stable_at_configured_delays'] else 'UNSTABLE'}, rightmost root "
             + (fmt_root(complex(rr[0], rr[1])) if rr else "none"))
    if d["notes"]:
        L.append("")
        L.append("Notes")
        for n in d["notes"]:
            L.extend(textwrap.wrap(n, width=96, initial_indent="  - ", subsequent_indent="    "))
    return "\n".join(L) + "\n"
