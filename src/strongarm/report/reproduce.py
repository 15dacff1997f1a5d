"""``strongarm reproduce``: the seed papers' results, paper vs strongarm, side by side.

Writes ``reproduction.md`` and its figures (``figures/*.png``) into a folder.
Everything in the markdown is computed when the command runs; the only typed
numbers are the papers' printed values (in the ``PAPER`` tables below), so the
document always says what the code computes.  A test regenerates the
markdown and compares it with the committed ``docs/reproduction.md``.

Sections are functions ``(ctx) -> str``; later features append theirs to
:data:`SECTIONS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError

__all__ = ["write_reproduction", "render", "SECTIONS", "Context"]


@dataclass
class Context:
    """Where figures go and which ones were written."""

    outdir: Path
    figures: list = field(default_factory=list)
    make_figures: bool = True

    def figure(self, name: str, draw) -> str:
        """Draw a figure with ``draw(fig_axes_tuple)`` and return its markdown link."""
        rel = f"figures/{name}.png"
        if self.make_figures:
            from .figures import save

            (self.outdir / "figures").mkdir(parents=True, exist_ok=True)
            fig = draw()
            save(fig, self.outdir / rel)
            self.figures.append(self.outdir / rel)
        return f"![{name}]({rel})"


def g(x, d=4) -> str:
    if x is None:
        return "none"
    if isinstance(x, float) and math.isinf(x):
        return "inf"
    return f"{x:.{d}g}"


def run_verdict(summary: dict) -> str:
    """A run's verdict as the tables print it: the run's own, and the rightmost root's where the
    run is too short to decide (``strongarm simulate`` item 5)."""
    own = {True: "bounded", False: "growing", None: "not decided by the run"}[summary["bounded"]]
    v = summary.get("verdict")
    if summary["bounded"] is None and v is not None:
        return f"{own}; {'bounded' if v else 'not bounded'} by its rightmost root"
    return own


def table(header, rows) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


# ---------------------------------------------------------------- Part II
def part2_section(ctx: Context) -> str:
    from ..analysis.amplification import static_slope
    from ..analysis.exact import stable_interval
    from ..analysis.small_gain import small_gain_interval
    from ..config import build_system, load_example
    from .figures import draw_amplification, draw_bound, draw_rootlocus, new_figure

    base = load_example("kazerooni_part2")
    con = load_example("kazerooni_part2", variant="constrained")
    ext = build_system(base).extender
    Ge, Seh, Sen = ext.G_e[0, 0], ext.S_eh[0, 0], ext.S_en[0, 0]
    d = Ge.den.at_zero_delay()[:-1]
    n = Ge.num.at_zero_delay()
    ne = Sen.num.at_zero_delay()
    nh = Seh.num.at_zero_delay()
    sg_u = small_gain_interval(base, "compensator.Kh")
    sg_c = small_gain_interval(con, "compensator.Kh")
    ex_u = stable_interval(base, "compensator.Kh")
    ex_c = stable_interval(con, "compensator.Kh")
    sl = static_slope(con, "compensator.Kh", [4.0, 10.0, 20.0, 30.0, 40.0])
    amp15 = sl.slope * 15.0 + sl.intercept
    # the factor-3 explanation, computed: G_e H1 three times larger
    tripled = base.with_value("compensator.Kr", base.raw_value("compensator.Kr") * 3.0)
    sg_3 = small_gain_interval(tripled, "compensator.Kh")
    ex_3 = stable_interval(tripled, "compensator.Kh")
    sl_3 = static_slope(con.with_value("compensator.Kr", con.raw_value("compensator.Kr") * 3.0), "compensator.Kh", [4.0, 20.0, 40.0])
    KrKad = base.raw_value("compensator.Kr") * base.raw_value("compensator.Kad")
    # the arm impedance three times larger (I_m1, gamma, phi x 3)
    h = base.raw_value("human")
    h3 = {**h, "I_m1": 3 * h["I_m1"], "gamma": 3 * h["gamma"], "phi": 3 * h["phi"]}
    sg_h3 = small_gain_interval(base.with_value("human", h3), "compensator.Kh")
    ex_h3 = stable_interval(base.with_value("human", h3), "compensator.Kh")
    sl_h3 = static_slope(con.with_value("human", h3), "compensator.Kh", [4.0, 20.0, 40.0])

    rows_blocks = [
        ["G_e denominator (normalised)", "s^2/769.7 + s/29.7 + 1", f"s^2/{g(d[-1] / d[0], 5)} + s/{g(d[-1] / d[1], 5)} + 1"],
        ["G_e numerator", "0.00020 (s/25 + 1) (before normalising)", f"{g(n[-1], 4)} (s/{g(n[-1] / n[0], 4)} + 1) before, {g(n[-1] / d[-1], 4)} after"],
        ["S_en DC gain", "0.00047 rad/lbf", f"{g(ne[-1] / d[-1], 4)}"],
        ["S_eh DC gain", "0.00016", f"{g(nh[-1] / d[-1], 4)}"],
        ["zero of G_d", "s/24.2 + 1", f"s/{g(ne[-1] / ne[0], 4)} + 1"],
        ["H1 gain K_r K_ad", "3.3", f"{g(KrKad, 5)}"],
    ]
    rows = [
        ["small-gain bound on K_h, unconstrained (ineq. 12)", "18", f"{g(sg_u.range[1], 5)} (binding at {g(sg_u.crossing_frequency_rad_s[1], 4)} rad/s)"],
        ["small-gain bound on K_h, constrained (Part I ineq. 35)", "larger than unconstrained (Fig. 5)", f"{g(sg_c.range[1], 5)}"],
        ["root-locus crossing K_h, unconstrained", "40", f"{g(ex_u.range[1], 6)} at {g(ex_u.crossing_frequency_rad_s[1], 5)} rad/s"],
        ["root-locus crossing K_h, constrained", "(not printed)", f"{g(ex_c.range[1], 6)} at {g(ex_c.crossing_frequency_rad_s[1], 5)} rad/s"],
        ["instability observed (experiment)", "K_h = 30", "(a measurement; not a model output)"],
        ["static slope of f_en/f_eh against K_h", "1.33 (theory), 1.3 (experiment)", f"{g(sl.slope, 4)} (intercept {g(sl.intercept, 4)} = l_eh/l_en)"],
        ["f_en/f_eh at K_h = 15 (Figs 13-15)", "about 20", f"{g(amp15, 4)}"],
    ]
    figs = []
    def fb():
        fig, (ax,) = new_figure()
        draw_bound(ax, base)
        return fig
    figs.append(ctx.figure("part2_bound", fb))
    def frl():
        fig, (ax,) = new_figure(width=6.8)
        draw_rootlocus(ax, base)
        return fig
    figs.append(ctx.figure("part2_rootlocus", frl))
    def fam():
        fig, axes = new_figure(ncols=2, width=5.2)
        draw_amplification(axes, con)
        return fig
    figs.append(ctx.figure("part2_amplification", fam))
    return f"""## Kazerooni Part II: the velocity-controlled extender

Config: `examples/kazerooni_part2.toml` (variant `constrained` for the strut).  `G_e`, `S_eh`,
`S_en` are derived from the gains of Fig. 3 and the actuator of App. A by closing the PD velocity
loop; `H1 = K_h K_r K_ad / (0.1 s + 1)` with `K_r = 0.002`, `K_ad = 2048/1.25` (eq. 10).

### The blocks

{table(["quantity", "paper", "strongarm (derived)"], rows_blocks)}

The derived velocity loop reproduces the printed normalised coefficients to their printed digits,
and the printed DC gain 0.00020 of eq. 3 is the product of the Fig. 3 gains before the denominator
was normalised (after: {g(n[-1] / d[-1], 4)}).  eq. 4 is labelled `S_eh` but defines `S_en`; eq. 14
prints `1 + E_n S_eh` where eq. 15 and the block diagram give `1 + E_n S_en`; strongarm uses the
block diagram.

### Stability and amplification

{table(["result", "paper", "strongarm"], rows)}

**Why the stability numbers differ.** The printed model gives bounds about three times the printed
ones (the ratio of the moment arms `l_en/l_eh` is 3).  Two single changes of the model bring them
back, and only one is consistent with everything printed:

* `G_e H1` three times larger (e.g. `K_r` x 3) gives a small-gain bound of {g(sg_3.range[1], 4)}
  and a crossing at {g(ex_3.range[1], 4)}, but a static slope of {g(sl_3.slope, 3)}, against the
  printed 1.33, the measured 1.3 and the "twenty times" of Figs 13-15;
* the arm impedance `S_h` three times larger (`I_m1`, `gamma`, `phi` x 3) gives {g(sg_h3.range[1], 4)}
  and {g(ex_h3.range[1], 4)} and leaves the slope at {g(sl_h3.slope, 4)}: every printed number.  A
  possible cause is an arm impedance measured at the 3 ft arm and applied at the 1 ft hand.

This is a hypothesis the text cannot settle; strongarm reports what the printed blocks give and
rescales nothing.  The remaining 1 % in the slope ({g(sl.slope, 4)} against 1.33) is `K_r K_ad` =
{g(KrKad, 5)}, printed as 3.3.  The experimental onset of instability at `K_h = 30` is below every
prediction; Part II attributes it to inaccurate arm models and unmodelled modes.

{figs[0]}

*Part II Figs 5-6: the small-gain bound on `|H1|` (ineq. 12) for the unconstrained and
constrained systems, `|H1|` at `K_h = 15`, and `|H1|` at the largest `K_h` the bound allows.*

{figs[1]}

*Part II Fig. 11: poles of the force loop as `K_h` grows; the pair crosses the imaginary axis at the
marked point.  The position integrator at `s = 0` that no force sees is excluded and reported.*

{figs[2]}

*Part II Fig. 12: static `|f_en/f_eh|` against `K_h` (constrained), and over frequency at `K_h = 15`.*
"""


# ---------------------------------------------------------------- Part I
def part1_section(ctx: Context) -> str:
    from ..analysis.amplification import static_amplification
    from ..analysis.exact import stability, stable_interval
    from ..analysis.small_gain import small_gain_interval
    from ..config import build_system, load_example
    from .figures import draw_bound, new_figure

    cfg = load_example("kazerooni1990")
    sys = build_system(cfg)
    ext = sys.extender
    d = ext.G_e[0, 0].den.at_zero_delay()
    d = d / d[-1]
    ne = ext.S_en[0, 0].num.at_zero_delay()[-1] / ext.G_e[0, 0].den.at_zero_delay()[-1]
    nh = ext.S_eh[0, 0].num.at_zero_delay()[-1] / ext.G_e[0, 0].den.at_zero_delay()[-1]
    auto_p = sys.compensators.params["realization_frequency_rad_s"]
    sg = small_gain_interval(cfg, "compensator.alpha")
    ex = stable_interval(cfg, "compensator.alpha")
    def bound_at(p):
        # the bound does not depend on the configured alpha: start from one where it holds
        c = cfg.with_value("compensator.realization", {"n": 2, "frequency_rad_s": float(p)})
        return small_gain_interval(c.with_value("compensator.alpha", 100.0), "compensator.alpha").range[0], c

    from scipy.optimize import brentq

    p_paper = brentq(lambda p: bound_at(p)[0] - 0.143, 50.0, 1000.0, xtol=1e-6)
    rows_p = []
    for p in [50.0, 100.0, 160.0, 200.0, auto_p, 500.0, 1000.0]:
        lo_alpha, c = bound_at(p)
        st = [stability(build_system(c.with_value("compensator.alpha", a))).stable for a in (0.5, 0.1, 0.03)]
        rows_p.append([
            g(p, 4) + (" (default)" if p == auto_p else ""),
            g(lo_alpha, 4),
            ", ".join("stable" if x else "unstable" for x in st),
        ])
    amp = static_amplification(sys)
    rows = [
        ["G_e denominator", "s^3/18860 + s^2/530.52 + s/11.83 + 1", f"s^3/{g(1 / d[0], 5)} + s^2/{g(1 / d[1], 5)} + s/{g(1 / d[2], 4)} + 1"],
        ["S_en, S_eh DC gains", "0.00004, 1.34e-5", f"{g(ne, 3)}, {g(nh, 3)}"],
        ["small-gain bound on alpha (ineq. 34, Fig. 12)", "alpha > 0.143", f"alpha > {g(sg.range[0], 4)} with the poles at {g(auto_p, 4)} rad/s (table below)"],
        ["alpha = 0.5 (Fig. 13)", "stable, f_en = 2 f_eh", f"{'stable' if stability(sys).stable else 'unstable'}, static f_en/f_eh = {g(amp, 4)}"],
        ["alpha = 0.1 (Fig. 15)", "stable, condition violated", "stable (see table)"],
        ["alpha = 0.03 (Fig. 14)", "unstable (experiment)", "stable in the printed model (see table)"],
        ["exact stable range of alpha", "(not printed)", f"{'alpha > 0' if ex.range and ex.range[0] == 0 and ex.range[1] is None else ex.range}"],
    ]

    from scipy.optimize import brentq

    from ..analysis.sampled import sampled_stability

    srows = []
    matching = []
    for Ts in (5e-4, 1e-3, 2e-3):
        rad = lambda a: sampled_stability(build_system(cfg.with_value("compensator.alpha", a)), Ts, margins=False).spectral_radius - 1.0
        a_min = brentq(rad, 0.005, 5.0, xtol=1e-9) if rad(5.0) < 0 < rad(0.005) else None
        verdicts = [sampled_stability(build_system(cfg.with_value("compensator.alpha", a)), Ts, margins=False).stable for a in (0.5, 0.1, 0.03)]
        srows.append([g(Ts * 1e3, 3), g(a_min, 4), ", ".join("stable" if v else "unstable" for v in verdicts)])
        if verdicts == [True, True, False]:
            matching.append(g(Ts * 1e3, 3))

    def fb():
        fig, (ax,) = new_figure()
        draw_bound(ax, cfg)
        return fig

    fig = ctx.figure("part1_smallgain", fb)
    return f"""## Kazerooni Part I: the position-controlled extender with force shaping

Config: `examples/kazerooni1990.toml`.  `G_e, S_eh, S_en` from the Fig. 9 loop, `S_h = 0.143 s^2 + s`
(eq. 43), `E_n = 200 s + 2050` (eq. 42), `H1 = 2/(alpha E_n G_e)` and `H2 = 1/(E_n G_e)` (eqs 44-45),
each times `(p/(s + p))^2`.

{table(["result", "paper", "strongarm"], rows)}

**The realisation poles decide the bound.** Eqs 46-47 are improper; the paper adds "two
high-frequency poles" to each without saying where.  The small-gain bound on `alpha` moves with
them almost in proportion:

{table(["poles at p (rad/s)", "small-gain: alpha >", "exact stability at alpha = 0.5, 0.1, 0.03"], rows_p)}

The printed 0.143 is what poles at {g(p_paper, 4)} rad/s give.  strongarm's default puts them a decade
above the fastest pole of `G_e` and says so in its notes; `compensator.realization` sets them.
In the printed model the loop is stable for every `alpha > 0` at each of these pole
locations: as `alpha -> 0` one root approaches the zero of `S_h` at `s = 0` from the left.  The
instability the paper observed at `alpha = 0.03` therefore comes from dynamics the printed
model does not contain (the paper names unmodelled extender dynamics; the digital controller's
sampling is another candidate).

{fig}

*Part I Fig. 12: both sides of ineq. 34 at `alpha = 0.5`, and the left side at the smallest `alpha`
for which the condition holds.*

**Sampling.** Run by a computer, the force-shaping compensators (which invert the extender's
dynamics up to the realisation poles) are sensitive to the sample time.  With the controller
discretised by zero-order hold (`strongarm analyze --rate`), the smallest stable `alpha` is:

{table(["sample time (ms)", "smallest stable alpha", "alpha = 0.5, 0.1, 0.03"], srows)}

{("Sampled at " + " or ".join(matching) + " ms, with the default realisation poles, the model gives all three experimental verdicts (0.5 and 0.1 stable, 0.03 unstable).") if matching else "No sample time in the table gives all three experimental verdicts."}
The paper states neither its sample time nor its realisation poles, so this is a plausible
explanation, not a reproduction.
"""


# ---------------------------------------------------------------- Gadi
def gadi_section(ctx: Context) -> str:
    from ..analysis.amplification import amplification
    from ..analysis.exact import routh, stability, stable_interval
    from ..analysis.small_gain import small_gain
    from ..config import build_system, load_example

    cfg = load_example("gadi2013")
    sys = build_system(cfg)
    c = sys.characteristic.at_zero_delay()
    scale = 2.34 / c[0]
    st = stability(sys)
    rt = routh(c)
    ex = stable_interval(cfg, "controller.KA")
    amp = amplification(sys)
    sg = small_gain(sys)
    poles = ", ".join(f"{p.real:.4f} {'+' if p.imag >= 0 else '-'} {abs(p.imag):.4f}j" for p in st.poles if p.imag >= 0)
    rows = [
        ["characteristic polynomial, d1 = d2 = 0 (eqs 15-20)", "A_4..A_0 from eqs 16-20",
         " ".join(f"{v:.6g}" for v in c * scale) + " (equal to eqs 16-20 term by term, a test checks)"],
        ["delay-free roots", "stable (Routh)", poles],
        ["Routh first column (eqs 21-23)", "all > 0", ", ".join(f"{v:.5g}" for v in rt.first_column * scale)],
        ["stable range of K_A, no delay", "stable for all positive coefficients", "K_A >= 0" if ex.range == (0.0, None) else str(ex.range)],
        ["person's static force lifting the block", "about 2 N for 24 kg (Fig. 8, measured)",
         f"{g(amp.human_force, 3)} N for M = 23.4 kg, g = 9.81 (share {g(amp.load_share, 3)} = about 1/K_A)"],
        ["small-gain condition (Part I ineq. 34)", "(not used)", f"fails: sup ratio {g(sg.worst_ratio, 3)} at {g(sg.worst_frequency_rad_s, 3)} rad/s; it is only sufficient"],
    ]
    return f"""## Gadi et al. 2013: the force augmenting device

Config: `examples/gadi2013.toml`.  The device's PD terms are its primary loop, `H1 = K_A - 1`,
and the arm is the servo-reflex model of eqs 3-7; the interconnection's characteristic function
equals eq. 9 (eqs 10-14) up to a constant factor.

{table(["result", "paper", "strongarm"], rows)}

The paper's text says a 24 kg block where the model uses `M = 23.4`, and it gives no `g`;
strongarm uses 23.4 kg and 9.81 m/s^2.  The 2 N of Fig. 8 is a measurement.
"""


GADI_POINTS = {
    "p0": (0.1599, 0.1599), "p1": (0.0, 0.15), "p2": (0.1, 0.15), "p3": (0.2, 0.15), "p4": (0.6, 0.15),
    "p5": (0.7, 0.15), "p6": (0.6, 0.05), "p7": (0.6, 0.35), "p8": (0.6, 0.375),
}
"""Gadi et al.'s simulation points (d1, d2), s (their Fig. 6)."""


def delays_section(ctx: Context) -> str:
    from ..analysis import delays as D
    from ..analysis.delay_study import sweep_critical, sweep_maps
    from ..config import build_system, load_example
    from .figures import draw_critical_sweep, draw_delay_map, draw_map_sweep, new_figure

    cfg = load_example("gadi2013")
    P = build_system(cfg).characteristic
    sd = D.single_delay(P, horizon_s=2.0)
    rk = D.rekasius_single_delay(P)
    sp = [c for c in rk.spurious] if getattr(rk, "spurious", None) else []
    w = sd.crossing_frequency_rad_s
    sw = [x.delay_s for x in sd.switches]
    rows = [
        ["critical delay d1 = d2 (eqs 24-34)", "0.1599 s", f"{sd.critical_delay_s:.6f} s"],
        ["crossing frequency", "11.1765 rad/s", f"{w:.6f} rad/s"],
        ["Rekasius T at the crossing", "0.11131", f"{rk.T_critical_s:.6f}"],
        ["second real root of B11(T) = 0", "T = 2.44372, s = +-j5.0048",
         "; ".join(f"T = {T:.5f}: s = +-{abs(z):.4f} (a real pair, not on the imaginary axis)" for T, z in sp[:1]) or "none"],
        ["next delays with roots on the axis", "3.3015, -2.9817 (eq. 25 with l = +-1)",
         ", ".join(f"{x:.5f}" for x in sw[1:4]) + " s (period 2 pi / w = " + f"{2 * math.pi / w:.5f} s)"],
        ["direction of every crossing", "(not stated)", ", ".join(sorted({x.direction for x in sd.switches}))],
    ]
    KAs = np.linspace(50.0, 200.0, 61)
    crit = sweep_critical(cfg, "controller.KA", KAs)
    pick = [50.0, 100.0, 125.0, 150.0, 200.0]
    crit_rows = [[g(k, 4), f"{float(np.interp(k, crit.values, crit.critical_delay_s)):.5f}"] for k in pick]
    m = D.two_delay_map(P, names=("d1", "d2"), d1_max=1.0, d2_max=0.5, points_per_curve=500)
    prows = []
    for name, (a, b) in GADI_POINTS.items():
        rr = D.rightmost_roots(P, {"d1": a, "d2": b})
        prows.append([name, f"({a:g}, {b:g})", "stable" if m.stable(a, b) else "unstable",
                      f"{rr.roots[0].real:+.4f} +- {abs(rr.roots[0].imag):.3f}j"])

    def f3():
        fig, (ax,) = new_figure()
        draw_critical_sweep(ax, crit, "K_A", "Gadi et al. Fig. 3: critical delay against K_A")
        return fig

    def f4():
        fig, (ax,) = new_figure(width=6.8)
        draw_delay_map(ax, m, GADI_POINTS, "Gadi et al. Fig. 4: crossing curves at K_A = 125 (o stable, x unstable)")
        return fig

    def f5():
        sw5 = sweep_maps(cfg, "controller.KA", [50.0, 75.0, 100.0, 125.0, 150.0, 175.0, 200.0], 1.0, 0.5, 300)
        fig, (ax,) = new_figure(width=6.8)
        draw_map_sweep(ax, sw5, "K_A", "Gadi et al. Fig. 5: crossing curves for K_A from 50 to 200")
        return fig

    fig3, fig4, fig5 = ctx.figure("gadi_fig3_critical_delay", f3), ctx.figure("gadi_fig4_map", f4), ctx.figure("gadi_fig5_maps", f5)
    return f"""## Gadi et al. 2013: stability under reflex delays

The characteristic function of the coupled system, with the reflex delays `d1` (position) and `d2`
(velocity) kept symbolic; the delay margins are computed exactly (crossing frequencies from
`|A(jw)|^2 = |B(jw)|^2`, delays from the phase condition), with the Rekasius substitution as a second
path that agrees to round-off.

{table(["result", "paper", "strongarm"], rows)}

* The critical delay and `T` are reproduced to the digits printed.  The crossing frequency differs in
  the fourth decimal: both exact paths give {w:.5f} rad/s from eqs 9-14, and the paper's own rounded
  eq. 33 gives neither; we attribute the printed 11.1765 to hand rounding of intermediate coefficients.
* Eq. 25 prints `d = (2/w) arctan(Tw) + l pi`; the substitution gives `d = (2/w)(arctan(Tw) + l pi)`.
  The printed 3.3015 and -2.9817 are `0.1599 +- pi`; the roots return to the axis every `2 pi / w`.
* The second root of `B11(T) = 0` gives a real pair of roots, not an imaginary one, so rejecting it
  was right for another reason than the paper gives.

Critical delay against `K_A` (Fig. 3):

{table(["K_A", "critical delay (s)"], crit_rows)}

{fig3}

{fig4}

*The two-delay crossing curves at `K_A = 125`, followed along the Gu-Niculescu-Chen crossing set (not
a grid), coloured by the crossing frequency; the shaded region is the stable region that contains the
origin.  The paper's simulation points: `p0` lies just inside the boundary on the diagonal.*

{table(["point", "(d1, d2) s", "from the curves", "rightmost root (spectral)"], prows)}

The two classifications agree at every point (the tests check both sides of every curve).  The
paper does not state which points are stable; its Fig. 6 time responses are reproduced in the next
section.

{fig5}
"""


def _runs_side_by_side(runs: dict, name: str, traces):
    """One panel per run of ``runs`` (parameter value -> run), titled ``name = value``; each panel
    draws every ``(signal(signals, value), style, label)`` of ``traces`` against time."""
    from .figures import new_figure

    fig, axes = new_figure(ncols=len(runs), width=4.0)
    for ax, (v, r) in zip(axes, runs.items()):
        for signal, style, label in traces:
            ax.plot(r.result.t, signal(r.result.signals, v), style, lw=0.9, label=label)
        ax.set_title(f"{name} = {v:g}", fontsize=10)
        ax.set_xlabel("time (s)")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    return fig


def simulation_section(ctx: Context) -> str:
    from ..analysis.exact import stability
    from ..config import build_system, load_example
    from ..sim.run import simulate_config
    from .figures import new_figure

    rows = []
    # Part II: K_h = 15, 60 (paper: stable, unstable) and the model's boundary
    base = load_example("kazerooni_part2")
    runs2 = {}
    for Kh in (15.0, 60.0, 130.0):
        c = base.with_value("compensator.Kh", Kh)
        r = simulate_config(c, duration=10.0)
        st = stability(build_system(c))
        runs2[Kh] = r
        paper = {15.0: "stable (Figs 7-8)", 60.0: "unstable (Figs 9-10, experiment)", 130.0: "(not run)"}[Kh]
        rows.append([f"Part II, K_h = {Kh:g}", paper, f"{run_verdict(r.summary)}, "
                     f"growth {g(r.summary['growth_rate_per_s'], 3)} 1/s; rightmost root {st.rightmost_root.real:+.3f}"])
        if Kh == 130.0:
            kh_root = st.rightmost_root.real
            kh_w = abs(st.rightmost_root.imag)
            kh_long = simulate_config(c, duration=30.0).summary["growth_rate_per_s"]

    p2 = ctx.figure("sim_part2_kh", lambda: _runs_side_by_side(runs2, "K_h", [
        (lambda s, Kh: s["f_eh"], "C0-", "f_eh (lbf)"),
        (lambda s, Kh: s["v_e"] * 100, "C2-", "100 v_e (rad/s)"),
    ]))
    # Part I: alpha = 0.5, 0.1, 0.03
    p1cfg = load_example("kazerooni1990")
    runs1 = {}
    for a in (0.5, 0.1, 0.03):
        c = p1cfg.with_value("compensator.alpha", a)
        r = simulate_config(c, duration=20.0)
        runs1[a] = r
        paper = {0.5: "stable, f_en = 2 f_eh (Fig. 13)", 0.1: "stable, f_en = 10 f_eh (Fig. 15)", 0.03: "unstable (Fig. 14, experiment)"}[a]
        amp = np.max(np.abs(r.result.signals["f_en"])) / np.max(np.abs(r.result.signals["f_eh"]))
        verdict = run_verdict(r.summary)
        rows.append([f"Part I, alpha = {a:g}", paper, f"{verdict}, peak f_en / peak f_eh = {amp:.3g}"])

    p1 = ctx.figure("sim_part1_alpha", lambda: _runs_side_by_side(runs1, "alpha", [
        (lambda s, a: s["f_eh"], "C0-", "f_eh"),
        (lambda s, a: -s["f_en"] * a, "C3--", "-alpha f_en"),
    ]))
    # Gadi Fig. 6: lifting at the points p0..p8
    gcfg = load_example("gadi2013")
    from ..analysis import delays as D

    runs6 = {}
    agree = 0
    prow = []
    lagging = []
    P = build_system(gcfg).characteristic
    for name, (a, b) in GADI_POINTS.items():
        c = gcfg.with_value("human.d1", a).with_value("human.d2", b)
        r = simulate_config(c, duration=30.0)
        runs6[name] = r
        root = D.rightmost_roots(P, {"d1": a, "d2": b}).roots[0]
        gr = r.summary["growth_rate_per_s"]
        same = gr is not None and (gr < 0) == (root.real < 0)
        agree += same
        prow.append([name, f"({a:g}, {b:g})", run_verdict(r.summary),
                     g(gr, 3), f"{root.real:+.4f}", "yes" if same else "no"])
        if gr is not None and abs(gr - root.real) > 0.25 * abs(root.real) and abs(root.real) > 1e-3:
            # the estimate lags the root: show how it converges as the run grows
            longer = [(T, simulate_config(c, duration=T).summary["growth_rate_per_s"]) for T in (60.0, 120.0)]
            lagging.append((name, root.real, gr, longer))

    def f6():
        fig, axes = new_figure(nrows=3, ncols=3, width=10.0 / 3, height=7.0 / 3, sharex=True)
        for ax, (n, r) in zip(axes, runs6.items()):
            y = r.result.signals["y_e"]
            ax.plot(r.result.t, np.clip(y, -1, 1), "k-", lw=0.6)
            ax.set_title(f"{n} = {GADI_POINTS[n]}", fontsize=9)
            ax.grid(True, alpha=0.3)
        for ax in axes[6:]:
            ax.set_xlabel("time (s)")
        axes[3].set_ylabel("y_e (m), clipped to +-1")
        return fig

    p6 = ctx.figure("sim_gadi_fig6", f6)
    # Gadi Figs 7-8: the nominal lift
    lift = simulate_config(gcfg, duration=10.0)
    fe = lift.result.signals["f_eh"]

    def f78():
        fig, axes = new_figure(ncols=2, width=5.0)
        axes[0].plot(lift.result.t, lift.result.signals["y_e"], "k-")
        axes[0].set_title("position (Fig. 7)", fontsize=10)
        axes[0].set_ylabel("y_e (m)")
        axes[1].plot(lift.result.t, fe, "C0-")
        axes[1].set_title("the person's force F_e (Fig. 8)", fontsize=10)
        axes[1].set_ylabel("N")
        for ax in axes:
            ax.set_xlabel("time (s)")
            ax.grid(True, alpha=0.3)
        return fig

    p78 = ctx.figure("sim_gadi_fig7_8", f78)
    from ..analysis.amplification import amplification

    held = amplification(build_system(gcfg)).human_force
    rows.append(["Gadi, lifting the block (Figs 7-8)", "about 2 N felt for a 24 kg block (measured)",
                 f"{fe[-1]:.3f} N at the end for 23.4 kg: {held:.3f} N holding the load, the rest from the "
                 "person's intent to stay at the new height"])
    lag_text = " ".join(
        f"At `{n}` (root {root:+.4f}) the estimate is {gr:.3g} over 30 s, "
        + ", ".join(f"{v:.3g} over {T:g} s" for T, v in longer) + "."
        for n, root, gr, longer in lagging
    ) + (f"  For Part II at `K_h = 130` (root {kh_root:+.3f}) it is {runs2[130.0].summary['growth_rate_per_s']:.3g} "
         f"over 10 s and {kh_long:.3g} over 30 s.")
    return f"""## Time responses

Runs of `strongarm simulate` (RK4, 1 ms, the configs' default manoeuvres: pushes by the person in
Part II, a periodic push on the strut in Part I, a smooth lift of the block from static balance in
Gadi et al.).  The paper's recorded forces of Part II Figs 13-15 and Part I Figs 13-15 are not
available, so their replays (`--replay`) are not reproduced here.

{table(["run", "paper", "strongarm"], rows)}

{p2}

*Part II: the person pushes twice.  In the printed model `K_h = 60` is stable (the model's boundary is
`K_h = 122`, see above); `K_h = 130` shows the predicted oscillation at {kh_w:.3g} rad/s growing.*

{p1}

*Part I: `f_eh` follows `-alpha f_en` for each `alpha`; the printed model is stable even at
`alpha = 0.03`, where the paper's experiment was not.*

{p6}

*Gadi et al. Fig. 6: lifting the block with the delays of the points `p0..p8` (`theta_vd` a smooth move
of 0.5 rad between 1 and 3 s).*

{table(["point", "(d1, d2) s", "simulated (30 s)", "growth rate (1/s)", "Re rightmost root", "same sign"], prow)}

The sign of the simulated growth rate agrees with the rightmost root at {agree} of {len(GADI_POINTS)} points.
The growth rate is one exponential fitted to the envelope of the response after the inputs settle, so
it is close to the root's real part only once the rightmost pair dominates the response; a pair that
starts small next to slower-decaying or other growing modes takes longer.  {lag_text}

{p78}
"""


#: Relative differences of a noise-free fit below this are round-off: printed as ``< 1e-09`` (their
#: digits differed between two machines with other numpy and BLAS builds, 1.9e-12 against 5.3e-12).
ROUNDOFF = 1e-9


def identify_section(ctx: Context) -> str:
    """Part II App. A (and the arm parameters the seeds cite) fitted back by ``strongarm identify``."""
    from ..identify.reproduce import appendix_a_rows

    fits = appendix_a_rows()

    def rel(e):  # below ROUNDOFF the digits are the machine's arithmetic (BLAS, numpy), not the fit's
        return f"< {ROUNDOFF:.0e}" if e < ROUNDOFF else f"{e:.1e}"

    rows = [[r.block, f"`{r.quantity}`", r.unit, g(r.printed, 6), g(r.identified, 6), rel(r.rel_error),
             r.source + (f"; {r.note}" if r.note else "")] for r in fits]
    worst = max(fits, key=lambda r: r.rel_error)
    verdict = (f"every row comes back to the printed value (largest relative difference {rel(worst.rel_error)}"
               + ("" if worst.rel_error < ROUNDOFF else f", `{worst.quantity}`") + ")" if worst.rel_error < 1e-6 else
               f"`{worst.quantity}` comes back {worst.rel_error:.1e} away from the printed value")
    return f"""## Identification: the printed models fitted back

Part II fits its actuator to a measured Bode plot (App. A, Fig. A2) and estimates the arm's flesh and
muscle impedances; Gadi et al. take their arm from the literature.  The measurements are not
available, so each printed model is evaluated on a frequency grid and `strongarm identify` fits it
back from a neutral start (grey-box, the config's own keys).  A difference would mean the fit cannot
recover what the paper printed: {verdict}.

{table(["block", "parameter", "unit", "printed", "identified", "rel. difference", "source"], rows)}

The reflex delays of the servo-reflex arm are illustrative values (Gadi et al. publish none).  These
rows are noise-free; from noisy data with both delays free, `d1` is weakly identifiable from `S_h`
alone, and `strongarm identify` says so in its notes.
"""


def design_section(ctx: Context) -> str:
    """Each paper's design next to the one ``strongarm design`` finds under the paper's own requirement."""
    from ..design.reproduce import gadi_pareto, reproduction_rows
    from .figures import new_figure

    rows = [[r.system, f"`{r.variable}`", r.requirement, f"{g(r.paper_value, 6)} (amplification {g(r.paper_objective, 4)})",
             f"{g(r.found_value, 6)} (amplification {g(r.found_objective, 4)})", f"{g(r.margin, 3)} ({r.method})", r.note]
            for r in reproduction_rows()]
    pts = gadi_pareto()

    def fig():
        f, axes = new_figure()
        ax = axes[0]
        ax.plot([p.delay_margin_s for p in pts], [p.objective for p in pts], "o-", color="C0")
        for p in pts:
            ax.annotate(f"K_A = {p.design['controller.KA']:.4g}", (p.delay_margin_s, p.objective), fontsize=7,
                        textcoords="offset points", xytext=(4, 4))
        ax.set_xlabel("required equal-delay margin D (s)")
        ax.set_ylabel("|f_en/f_eh| at DC (designed K_A)")
        ax.set_title("Gadi et al.: amplification against delay margin (each point certified)", fontsize=9)
        ax.grid(True, alpha=0.3)
        return f

    link = ctx.figure("design_gadi_pareto", fig)
    mono = all(a.objective >= b.objective - 1e-9 * abs(b.objective) for a, b in
               zip(sorted(pts, key=lambda p: p.delay_margin_s), sorted(pts, key=lambda p: p.delay_margin_s)[1:]))
    return f"""## Design: the papers' designs against the most amplification their requirements allow

`strongarm design` searches the compensator for the largest worst-case amplification under hard
requirements and certifies the answer.  Under each paper's own requirement (the nominal person):

{table(["system", "variable", "requirement", "paper", "strongarm design", "margin (method)", "note"], rows)}

The Pareto front of amplification against the required equal-delay margin for Gadi et al. (a sweep of
the requirement, each point re-verified by spectral roots): the amplification
{'never increases' if mono else 'is NOT monotone (a defect)'} as the margin grows.

{link}
"""


SECTIONS = [part2_section, part1_section, gadi_section, delays_section, simulation_section, identify_section,
            design_section]

HEADER = """# Reproduction of the seed papers

This file is written by `strongarm reproduce -o docs/`; do not edit it by hand.  Every number in the
"strongarm" columns is computed by the command from the example configs; the "paper" columns are
the printed values.  Where they differ the text says why we think they do.  A test regenerates
this file and fails if it differs from the committed one.

The three seed systems: Kazerooni Part II (velocity-controlled extender), Kazerooni Part I
(position-controlled extender with force shaping) and Gadi et al. (force augmenting device with
human reflex delays).  The papers' text was machine-extracted and some printed equations are
damaged; where two printed places disagree, the choice is stated below.
"""


def render(outdir: Path, make_figures: bool = True) -> tuple[str, list[Path]]:
    ctx = Context(Path(outdir), make_figures=make_figures)
    parts = [HEADER.strip()]
    for sec in SECTIONS:
        parts.append(sec(ctx).strip())
    text = "\n\n".join(parts) + "\n"
    return text, ctx.figures


def write_reproduction(outdir: Path, force: bool = False) -> list[Path]:
    """Write ``reproduction.md`` (and figures) into ``outdir``; refuse to overwrite without ``force``."""
    outdir = Path(outdir)
    md = outdir / "reproduction.md"
    if md.exists() and not force:
        raise ConfigError(f"{md} exists; use --force to overwrite it", "-o")
    if not force and (outdir / "figures").exists() and any((outdir / "figures").iterdir()):
        raise ConfigError(f"{outdir / 'figures'} is not empty; use --force to overwrite its figures", "-o")
    text, figs = render(outdir)
    md.write_text(text)
    return [md] + figs
